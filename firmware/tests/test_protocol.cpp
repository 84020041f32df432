// Protocol tests: every golden vector of tests/golden/protocol_vectors.txt against a fake
// BoardControl that records calls, plus the properties the vectors cannot show (TX full,
// back-pressure, replies lost and recovered, a long random-byte fuzz that must never reach
// the board). Run from the repo root (the firmware Makefile does): the golden file is read
// from tests/golden/, or from $EDARM_GOLDEN.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "crc32.h"
#include "protocol.h"

using namespace edarm;

static int g_failures = 0;
static int g_checks = 0;
#define CHECK(cond, ...)                                                                                               \
    do {                                                                                                               \
        ++g_checks;                                                                                                    \
        if (!(cond)) {                                                                                                 \
            ++g_failures;                                                                                              \
            std::printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);                                                \
            std::printf(__VA_ARGS__);                                                                                  \
            std::printf("\n");                                                                                         \
        }                                                                                                              \
    } while (0)

// ---------------------------------------------------------------------------------------
// Fake board: behaviour specified in the golden file's header.

struct FakeJoint {
    std::string name;
    int32_t soft_min, soft_max;
    bool homed;
};

class FakeBoard : public BoardControl {
public:
    explicit FakeBoard(const std::vector<FakeJoint> &joints, uint16_t queue_capacity)
        : host_activity_(0), tick_(0), joints_(joints), queue_capacity_(queue_capacity), estop_(false), queue_depth_(0),
          frames_ok_(0), board_faults_(0) {
        std::memset(&st_, 0, sizeof(st_));
        for (size_t j = 0; j < joints_.size(); ++j) {
            JointStatus &s = st_.joint[j];
            s.controller = ControllerKind::Adrc;
            s.homing = joints_[j].homed ? HomingState::Homed : HomingState::NotHomed;
            s.flags = joints_[j].homed ? kFlagHomed : 0;
        }
    }

    std::vector<std::string> calls;
    uint32_t host_activity_;

    ErrorCode moveTo(uint8_t mask, const int32_t t[kMaxJoints]) { return move("moveTo", mask, t, true, 0); }
    ErrorCode stepTo(uint8_t mask, const int32_t t[kMaxJoints]) { return move("stepTo", mask, t, false, 0); }
    ErrorCode queuePush(uint8_t mask, const int32_t t[kMaxJoints], uint16_t ms) {
        return move("queuePush", mask, t, false, ms);
    }
    ErrorCode setController(uint8_t joint, ControllerKind kind) {
        st_.joint[joint].controller = kind;
        return log(joints_[joint].name + " " + controllerName(kind), ErrorCode::Ok);
    }
    ErrorCode setPdGains(uint8_t joint, float kp, float td) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "%s %.6f %.6f", joints_[joint].name.c_str(), static_cast<double>(kp),
                      static_cast<double>(td));
        return logNamed("setPdGains", buf, ErrorCode::Ok);
    }
    ErrorCode setRelay(uint8_t joint, float amplitude, float hysteresis) {
        char buf[96];
        std::snprintf(buf, sizeof buf, "%s %.6f %.6f", joints_[joint].name.c_str(), static_cast<double>(amplitude),
                      static_cast<double>(hysteresis));
        return logNamed("setRelay", buf, ErrorCode::Ok);
    }
    ErrorCode home(uint8_t mask) {
        char buf[32];
        std::snprintf(buf, sizeof buf, "mask=%02X", mask);
        return logNamed("home", buf, estop_ ? ErrorCode::EStop : ErrorCode::Ok);
    }
    ErrorCode queueClear() {
        queue_depth_ = 0;
        return logNamed("queueClear", "", ErrorCode::Ok);
    }
    ErrorCode stop() { return logNamed("stop", "", ErrorCode::Ok); }
    void estop() {
        estop_ = true;
        ++frames_ok_;
        calls.push_back("estop");
    }
    ErrorCode clear() {
        estop_ = false;
        board_faults_ = 0;
        for (size_t j = 0; j < joints_.size(); ++j) st_.joint[j].faults = 0;
        return logNamed("clear", "", ErrorCode::Ok);
    }
    void hostActivity() { ++host_activity_; }
    void status(BoardStatus &out) const {
        out = st_;
        out.tick = tick_;
        out.faults = static_cast<uint16_t>(board_faults_ | (estop_ ? kBoardFaultEStop : 0));
        out.queue_waiting = queue_depth_;
        out.queue_free = static_cast<uint16_t>(queue_capacity_ - queue_depth_);
        out.frames_applied = frames_ok_;
    }
    uint8_t jointCount() const { return static_cast<uint8_t>(joints_.size()); }
    const char *jointName(uint8_t j) const { return joints_[j].name.c_str(); }

    // `! set` support
    bool set(const std::string &scope, const std::string &field, const std::string &value) {
        if (scope == "board") {
            if (field != "faults") return false;
            board_faults_ = static_cast<uint16_t>(std::strtoul(value.c_str(), 0, 16));
            return true;
        }
        for (size_t j = 0; j < joints_.size(); ++j) {
            if (joints_[j].name != scope) continue;
            JointStatus &s = st_.joint[j];
            if (field == "faults") s.faults = static_cast<uint16_t>(std::strtoul(value.c_str(), 0, 16));
            else if (field == "flags") s.flags = static_cast<uint16_t>(std::strtoul(value.c_str(), 0, 16));
            else if (field == "position") s.position = static_cast<int32_t>(std::strtol(value.c_str(), 0, 10));
            else if (field == "controller") {
                for (int k = 0; k < kControllerKindCount; ++k)
                    if (value == controllerName(static_cast<ControllerKind>(k))) {
                        s.controller = static_cast<ControllerKind>(k);
                        return true;
                    }
                return false;
            } else if (field == "homing") {
                for (int h = 0; h <= static_cast<int>(HomingState::Failed); ++h)
                    if (value == homingStateName(static_cast<HomingState>(h))) {
                        s.homing = static_cast<HomingState>(h);
                        return true;
                    }
                return false;
            } else return false;
            return true;
        }
        return false;
    }
    uint32_t tick_;
    BoardStatus st_;

