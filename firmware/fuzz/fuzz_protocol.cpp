// libFuzzer harness: the real Protocol in front of the real Board, behind an oracle.
//
// The input is a list of records (below) that the harness turns into host bytes: raw noise,
// frames with a correct CRC, frames numbered with the seq the board expects, retransmissions
// of earlier frames, hellos with nonces, well-formed commands, control ticks and port
// open/close. The records only steer the fuzzer towards deep states; the oracle judges from
// the bytes alone.
//
// The oracle reads the same byte stream with its own model of docs/protocol.md sections 2-4
// (line assembly, the 159-byte limit, the CRC-32 computed bit by bit from its definition,
// seq, the 16-frame history, the hello nonce rule) and checks, at the end of every line:
//   * the board saw a state-changing call only if the line was an intact, framed frame with
//     the expected seq (accepted) whose command is not read-only, and at most one call;
//   * the protocol expects the seq the model expects;
// and ASan / UBSan check memory and arithmetic. A violation aborts with a message.
//
// Build and run: `make fuzz` at the repo root (firmware/fuzz/Makefile).
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <new>

#include "board.h"
#include "protocol.h"

using namespace edarm;

namespace {

[[noreturn]] void violation(const char *what, uint32_t a = 0, uint32_t b = 0) {
    fprintf(stderr, "ORACLE VIOLATION: %s (%lu, %lu)\n", what, static_cast<unsigned long>(a),
            static_cast<unsigned long>(b));
    abort();
}

// CRC-32/ISO-HDLC from its definition (reflected polynomial 0xEDB88320, init and final xor
// 0xFFFFFFFF), with the oracle's own byte table built bit by bit: not the firmware's table.
struct OracleCrc {
    uint32_t table[256];
    OracleCrc() {
        for (uint32_t n = 0; n < 256; ++n) {
            uint32_t c = n;
            for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ 0xEDB88320u : c >> 1;
            table[n] = c;
        }
    }
};
const OracleCrc kOracleCrc;

uint32_t crcBitwise(const uint8_t *p, size_t n) {
    uint32_t crc = 0xFFFFFFFFu;
    for (size_t i = 0; i < n; ++i) crc = (crc >> 8) ^ kOracleCrc.table[(crc ^ p[i]) & 0xFFu];
    return crc ^ 0xFFFFFFFFu;
}

// Forwards every call to the real board and counts the state-changing ones per line.
class OracleBoard : public BoardControl {
public:
    explicit OracleBoard(Board &real) : real_(real), calls_(0), may_apply_(false) {}
    void beginLine(bool may_apply) {
        calls_ = 0;
        may_apply_ = may_apply;
    }
    void outsideLines() {
        calls_ = 0;
        may_apply_ = false;
    }
    int calls() const { return calls_; }