private:
    ErrorCode log(const std::string &args, ErrorCode r) { return logNamed("setController", args, r); }
    ErrorCode logNamed(const char *name, const std::string &args, ErrorCode r) {
        std::string c = name;
        if (!args.empty()) c += " " + args;
        c += std::string(" -> ") + (r == ErrorCode::Ok ? "OK" : errorCodeName(r));
        calls.push_back(c);
        ++frames_ok_;   // like the real Board: every command that reaches the board counts
        return r;
    }
    ErrorCode move(const char *name, uint8_t mask, const int32_t t[kMaxJoints], bool need_homed, uint16_t ms) {
        char buf[200];
        int n = std::snprintf(buf, sizeof buf, "mask=%02X", mask);
        for (size_t j = 0; j < joints_.size(); ++j)
            if (mask & (1u << j))
                n +=
                    std::snprintf(buf + n, sizeof buf - n, " %s=%ld", joints_[j].name.c_str(), static_cast<long>(t[j]));
        if (ms) std::snprintf(buf + n, sizeof buf - n, " ms=%u", ms);
        ErrorCode r = ErrorCode::Ok;
        bool queue = std::strcmp(name, "queuePush") == 0;
        // The real Board's order: each check over the named joints in board order.
        if (estop_) r = ErrorCode::EStop;
        for (size_t j = 0; r == ErrorCode::Ok && j < joints_.size(); ++j)
            if ((mask & (1u << j)) && st_.joint[j].faults && !queue) r = ErrorCode::Faulted;
        for (size_t j = 0; r == ErrorCode::Ok && j < joints_.size(); ++j)
            if ((mask & (1u << j)) && homingActive(st_.joint[j].homing)) r = ErrorCode::Busy;
        for (size_t j = 0; r == ErrorCode::Ok && j < joints_.size(); ++j)
            if ((mask & (1u << j)) && st_.joint[j].controller == ControllerKind::Off) r = ErrorCode::BadValue;
        for (size_t j = 0; r == ErrorCode::Ok && need_homed && j < joints_.size(); ++j)
            if ((mask & (1u << j)) && st_.joint[j].homing != HomingState::Homed) r = ErrorCode::NotHomed;
        for (size_t j = 0; r == ErrorCode::Ok && j < joints_.size(); ++j)
            if ((mask & (1u << j)) && (t[j] < joints_[j].soft_min || t[j] > joints_[j].soft_max))
                r = ErrorCode::OutOfRange;
        if (r == ErrorCode::Ok && queue && queue_depth_ >= queue_capacity_) r = ErrorCode::QueueFull;
        if (r == ErrorCode::Ok) {
            if (queue) ++queue_depth_;
            else
                for (size_t j = 0; j < joints_.size(); ++j)
                    if (mask & (1u << j)) {
                        st_.joint[j].target = t[j];
                        st_.joint[j].reference = static_cast<float>(t[j]);
                    }
        }
        return logNamed(name, buf, r);
    }

    static bool homingActive(HomingState h) {
        return h != HomingState::NotHomed && h != HomingState::Homed && h != HomingState::Failed;
    }
    std::vector<FakeJoint> joints_;
    uint16_t queue_capacity_;
    bool estop_;
    uint16_t queue_depth_;
    uint32_t frames_ok_;
    uint16_t board_faults_;
};

// TX side with a settable capacity.
class TestSink : public ByteSink {
public:
    explicit TestSink(size_t cap = 1u << 20) : cap_(cap) {}
    size_t space() const { return cap_ - data.size(); }
    bool write(const uint8_t *d, size_t n) {
        if (n > space()) return false;
        data.append(reinterpret_cast<const char *>(d), n);
        return true;
    }
    std::vector<std::string> takeLines() {
        std::vector<std::string> out;
        size_t start = 0;
        for (size_t i = 0; i < data.size(); ++i)
            if (data[i] == '\n') {
                out.push_back(data.substr(start, i - start));
                start = i + 1;
            }
        data.erase(0, start);
        return out;
    }
    std::string data;
    size_t cap_;
};

// Minimal RX ring for service().
struct TestRing {
    std::string bytes;
    size_t pos = 0;
    bool pop(uint8_t &b) {
        if (pos >= bytes.size()) return false;
        b = static_cast<uint8_t>(bytes[pos++]);
        return true;
    }
};

// ---------------------------------------------------------------------------------------
// Golden file

struct Step {
    std::string kind;   // send tick set connect disconnect
    std::string data;
    std::vector<std::string> args;
    std::vector<std::string> lines, calls;
};
struct Vector {
    std::string name;
    std::vector<std::string> tags;
    std::vector<std::string> boot_lines;
    std::vector<Step> steps;
};
struct Golden {
    BoardInfo info;
    std::string fw, config;
    std::vector<FakeJoint> joints;
    std::vector<Vector> vectors;
};

static std::vector<std::string> words(const std::string &s) {
    std::vector<std::string> w;
    std::istringstream in(s);
    std::string x;
    while (in >> x) w.push_back(x);
    return w;
}

static bool loadGolden(const char *path, Golden &g) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return false;
    std::memset(&g.info, 0, sizeof g.info);
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line[line.size() - 1] == '\r') line.erase(line.size() - 1);
        if (line.empty() || line[0] == '#') continue;
        std::vector<std::string> w = words(line);
        if (w[0] == "fixture") {
            for (size_t i = 1; i < w.size(); ++i) {
                size_t eq = w[i].find('=');
                std::string k = w[i].substr(0, eq), v = w[i].substr(eq + 1);
                if (k == "fw") g.fw = v;
                else if (k == "config") g.config = v;
                else if (k == "boot") g.info.boot_id = static_cast<uint32_t>(std::strtoul(v.c_str(), 0, 16));
                else if (k == "reset") {
                    for (int c = 0; c < 4; ++c)
                        if (v == resetCauseName(static_cast<ResetCause>(c)))
                            g.info.reset_cause = static_cast<ResetCause>(c);
                } else if (k == "period_us") g.info.sample_period_us = static_cast<uint32_t>(std::atoi(v.c_str()));
                else if (k == "tmax") g.info.telemetry_max_hz = static_cast<uint16_t>(std::atoi(v.c_str()));
                else if (k == "queue") g.info.queue_capacity = static_cast<uint16_t>(std::atoi(v.c_str()));
            }
        } else if (w[0] == "joint") {
            FakeJoint j;
            j.name = w[1];
            j.soft_min = std::atoi(w[2].c_str());
            j.soft_max = std::atoi(w[3].c_str());
            j.homed = w[4] == "homed";
            g.info.soft_min[g.joints.size()] = j.soft_min;
            g.info.soft_max[g.joints.size()] = j.soft_max;
            g.joints.push_back(j);
        } else if (w[0] == "vector") {
            Vector v;
            v.name = w[1];
            v.tags.assign(w.begin() + 2, w.end());
            g.vectors.push_back(v);
        } else if (g.vectors.empty()) {
            std::printf("%s:%d: directive outside a vector\n", path, lineno);
            return false;
        } else {
            Vector &v = g.vectors.back();
            Step st;
            if (line.compare(0, 5, ">hex ") == 0) {
                st.kind = "send";
                for (size_t i = 1; i < w.size(); ++i) st.data += static_cast<char>(std::strtoul(w[i].c_str(), 0, 16));
                v.steps.push_back(st);
            } else if (line.compare(0, 2, "> ") == 0) {
                st.kind = "send";
                st.data = line.substr(2) + "\n";
                v.steps.push_back(st);
            } else if (line.compare(0, 2, "! ") == 0) {
                st.kind = w[1];
                st.args.assign(w.begin() + 2, w.end());
                v.steps.push_back(st);
            } else if (line.compare(0, 2, "< ") == 0) {
                (v.steps.empty() ? v.boot_lines : v.steps.back().lines).push_back(line.substr(2));
            } else if (line.compare(0, 2, "= ") == 0 && !v.steps.empty()) {
                v.steps.back().calls.push_back(line.substr(2));
            } else {
                std::printf("%s:%d: cannot read line\n", path, lineno);
                return false;
            }
        }
    }
    g.info.firmware_version = g.fw.c_str();
    g.info.config_hash = g.config.c_str();
    return !g.vectors.empty();
}