    ErrorCode moveTo(uint8_t mask, const int32_t t[kMaxJoints]) {
        note();
        return real_.moveTo(mask, t);
    }
    ErrorCode stepTo(uint8_t mask, const int32_t t[kMaxJoints]) {
        note();
        return real_.stepTo(mask, t);
    }
    ErrorCode setController(uint8_t joint, ControllerKind kind) {
        note();
        return real_.setController(joint, kind);
    }
    ErrorCode setPdGains(uint8_t joint, float kp, float td) {
        note();
        return real_.setPdGains(joint, kp, td);
    }
    ErrorCode setRelay(uint8_t joint, float a, float h) {
        note();
        return real_.setRelay(joint, a, h);
    }
    ErrorCode home(uint8_t mask) {
        note();
        return real_.home(mask);
    }
    ErrorCode queuePush(uint8_t mask, const int32_t t[kMaxJoints], uint16_t ms) {
        note();
        return real_.queuePush(mask, t, ms);
    }
    ErrorCode queueClear() {
        note();
        return real_.queueClear();
    }
    ErrorCode stop() {
        note();
        return real_.stop();
    }
    void estop() {
        note();
        real_.estop();
    }
    ErrorCode clear() {
        note();
        return real_.clear();
    }
    void hostActivity() { real_.hostActivity(); }
    void status(BoardStatus &out) const { real_.status(out); }
    uint8_t jointCount() const { return real_.jointCount(); }
    const char *jointName(uint8_t joint) const { return real_.jointName(joint); }
    uint8_t refusedJoint() const { return real_.refusedJoint(); }

private:
    void note() {
        ++calls_;
        if (!may_apply_) violation("the board was called for a line that is not an accepted frame");
        if (calls_ > 1) violation("more than one board call for one frame", static_cast<uint32_t>(calls_));
    }
    Board &real_;
    int calls_;
    bool may_apply_;
};

// A TX sink of a chosen capacity, drained at every tick (as the glue drains the ring).
class TestSink : public ByteSink {
public:
    explicit TestSink(size_t capacity) : capacity_(capacity), used_(0) {}
    size_t space() const { return capacity_ - used_; }
    bool write(const uint8_t *, size_t len) {
        if (len > space()) return false;
        used_ += len;
        return true;
    }
    void drain() { used_ = 0; }

private:
    size_t capacity_, used_;
};

// The oracle's model of the link (docs/protocol.md sections 2-4), fed byte by byte.
class LinkModel {
public:
    LinkModel() : len_(0), overflow_(false), expected_(1), hist_n_(0), hist_next_(0) {}
    void reset() {
        len_ = 0;
        overflow_ = false;
    }
    // Before the byte is fed to the protocol: true if it ends a line the protocol handles.
    bool endsLine(uint8_t b) const { return (b == '\n' || b == '\r') && !overflow_ && len_ > 0; }
    void push(uint8_t b) {
        if (b == '\n' || b == '\r') {
            reset();
            return;
        }
        if (overflow_) return;
        if (len_ >= kMaxHostLine) {
            overflow_ = true;
            return;
        }
        line_[len_++] = b;
    }
    // Classifies the pending line (call before the terminator is pushed) and updates the
    // seq / history state as the spec says. Returns true if a state-changing board call is
    // allowed for it.
    bool acceptLine() {
        int star = -1;
        for (int i = static_cast<int>(len_) - 1; i >= 0; --i)
            if (line_[i] == '*') {
                star = i;
                break;
            }
        if (star < 0) return false;   // unframed: read-only only
        if (len_ - static_cast<uint16_t>(star) != 1 + kCrcDigits) return false;
        uint32_t got = 0;
        for (uint16_t i = static_cast<uint16_t>(star + 1); i < len_; ++i) {
            int d = hex(line_[i]);
            if (d < 0) return false;
            got = (got << 4) | static_cast<uint32_t>(d);
        }
        uint32_t crc = crcBitwise(line_, static_cast<size_t>(star));
        if (crc != got) return false;
        // Words of the body (printable only).
        char body[kMaxHostLine + 1];
        for (int i = 0; i < star; ++i) {
            if (line_[i] < 0x20 || line_[i] > 0x7E) return false;
            body[i] = static_cast<char>(line_[i]);
        }
        body[star] = '\0';
        const char *word[kMaxTokens];
        int nword = 0;
        for (char *p = body; *p;) {
            while (*p == ' ') *p++ = '\0';
            if (!*p) break;
            if (nword == kMaxTokens) {
                ++nword;
                break;
            }   // more than the protocol takes
            word[nword++] = p;
            while (*p && *p != ' ') ++p;
        }
        if (nword == 0) return false;
        uint32_t seq = 0;
        for (const char *p = word[0]; *p; ++p) {
            if (*p < '0' || *p > '9' || seq > 65535u) return false;
            seq = seq * 10u + static_cast<uint32_t>(*p - '0');
        }
        if (!*word[0] || seq < 1 || seq > 65535u) return false;
        bool hello = nword >= 2 && strcmp(word[1], "hello") == 0 && (nword == 2 || (nword == 3 && isNonce(word[2])));
        if (hello && !(nword == 3 && inHistory(static_cast<uint16_t>(seq), crc))) {
            hist_n_ = 0;   // a new session
            expected_ = static_cast<uint16_t>(seq);
        }
        if (seq != expected_) return false;   // retransmission or E_SEQ
        expected_ = static_cast<uint16_t>(seq == 65535u ? 1u : seq + 1u);
        hist_seq_[hist_next_] = static_cast<uint16_t>(seq);
        hist_crc_[hist_next_] = crc;
        hist_next_ = static_cast<uint8_t>((hist_next_ + 1) % kSeqHistory);
        if (hist_n_ < kSeqHistory) ++hist_n_;
        // Only a command that is not read-only may reach the board.
        if (nword < 2 || nword > kMaxTokens) return false;
        for (uint8_t c = 0; c < static_cast<uint8_t>(Command::Count_); ++c)
            if (strcmp(word[1], tables::kCommands[c].name) == 0)
                return (tables::kCommands[c].flags & kCommandReadOnly) == 0;
        return false;
    }
    uint16_t expected() const { return expected_; }

private:
    static int hex(uint8_t c) {
        if (c >= '0' && c <= '9') return c - '0';
        if (c >= 'A' && c <= 'F') return c - 'A' + 10;
        if (c >= 'a' && c <= 'f') return c - 'a' + 10;
        return -1;
    }
    static bool isNonce(const char *s) {
        size_t n = strlen(s);
        if (n != kNonceDigits) return false;
        for (size_t i = 0; i < n; ++i)
            if (hex(static_cast<uint8_t>(s[i])) < 0) return false;
        return true;
    }
    bool inHistory(uint16_t seq, uint32_t crc) const {
        // The last hist_n_ entries written (a wipe sets hist_n_ = 0).
        for (uint8_t k = 0; k < hist_n_; ++k) {
            uint8_t i = static_cast<uint8_t>((hist_next_ + kSeqHistory - 1 - k) % kSeqHistory);
            if (hist_seq_[i] == seq) return hist_crc_[i] == crc;
        }
        return false;
    }
    uint8_t line_[kMaxHostLine + 1];
    uint16_t len_;
    bool overflow_;
    uint16_t expected_;
    uint16_t hist_seq_[kSeqHistory];
    uint32_t hist_crc_[kSeqHistory];
    uint8_t hist_n_;
    uint8_t hist_next_;
};

// Reads the fuzz input.
struct Input {
    const uint8_t *p;
    size_t n;
    bool more() const { return n > 0; }
    uint8_t byte() {
        if (!n) return 0;
        --n;
        return *p++;
    }
};

struct Harness {
    Board board;
    OracleBoard oracle;
    TestSink sink;
    Protocol protocol;
    LinkModel model;
    BoardInputs in;
    BoardOutputs out;
    uint32_t tick;
    uint16_t next_seq;   // the seq a well-behaved host would use next
    char sent[8][kMaxHostLine + 2];
    uint16_t sent_len[8];
    uint8_t sent_next;
    bool connected;

    explicit Harness(size_t tx_capacity)
        : board(0xF00Du, ResetCause::PowerOn), oracle(board), sink(tx_capacity), protocol(oracle, board.info(), sink),
          tick(0), next_seq(1), sent_next(0), connected(true) {
        memset(&in, 0, sizeof in);
        memset(sent_len, 0, sizeof sent_len);
        in.host_connected = false;   // the board's own protocol stays idle; ours is in front
    }

    void feed(uint8_t b) {
        bool ends = model.endsLine(b);
        if (ends) oracle.beginLine(model.acceptLine());
        else oracle.outsideLines();
        protocol.receive(b);
        model.push(b);
        if (ends && protocol.expectedSeq() != model.expected())
            violation("protocol and model disagree on the expected seq", protocol.expectedSeq(), model.expected());
    }
    void feed(const char *s, size_t n) {
        for (size_t i = 0; i < n; ++i) feed(static_cast<uint8_t>(s[i]));
    }
    // body + "*CRC\n" (CRC right, or wrong on request); remembered for retransmission.
    void frame(const char *body, size_t n, bool damage) {
        if (n > kMaxHostLine) n = kMaxHostLine;
        char line[kMaxHostLine + 16];
        memcpy(line, body, n);
        uint32_t crc = crcBitwise(reinterpret_cast<const uint8_t *>(body), n) ^ (damage ? 1u : 0u);
        int len = snprintf(line + n, 12, "*%08lX\n", static_cast<unsigned long>(crc)) + static_cast<int>(n);
        feed(line, static_cast<size_t>(len));
        if (static_cast<size_t>(len) <= kMaxHostLine + 1) {
            memcpy(sent[sent_next], line, static_cast<size_t>(len));
            sent_len[sent_next] = static_cast<uint16_t>(len);
            sent_next = static_cast<uint8_t>((sent_next + 1) % 8);
        }
    }
    void tickBoard(int n) {
        oracle.outsideLines();
        for (int i = 0; i < n; ++i) {
            board.tick(in, out);
            protocol.tick(++tick);
            sink.drain();
        }
    }
    // A command line from the schema's command table, joint names and numbers from the input.
    size_t command(Input &d, char *buf, size_t room) {
        size_t len = static_cast<size_t>(snprintf(buf, room, "%u ", next_seq));
        uint8_t c = static_cast<uint8_t>(d.byte() % static_cast<uint8_t>(Command::Count_));
        len += static_cast<size_t>(snprintf(buf + len, room - len, "%s", tables::kCommands[c].name));
        uint8_t nargs = static_cast<uint8_t>(d.byte() % 5);
        for (uint8_t a = 0; a < nargs && len + 40 < room; ++a) {
            uint8_t kind = d.byte();
            const char *name = board.jointName(static_cast<uint8_t>(kind % board.jointCount()));
            int v = static_cast<int>(static_cast<unsigned>(d.byte()) << 8 | d.byte()) - 2000;
            switch ((kind >> 4) % 6) {
            case 0: len += static_cast<size_t>(snprintf(buf + len, room - len, " %s=%d", name, v)); break;
            case 1: len += static_cast<size_t>(snprintf(buf + len, room - len, " %s", name)); break;
            case 2: len += static_cast<size_t>(snprintf(buf + len, room - len, " %d", v / 100)); break;
            case 3: len += static_cast<size_t>(snprintf(buf + len, room - len, " 0.%03d", v & 0x3FF)); break;
            case 4:
                len += static_cast<size_t>(snprintf(buf + len, room - len, " %s", (kind & 1) ? "pd" : "adrc"));
                break;
            default:
                len += static_cast<size_t>(snprintf(buf + len, room - len, " %de%d", v % 10, (kind & 7) - 3));
                break;
            }
        }
        return len < room ? len : room - 1;
    }