static void compareList(const std::string &vec, size_t step, const char *what, const std::vector<std::string> &got,
                        const std::vector<std::string> &want) {
    size_t n = got.size() > want.size() ? got.size() : want.size();
    for (size_t i = 0; i < n; ++i) {
        std::string g = i < got.size() ? got[i] : "(nothing)";
        std::string w = i < want.size() ? want[i] : "(nothing)";
        CHECK(g == w, "vector %s step %zu %s %zu:\n   got  %s\n   want %s", vec.c_str(), step + 1, what, i + 1,
              g.c_str(), w.c_str());
        if (g != w) return;
    }
}

static int runGolden(const Golden &g) {
    int run = 0;
    for (size_t vi = 0; vi < g.vectors.size(); ++vi) {
        const Vector &v = g.vectors[vi];
        FakeBoard board(g.joints, g.info.queue_capacity);
        TestSink tx;
        Protocol proto(board, g.info, tx);
        std::vector<std::string> boot = tx.takeLines();
        if (!v.boot_lines.empty()) compareList(v.name, static_cast<size_t>(-1), "boot line", boot, v.boot_lines);
        for (size_t si = 0; si < v.steps.size(); ++si) {
            const Step &st = v.steps[si];
            board.calls.clear();
            if (st.kind == "send") {
                // Through service() in uneven chunks, as the control tick sees them.
                TestRing rx;
                rx.bytes = st.data;
                while (rx.pos < rx.bytes.size()) {
                    uint16_t took = proto.service(rx, 7);
                    CHECK(took > 0, "vector %s: service made no progress", v.name.c_str());
                    if (!took) break;
                }
            } else if (st.kind == "tick") {
                int n = std::atoi(st.args[0].c_str());
                for (int i = 0; i < n; ++i) {
                    ++board.tick_;
                    proto.tick(board.tick_);
                }
            } else if (st.kind == "set") {
                size_t eq = st.args[1].find('=');
                CHECK(board.set(st.args[0], st.args[1].substr(0, eq), st.args[1].substr(eq + 1)),
                      "vector %s: bad set %s %s", v.name.c_str(), st.args[0].c_str(), st.args[1].c_str());
            } else if (st.kind == "connect" || st.kind == "disconnect") {
                proto.hostConnected(st.kind == "connect");
            } else {
                CHECK(false, "vector %s: unknown step %s", v.name.c_str(), st.kind.c_str());
            }
            compareList(v.name, si, "line", tx.takeLines(), st.lines);
            compareList(v.name, si, "call", board.calls, st.calls);
        }
        ++run;
    }
    return run;
}

// ---------------------------------------------------------------------------------------
// Properties beyond the vectors

static std::string frame(const std::string &body) {
    char crc[12];
    std::snprintf(crc, sizeof crc, "*%08X\n",
                  static_cast<unsigned>(crc32(reinterpret_cast<const uint8_t *>(body.data()), body.size())));
    return body + crc;
}

static void feed(Protocol &p, const std::string &s) {
    for (size_t i = 0; i < s.size(); ++i) p.receive(static_cast<uint8_t>(s[i]));
}

static void testCrcCheckValue() {
    const char *s = "123456789";
    CHECK(crc32(reinterpret_cast<const uint8_t *>(s), 9) == 0xCBF43926u, "CRC-32/ISO-HDLC check value");
    CHECK(crc32(reinterpret_cast<const uint8_t *>(s), 0) == 0u, "CRC-32 of nothing");
    // Against a bitwise reference over every byte value (the nibble table is derived, not typed).
    uint8_t all[256];
    for (int i = 0; i < 256; ++i) all[i] = static_cast<uint8_t>(255 - i);
    uint32_t ref = 0xFFFFFFFFu;
    for (int i = 0; i < 256; ++i) {
        ref ^= all[i];
        for (int k = 0; k < 8; ++k) ref = (ref & 1u) ? (ref >> 1) ^ 0xEDB88320u : ref >> 1;
    }
    CHECK(crc32(all, sizeof all) == (ref ^ 0xFFFFFFFFu), "CRC-32 table matches the bitwise definition");
}