    void run(Input &d) {
        while (d.more()) {
            uint8_t op = d.byte();
            switch (op % 9) {
            case 0: {   // raw bytes
                uint8_t n = static_cast<uint8_t>(d.byte() % 64);
                for (uint8_t i = 0; i < n && d.more(); ++i) feed(d.byte());
                break;
            }
            case 1:   // a frame with the right (or a wrong) CRC around any bytes
            case 2: {
                char body[kMaxHostLine];
                uint8_t n = static_cast<uint8_t>(d.byte() % 100);
                size_t len = 0;
                for (uint8_t i = 0; i < n && d.more(); ++i) body[len++] = static_cast<char>(d.byte());
                frame(body, len, op % 9 == 2 && (op & 0x80));
                break;
            }
            case 3:   // a well-formed command with the seq a host would use
            case 4: {
                char body[kMaxHostLine];
                size_t len = command(d, body, sizeof body);
                frame(body, len, false);
                if (!(op & 0x40)) next_seq = static_cast<uint16_t>(next_seq == 65535u ? 1u : next_seq + 1u);
                break;
            }
            case 5: {   // retransmit one of the last frames (go-back-N)
                uint8_t back = static_cast<uint8_t>(d.byte() % 8);
                uint8_t count = static_cast<uint8_t>(1 + d.byte() % 4);
                for (uint8_t k = 0; k < count; ++k) {
                    uint8_t i = static_cast<uint8_t>((sent_next + 16 - 1 - back + k) % 8);
                    if (sent_len[i]) feed(sent[i], sent_len[i]);
                }
                break;
            }
            case 6: {   // hello with a nonce (or without), starting a session at some seq
                char body[48];
                uint16_t seq = static_cast<uint16_t>(1 + ((d.byte() << 8 | d.byte()) % 65535));
                uint32_t nonce = static_cast<uint32_t>(d.byte()) * 0x01010101u;
                size_t len =
                    (op & 0x80)
                        ? static_cast<size_t>(snprintf(body, sizeof body, "%lu hello", static_cast<unsigned long>(seq)))
                        : static_cast<size_t>(snprintf(body, sizeof body, "%lu hello %08lX",
                                                       static_cast<unsigned long>(seq),
                                                       static_cast<unsigned long>(nonce)));
                frame(body, len, false);
                next_seq = static_cast<uint16_t>(seq == 65535u ? 1u : seq + 1u);
                break;
            }
            case 7: tickBoard(1 + d.byte() % 4); break;
            default:   // the host closes or opens the port
                oracle.outsideLines();
                connected = !connected;
                protocol.hostConnected(connected);
                model.reset();
                break;
            }
        }
        tickBoard(2);
    }
};

}   // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    if (size == 0) return 0;
    static const size_t kCapacities[4] = {4096, 2048, 900, 120};
    Input d = {data + 1, size - 1};
    // A fresh board and protocol per input, built in static storage (a heap allocation of
    // this size per run costs more than the run under ASan).
    alignas(Harness) static unsigned char storage[sizeof(Harness)];
    Harness *h = new (storage) Harness(kCapacities[data[0] & 3]);
    h->run(d);
    h->~Harness();
    return 0;
}