// A reply that does not fit (receive() cannot push back) is counted; the retransmission
// gets the stored reply and the board sees the command once.
static void testLostReplyRecoveredByRetransmission(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("1 hello"));
    tx.takeLines();
    tx.cap_ = tx.data.size();   // TX full
    feed(proto, frame("2 move base=1000"));
    CHECK(board.calls.size() == 1, "move applied once (%zu calls)", board.calls.size());
    CHECK(proto.counters().reply_drops == 1, "reply drop counted");
    tx.cap_ = 1u << 20;
    feed(proto, frame("2 move base=1000"));
    std::vector<std::string> lines = tx.takeLines();
    CHECK(lines.size() == 1 && lines[0] == frame("ok 2").substr(0, frame("ok 2").size() - 1), "stored reply resent");
    CHECK(board.calls.size() == 1, "retransmission not applied again");
    CHECK(proto.counters().duplicates == 1, "duplicate counted");
}

// service() leaves bytes in RX while TX cannot take a full reply: nothing is lost.
static void testBackPressure(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx(kMaxBoardLine + 20);
    Protocol proto(board, g.info, tx);
    tx.takeLines();
    TestRing rx;
    rx.bytes = frame("1 hello") + frame("2 status") + frame("3 status") + frame("4 stop");
    int rounds = 0;
    std::vector<std::string> got;
    while (rx.pos < rx.bytes.size() && rounds < 1000) {
        proto.service(rx, 64);
        std::vector<std::string> l = tx.takeLines();   // the glue drains TX between ticks
        got.insert(got.end(), l.begin(), l.end());
        ++rounds;
    }
    std::vector<std::string> l = tx.takeLines();
    got.insert(got.end(), l.begin(), l.end());
    CHECK(got.size() == 4, "4 replies through a small TX ring (%zu)", got.size());
    CHECK(got.size() == 4 && got[3].compare(0, 5, "ok 4*") == 0, "last reply is ok 4");
    CHECK(proto.counters().reply_drops == 0, "no reply dropped (%u)", proto.counters().reply_drops);
    // A line budget stops service() after that many complete lines (empty lines free).
    TestSink tx3;
    Protocol p3(board, g.info, tx3);
    TestRing rx3;
    rx3.bytes = "\n\n" + frame("1 hello") + frame("2 stop") + frame("3 stop");
    uint16_t took = p3.service(rx3, 1000, 1);
    CHECK(took == 2 + frame("1 hello").size(), "one line per call (%u bytes)", took);
    p3.service(rx3, 1000, 1);
    p3.service(rx3, 1000, 1);
    CHECK(rx3.pos == rx3.bytes.size() && p3.expectedSeq() == 4, "three calls, three lines");
    // With TX nearly full service() consumes nothing.
    TestSink tiny(kMaxBoardLine - 1);
    Protocol p2(board, g.info, tiny);
    TestRing rx2;
    rx2.bytes = frame("1 stop");
    CHECK(p2.service(rx2, 64) == 0, "no RX consumed while TX lacks room for a reply");
}

// Telemetry is skipped (and counted) when it would eat the room kept for replies.
static void testTelemetrySkippedWhenTxFull(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("1 hello") + frame("2 telem 200"));
    tx.takeLines();
    tx.cap_ = kMaxBoardLine + 100;   // room for a reply, not for telemetry plus the reserve
    for (uint32_t t = 1; t <= 100; ++t) {
        board.tick_ = t;
        proto.tick(t);
    }
    CHECK(proto.counters().telemetry_skipped == 20, "20 lines due at 200 Hz in 100 ms were skipped (%u)",
          proto.counters().telemetry_skipped);
    CHECK(proto.counters().telemetry_sent == 0, "none sent");
    feed(proto, frame("3 stop"));
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 5, "ok 3*") == 0, "the reply still fits");
    tx.cap_ = 1u << 20;
    for (uint32_t t = 101; t <= 1100; ++t) {
        board.tick_ = t;
        proto.tick(t);
    }
    CHECK(proto.counters().telemetry_sent == 200, "200 Hz over 1 s = 200 lines (%u)", proto.counters().telemetry_sent);
    // A rate that is not a whole number of ticks per line still comes out exact on average.
    feed(proto, frame("4 telem 7"));
    tx.takeLines();
    uint32_t sent = proto.counters().telemetry_sent;
    for (uint32_t t = 1101; t <= 4100; ++t) {
        board.tick_ = t;
        proto.tick(t);
    }
    CHECK(proto.counters().telemetry_sent - sent == 21, "7 Hz over 3 s = 21 lines (%u)",
          proto.counters().telemetry_sent - sent);
}

// The boot / connect hello waits for room like fault lines, instead of being lost.
static void testHelloWaitsForRoom(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx(10);
    Protocol proto(board, g.info, tx);
    CHECK(tx.takeLines().empty(), "no room for the boot hello");
    tx.cap_ = 4 * kMaxBoardLine;
    proto.tick(1);
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 8, "hello - ") == 0, "boot hello sent once there is room");
}

// A fault line that cannot be written now is written later, not lost.
static void testFaultLineWaitsForRoom(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx(kMaxBoardLine);
    Protocol proto(board, g.info, tx);
    tx.takeLines();
    board.set("base", "faults", "1");
    proto.tick(1);
    CHECK(tx.takeLines().empty(), "no room: nothing yet");
    tx.cap_ = 4 * kMaxBoardLine;
    proto.tick(2);
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 17, "fault base STALL*") == 0, "fault reported once room exists");
    proto.tick(3);
    CHECK(tx.takeLines().empty(), "and only once");
}

// A board that tracks reportEpoch(): the protocol looks at its state only after a command,
// while a line waits for room, or when the epoch moved, not every tick.
class EpochBoard : public FakeBoard {
public:
    EpochBoard(const std::vector<FakeJoint> &joints, uint16_t queue_capacity)
        : FakeBoard(joints, queue_capacity), epoch_(1), status_calls_(0) {}
    uint32_t reportEpoch() const { return epoch_; }
    void status(BoardStatus &out) const {
        ++status_calls_;
        FakeBoard::status(out);
    }
    uint32_t epoch_;
    mutable uint32_t status_calls_;
};

static void testEventLinesOnlyWhenSomethingChanged(const Golden &g) {
    EpochBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("1 hello"));
    tx.takeLines();
    proto.tick(1);   // the first tick always looks (and the hello ran)
    board.status_calls_ = 0;
    for (uint32_t t = 2; t <= 1000; ++t) proto.tick(t);
    CHECK(board.status_calls_ == 0, "no status snapshot in 999 quiet ticks (%u)", board.status_calls_);
    board.set("base", "faults", "1");
    proto.tick(1001);
    CHECK(tx.takeLines().empty() && board.status_calls_ == 0, "a change the epoch does not announce is not looked for");
    board.epoch_ = 2;
    proto.tick(1002);
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 17, "fault base STALL*") == 0, "the epoch moved: the fault is reported");
    CHECK(board.status_calls_ == 1, "with one snapshot (%u)", board.status_calls_);
    proto.tick(1003);
    CHECK(tx.takeLines().empty() && board.status_calls_ == 1, "and only once");
    // A command is looked after on the next tick, whatever the epoch says.
    board.set("shoulder", "faults", "2");
    feed(proto, frame("2 stop"));
    tx.takeLines();
    proto.tick(1004);
    l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 25, "fault shoulder FOLLOWING*") == 0, "after a command: reported");
    // A line that finds no room is tried again on the next ticks without a new epoch.
    board.set("elbow", "faults", "1");
    board.epoch_ = 3;
    tx.cap_ = kMaxBoardLine;
    proto.tick(1005);
    CHECK(tx.takeLines().empty(), "no room yet");
    tx.cap_ = 1u << 20;
    proto.tick(1006);
    l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 18, "fault elbow STALL*") == 0, "sent once there is room");
    const uint32_t calls = board.status_calls_;
    for (uint32_t t = 1007; t <= 1100; ++t) proto.tick(t);
    CHECK(board.status_calls_ == calls, "then quiet again (%u extra)", board.status_calls_ - calls);
}

static std::vector<uint8_t> base64Decode(const std::string &s) {
    std::vector<uint8_t> out;
    uint32_t acc = 0;
    int bits = 0;
    for (size_t i = 0; i < s.size() && s[i] != '='; ++i) {
        const char c = s[i];
        int v = c >= 'A' && c <= 'Z'   ? c - 'A'
                : c >= 'a' && c <= 'z' ? c - 'a' + 26
                : c >= '0' && c <= '9' ? c - '0' + 52
                : c == '+'             ? 62
                : c == '/'             ? 63
                                       : -1;
        if (v < 0) return std::vector<uint8_t>();
        acc = (acc << 6) | static_cast<uint32_t>(v);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out.push_back(static_cast<uint8_t>(acc >> bits));
        }
    }
    return out;
}

static int32_t le32(const std::vector<uint8_t> &b, size_t at) {
    return static_cast<int32_t>(static_cast<uint32_t>(b[at]) | static_cast<uint32_t>(b[at + 1]) << 8 |
                                static_cast<uint32_t>(b[at + 2]) << 16 | static_cast<uint32_t>(b[at + 3]) << 24);
}

static int16_t le16(const std::vector<uint8_t> &b, size_t at) {
    return static_cast<int16_t>(static_cast<uint16_t>(b[at] | b[at + 1] << 8));
}

// Compact telemetry's values: rounded half away from zero, saturated to the field, NaN as 0.
static void testCompactTelemetryRoundsAndSaturates(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("1 hello") + frame("2 telem 200 compact"));
    tx.takeLines();
    struct Case {
        float drive, current, reference;
        int16_t d, c;
        int32_t r;
    };
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float inf = std::numeric_limits<float>::infinity();
    const Case cases[6] = {
        {0.00005f, 0.0005f, 0.5f, 1, 1, 1},         // halves away from zero ...
        {-0.00005f, -0.0005f, -0.5f, -1, -1, -1},   // ... on both sides
        {0.123449f, 1.23449f, 2.4999f, 1234, 1234, 2},
        {1.0f, 32.767f, -123456.5f, 10000, 32767, -123457},
        {-4.0f, 99.0f, 3.0e9f, -32768, 32767, 2147483647},   // saturated to the field
        {nan, -inf, -inf, 0, -32768, -2147483647 - 1},
    };
    for (int j = 0; j < 6; ++j) {
        board.st_.joint[j].drive = cases[j].drive;
        board.st_.joint[j].current_a = cases[j].current;
        board.st_.joint[j].reference = cases[j].reference;
    }
    proto.tick(1);
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1 && l[0].compare(0, 2, "T ") == 0, "one T line");
    if (l.size() != 1) return;
    const std::string b64 = l[0].substr(2, l[0].find('*') - 2);
    std::vector<uint8_t> rec = base64Decode(b64);
    CHECK(rec.size() == kCompactHeaderBytes + 6u * kCompactJointBytes, "record of %u bytes",
          static_cast<unsigned>(rec.size()));
    if (rec.size() != kCompactHeaderBytes + 6u * kCompactJointBytes) return;
    for (int j = 0; j < 6; ++j) {
        const size_t at = kCompactHeaderBytes + static_cast<size_t>(j) * kCompactJointBytes;
        CHECK(le16(rec, at + kCompactJointDrive) == cases[j].d, "joint %d drive %d", j,
              le16(rec, at + kCompactJointDrive));
        CHECK(le16(rec, at + kCompactJointCurrent) == cases[j].c, "joint %d current %d", j,
              le16(rec, at + kCompactJointCurrent));
        CHECK(le32(rec, at + kCompactJointReference) == cases[j].r, "joint %d reference %d", j,
              le32(rec, at + kCompactJointReference));
    }
}

// Long seeded random byte stream: the board is never asked to do anything and every line
// the protocol writes is a well-formed error with a correct CRC.
static void testRandomBytesNeverReachTheBoard(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    tx.takeLines();
    uint32_t x = 0x7220C0DEu;
    const int kBytes = 1 << 20;
    for (int i = 0; i < kBytes; ++i) {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;   // xorshift32, seeded
        proto.receive(static_cast<uint8_t>(x >> 24));
        if ((i & 4095) == 0) proto.tick(static_cast<uint32_t>(i));
    }
    proto.receive('\n');
    CHECK(board.calls.empty(), "random bytes called the board %zu times (first: %s)", board.calls.size(),
          board.calls.empty() ? "" : board.calls[0].c_str());
    std::vector<std::string> lines = tx.takeLines();
    size_t bad = 0;
    for (size_t i = 0; i < lines.size(); ++i) {
        const std::string &l = lines[i];
        size_t star = l.rfind('*');
        bool ok = star != std::string::npos && l.size() - star == 9 && l.compare(0, 6, "err - ") == 0;
        if (ok) {
            char want[10];
            std::snprintf(want, sizeof want, "%08X",
                          static_cast<unsigned>(crc32(reinterpret_cast<const uint8_t *>(l.data()), star)));
            ok = l.compare(star + 1, 8, want) == 0;
        }
        if (!ok && ++bad < 5) std::printf("  malformed: %s\n", l.c_str());
    }
    CHECK(bad == 0, "%zu of %zu reply lines malformed", bad, lines.size());
    CHECK(lines.size() > 1000, "the stream produced error replies (%zu)", lines.size());
    CHECK(proto.counters().frames_accepted == 0, "no frame accepted");
}

// The longest possible status line fits kMaxBoardLine whole (nothing is cut).
static void testWorstCaseStatusFits(const Golden &g) {
    std::vector<FakeJoint> joints;
    for (int j = 0; j < kMaxJoints; ++j) {
        FakeJoint fj;
        fj.name = std::string(kMaxJointName - 1, 'a') + static_cast<char>('0' + j);
        fj.soft_min = 0;
        fj.soft_max = 1;
        fj.homed = false;
        joints.push_back(fj);
    }
    FakeBoard board(joints, 65535);
    board.tick_ = 0xFFFFFFFFu;
    for (int j = 0; j < kMaxJoints; ++j) {
        JointStatus &s = board.st_.joint[j];
        s.position = s.target = -2147483647 - 1;
        s.reference = -3.0e9f;
        s.drive = -5.0f;   // printed as is (clamp at 9.999)
        s.current_a = -1000.0f;
        s.homing = HomingState::Approaching;
        s.faults = s.flags = 0xFFFF;
    }
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("65535 hello"));
    tx.takeLines();
    feed(proto, frame("1 status"));
    std::vector<std::string> l = tx.takeLines();
    CHECK(l.size() == 1, "one status line");
    if (l.size() != 1) return;
    CHECK(l[0].size() + 1 <= kMaxBoardLine, "status line %zu bytes", l[0].size() + 1);
    std::string last =
        joints.back().name + ":-2147483648,-2147483648,-2147483000,-5.000,-99.99,adrc,approaching,FFFF,FFFF*";
    CHECK(l[0].find(last) != std::string::npos, "last joint group complete: %s", l[0].c_str());
}

// The longest reply to a state-changing command (E_RANGE naming a 16-character joint with two
// 11-character limits, seq 65535, 8 CRC digits: 82 bytes) is kept whole in the history, so a
// retransmission gets it byte for byte, not a shortened rebuild.
static void testLongestRangeReplyIsReplayedWhole(const Golden &g) {
    std::vector<FakeJoint> joints(1);
    joints[0].name = "wrist_pitch_long";
    joints[0].soft_min = -2147483647 - 1;
    joints[0].soft_max = -2147483647;
    joints[0].homed = true;
    BoardInfo info = g.info;
    info.soft_min[0] = joints[0].soft_min;
    info.soft_max[0] = joints[0].soft_max;
    FakeBoard board(joints, 4);
    TestSink tx;
    Protocol proto(board, info, tx);
    feed(proto, frame("65534 hello"));
    tx.takeLines();
    feed(proto, frame("65535 move wrist_pitch_long=0"));
    std::vector<std::string> first = tx.takeLines();
    feed(proto, frame("65535 move wrist_pitch_long=0"));
    std::vector<std::string> again = tx.takeLines();
    std::string want = "err 65535 E_RANGE joint=wrist_pitch_long min=-2147483648 max=-2147483647";
    CHECK(first.size() == 1 && first[0] == frame(want).substr(0, want.size() + 9), "E_RANGE reply: %s",
          first.empty() ? "" : first[0].c_str());
    CHECK(first[0].size() + 1 == 82, "82 bytes with the terminator (%zu)", first[0].size() + 1);
    CHECK(again.size() == 1 && again[0] == first[0], "retransmission gets the same bytes: %s",
          again.empty() ? "" : again[0].c_str());
    CHECK(board.calls.size() == 1 && proto.counters().duplicates == 1, "applied once, answered twice");
}

// hello resynchronises; the history of the previous session is forgotten.
static void testHelloForgetsHistory(const Golden &g) {
    FakeBoard board(g.joints, g.info.queue_capacity);
    TestSink tx;
    Protocol proto(board, g.info, tx);
    feed(proto, frame("1 hello") + frame("2 stop") + frame("1 hello") + frame("2 stop"));
    CHECK(board.calls.size() == 2, "a new session's seq 2 is applied (%zu calls)", board.calls.size());
    CHECK(proto.expectedSeq() == 3, "expected seq 3");
    CHECK(board.host_activity_ == 4, "each accepted frame fed the host watchdog (%u)", board.host_activity_);
}

int main() {
    const char *env = std::getenv("EDARM_GOLDEN");
    const char *path = env ? env : "tests/golden/protocol_vectors.txt";
    Golden g;
    if (!loadGolden(path, g)) {
        std::printf("FAIL: cannot read golden vectors from %s (run from the repo root or set EDARM_GOLDEN)\n", path);
        return 1;
    }
    int n = runGolden(g);
    testCrcCheckValue();
    testLostReplyRecoveredByRetransmission(g);
    testBackPressure(g);
    testTelemetrySkippedWhenTxFull(g);
    testFaultLineWaitsForRoom(g);
    testEventLinesOnlyWhenSomethingChanged(g);
    testCompactTelemetryRoundsAndSaturates(g);
    testHelloWaitsForRoom(g);
    testRandomBytesNeverReachTheBoard(g);
    testHelloForgetsHistory(g);
    testWorstCaseStatusFits(g);
    testLongestRangeReplyIsReplayedWhole(g);
    std::printf("test_protocol: %d golden vectors, %d checks, %d failures\n", n, g_checks, g_failures);
    return g_failures ? 1 : 0;
}
