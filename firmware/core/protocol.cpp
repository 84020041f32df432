// Host link protocol (docs/protocol.md). No heap, no recursion, no double, no printf:
// numbers are parsed and formatted with integer code so the Cortex-M3 build pulls in no
// double helpers.
#include "protocol.h"

#include "crc16.h"

namespace edarm {

const uint16_t kCrc16Table[256] = {
    0x0000, 0x1021, 0x2042, 0x3063, 0x4084, 0x50A5, 0x60C6, 0x70E7, 0x8108, 0x9129, 0xA14A, 0xB16B,
    0xC18C, 0xD1AD, 0xE1CE, 0xF1EF, 0x1231, 0x0210, 0x3273, 0x2252, 0x52B5, 0x4294, 0x72F7, 0x62D6,
    0x9339, 0x8318, 0xB37B, 0xA35A, 0xD3BD, 0xC39C, 0xF3FF, 0xE3DE, 0x2462, 0x3443, 0x0420, 0x1401,
    0x64E6, 0x74C7, 0x44A4, 0x5485, 0xA56A, 0xB54B, 0x8528, 0x9509, 0xE5EE, 0xF5CF, 0xC5AC, 0xD58D,
    0x3653, 0x2672, 0x1611, 0x0630, 0x76D7, 0x66F6, 0x5695, 0x46B4, 0xB75B, 0xA77A, 0x9719, 0x8738,
    0xF7DF, 0xE7FE, 0xD79D, 0xC7BC, 0x48C4, 0x58E5, 0x6886, 0x78A7, 0x0840, 0x1861, 0x2802, 0x3823,
    0xC9CC, 0xD9ED, 0xE98E, 0xF9AF, 0x8948, 0x9969, 0xA90A, 0xB92B, 0x5AF5, 0x4AD4, 0x7AB7, 0x6A96,
    0x1A71, 0x0A50, 0x3A33, 0x2A12, 0xDBFD, 0xCBDC, 0xFBBF, 0xEB9E, 0x9B79, 0x8B58, 0xBB3B, 0xAB1A,
    0x6CA6, 0x7C87, 0x4CE4, 0x5CC5, 0x2C22, 0x3C03, 0x0C60, 0x1C41, 0xEDAE, 0xFD8F, 0xCDEC, 0xDDCD,
    0xAD2A, 0xBD0B, 0x8D68, 0x9D49, 0x7E97, 0x6EB6, 0x5ED5, 0x4EF4, 0x3E13, 0x2E32, 0x1E51, 0x0E70,
    0xFF9F, 0xEFBE, 0xDFDD, 0xCFFC, 0xBF1B, 0xAF3A, 0x9F59, 0x8F78, 0x9188, 0x81A9, 0xB1CA, 0xA1EB,
    0xD10C, 0xC12D, 0xF14E, 0xE16F, 0x1080, 0x00A1, 0x30C2, 0x20E3, 0x5004, 0x4025, 0x7046, 0x6067,
    0x83B9, 0x9398, 0xA3FB, 0xB3DA, 0xC33D, 0xD31C, 0xE37F, 0xF35E, 0x02B1, 0x1290, 0x22F3, 0x32D2,
    0x4235, 0x5214, 0x6277, 0x7256, 0xB5EA, 0xA5CB, 0x95A8, 0x8589, 0xF56E, 0xE54F, 0xD52C, 0xC50D,
    0x34E2, 0x24C3, 0x14A0, 0x0481, 0x7466, 0x6447, 0x5424, 0x4405, 0xA7DB, 0xB7FA, 0x8799, 0x97B8,
    0xE75F, 0xF77E, 0xC71D, 0xD73C, 0x26D3, 0x36F2, 0x0691, 0x16B0, 0x6657, 0x7676, 0x4615, 0x5634,
    0xD94C, 0xC96D, 0xF90E, 0xE92F, 0x99C8, 0x89E9, 0xB98A, 0xA9AB, 0x5844, 0x4865, 0x7806, 0x6827,
    0x18C0, 0x08E1, 0x3882, 0x28A3, 0xCB7D, 0xDB5C, 0xEB3F, 0xFB1E, 0x8BF9, 0x9BD8, 0xABBB, 0xBB9A,
    0x4A75, 0x5A54, 0x6A37, 0x7A16, 0x0AF1, 0x1AD0, 0x2AB3, 0x3A92, 0xFD2E, 0xED0F, 0xDD6C, 0xCD4D,
    0xBDAA, 0xAD8B, 0x9DE8, 0x8DC9, 0x7C26, 0x6C07, 0x5C64, 0x4C45, 0x3CA2, 0x2C83, 0x1CE0, 0x0CC1,
    0xEF1F, 0xFF3E, 0xCF5D, 0xDF7C, 0xAF9B, 0xBFBA, 0x8FD9, 0x9FF8, 0x6E17, 0x7E36, 0x4E55, 0x5E74,
    0x2E93, 0x3EB2, 0x0ED1, 0x1EF0,
};

namespace {

const char *const kErrorNames[] = {
    "OK", "E_CRC", "E_SEQ", "E_TOO_LONG", "E_SYNTAX", "E_UNKNOWN", "E_JOINT", "E_RANGE",
    "E_NOT_HOMED", "E_FAULT", "E_ESTOP", "E_BUSY", "E_QUEUE_FULL", "E_VALUE",
};
static_assert(sizeof(kErrorNames) / sizeof(kErrorNames[0]) == static_cast<unsigned>(ErrorCode::Count_),
              "every ErrorCode needs a wire name");

const char *const kJointFaultNames[] = {"STALL", "FOLLOWING", "ENCODER", "OVERCURRENT", "LIMIT_SWITCH",
                                        "HOMING_TIMEOUT"};
const char *const kBoardFaultNames[] = {"ESTOP", "HOST_TIMEOUT"};
const char *const kHelp = "commands=hello,status,help,move,step,ctl,pd,relay,home,stop,estop,clear,telem,q,qclear";

const uint8_t kMaxTextField = 64;   // longest firmware version / config hash printed in hello

// Worst case of every line the board writes, so that none is ever cut:
//   status reply "ok 65535 " + 13 board fields (names + 10-digit values)        = 209
//   per joint " name:" + 3 x int32 + drive "-9.999" + current "-99.99" + controller,
//   "approaching", 2 x 4 hex digits and 8 commas                                  = 19 + kMaxJointName + ... = 94
//   "*CRC\n"                                                                        = 6
static const uint16_t kWorstJoint = 1 + kMaxJointName + 1 + 3 * 11 + 6 + 6 + 4 + 11 + 4 + 4 + 8;
static const uint16_t kWorstStatus = 209 + kMaxJoints * kWorstJoint + 6;
static_assert(kWorstStatus <= kMaxBoardLine, "kMaxBoardLine must hold the longest status line");
static_assert(12 + 4 + 64 + 8 + 14 + 15 + 8 + 64 + 21 + 11 + 12 + 9 + 7 + kMaxJoints * (kMaxJointName + 1) + 6
                  <= kMaxBoardLine, "kMaxBoardLine must hold the longest hello");

bool streq(const char *a, const char *b) {
    while (*a && *a == *b) { ++a; ++b; }
    return *a == *b;
}

int hexDigit(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    return -1;
}

// Outcome of reading a number token.
enum class Num : uint8_t { Ok, NotANumber, Overflow };

Num parseU32(const char *s, uint32_t max, uint32_t &out) {
    if (!*s) return Num::NotANumber;
    uint32_t v = 0;
    for (; *s; ++s) {
        if (*s < '0' || *s > '9') return Num::NotANumber;
        uint32_t d = static_cast<uint32_t>(*s - '0');
        if (v > (max - d) / 10u) {
            // keep checking that the rest are digits so "12x" stays a syntax error
            for (++s; *s; ++s)
                if (*s < '0' || *s > '9') return Num::NotANumber;
            return Num::Overflow;
        }
        v = v * 10u + d;
    }
    out = v;
    return Num::Ok;
}

Num parseI32(const char *s, int32_t &out) {
    bool neg = false;
    if (*s == '-' || *s == '+') { neg = (*s == '-'); ++s; }
    uint32_t mag = 0;
    Num r = parseU32(s, neg ? 2147483648u : 2147483647u, mag);
    if (r != Num::Ok) return r;
    out = neg ? static_cast<int32_t>(0u - mag) : static_cast<int32_t>(mag);
    return Num::Ok;
}

// [+-]digits[.digits][(e|E)[+-]digits] in float arithmetic only. At most 9 significant
// digits are kept (float holds ~7); |value| must stay below ~1e30.
Num parseFloat(const char *s, float &out) {
    bool neg = false;
    if (*s == '-' || *s == '+') { neg = (*s == '-'); ++s; }
    uint32_t mant = 0;
    int digits = 0, exp10 = 0;
    bool any = false;
    for (; *s >= '0' && *s <= '9'; ++s) {
        any = true;
        if (digits < 9) { mant = mant * 10u + static_cast<uint32_t>(*s - '0'); if (mant) ++digits; }
        else ++exp10;
    }
    if (*s == '.') {
        ++s;
        for (; *s >= '0' && *s <= '9'; ++s) {
            any = true;
            if (digits < 9) { mant = mant * 10u + static_cast<uint32_t>(*s - '0'); if (mant) ++digits; --exp10; }
        }
    }
    if (!any) return Num::NotANumber;
    if (*s == 'e' || *s == 'E') {
        ++s;
        bool eneg = false;
        if (*s == '-' || *s == '+') { eneg = (*s == '-'); ++s; }
        uint32_t e = 0;
        if (parseU32(s, 99u, e) != Num::Ok) return Num::NotANumber;
        exp10 += eneg ? -static_cast<int>(e) : static_cast<int>(e);
    } else if (*s) {
        return Num::NotANumber;
    }
    float v = static_cast<float>(mant);
    if (mant != 0) {
        if (exp10 + digits > 30) return Num::Overflow;
        if (exp10 + digits < -30) exp10 = -60;   // underflows to zero below
        // One multiply or divide by an exact-ish power of ten keeps the rounding error small.
        float p = 1.0f;
        int e = exp10 < 0 ? -exp10 : exp10;
        for (; e > 0 && p < 1e30f; --e) p *= 10.0f;
        v = exp10 < 0 ? (e > 0 ? 0.0f : v / p) : v * p;
    }
    out = (neg && v != 0.0f) ? -v : v;   // "-0" is plain 0
    return Num::Ok;
}

} // namespace

const char *errorCodeName(ErrorCode code) {
    unsigned i = static_cast<unsigned>(code);
    return i < static_cast<unsigned>(ErrorCode::Count_) ? kErrorNames[i] : "?";
}

const char *controllerName(ControllerKind kind) {
    switch (kind) {
    case ControllerKind::Off: return "off";
    case ControllerKind::Adrc: return "adrc";
    case ControllerKind::Pd: return "pd";
    case ControllerKind::Relay: return "relay";
    }
    return "?";
}

const char *homingStateName(HomingState state) {
    switch (state) {
    case HomingState::NotHomed: return "not_homed";
    case HomingState::Seeking: return "seeking";
    case HomingState::BackingOff: return "backing_off";
    case HomingState::Approaching: return "approaching";
    case HomingState::Parking: return "parking";
    case HomingState::Homed: return "homed";
    case HomingState::Failed: return "failed";
    }
    return "?";
}

const char *resetCauseName(ResetCause cause) {
    switch (cause) {
    case ResetCause::PowerOn: return "power_on";
    case ResetCause::Watchdog: return "watchdog";
    case ResetCause::Software: return "software";
    case ResetCause::User: return "user";
    }
    return "?";
}

// Builds one board line in a fixed buffer; finish() appends "*CRC\n". Text that would not
// fit is cut (and flagged), never written past the buffer. Written for the Cortex-M3: every
// field is copied with one bounds check and a local index (a char store may alias the
// members, so a loop over ch() would reload them per character), and floats are checked
// through their bits, not with soft-float compares.
class Protocol::LineWriter {
public:
    LineWriter() : len_(0), crc_(kCrc16Init), cut_(false), finished_(false) {}
    // Copies a field and runs the CRC over it in the same loop (no second pass over the
    // line at finish(), and no memcpy call for a 1-6 byte field).
    void put(const char *s, uint16_t n) {
        uint16_t len = len_;
        if (n > kBody - len) { n = static_cast<uint16_t>(kBody - len); cut_ = true; }
        char *out = buf_ + len;
        uint32_t crc = crc_;
        for (uint16_t i = 0; i < n; ++i) {
            uint8_t c = static_cast<uint8_t>(s[i]);
            out[i] = static_cast<char>(c);
            crc = (crc << 8) ^ kCrc16Table[((crc >> 8) ^ c) & 0xFFu];
        }
        crc_ = crc;
        len_ = static_cast<uint16_t>(len + n);
    }
    void ch(char c) { put(&c, 1); }
    void str(const char *s, uint16_t max = 0xFFFFu) {
        if (!s) return;
        uint16_t len = len_;
        uint16_t room = static_cast<uint16_t>(kBody - len);
        char *out = buf_ + len;
        uint32_t crc = crc_;
        uint16_t i = 0;
        for (; i < max && s[i]; ++i) {
            if (i == room) { cut_ = true; break; }
            uint8_t c = static_cast<uint8_t>(s[i]);
            out[i] = static_cast<char>(c);
            crc = (crc << 8) ^ kCrc16Table[((crc >> 8) ^ c) & 0xFFu];
        }
        crc_ = crc;
        len_ = static_cast<uint16_t>(len + i);
    }
    void u32(uint32_t v) {
        char tmp[10];
        int n = 10;
        do { tmp[--n] = static_cast<char>('0' + v % 10u); v /= 10u; } while (v);
        put(tmp + n, static_cast<uint16_t>(10 - n));
    }
    void i32(int32_t v) {
        if (v < 0) { ch('-'); u32(0u - static_cast<uint32_t>(v)); }
        else u32(static_cast<uint32_t>(v));
    }
    void hex(uint32_t v, int min_digits) {
        static const char kHex[] = "0123456789ABCDEF";
        char tmp[8];
        int n = 8;
        do { tmp[--n] = kHex[v & 0xFu]; v >>= 4; } while (v || 8 - n < min_digits);
        put(tmp + n, static_cast<uint16_t>(8 - n));
    }
    void seq(uint16_t s) {
        if (s) u32(s);
        else ch('-');
    }
    // Fixed-point with `decimals` places (0..3), rounded half away from zero; the magnitude
    // (in units of 10^-decimals) is clamped to max_scaled.
    void fixed(float v, int decimals, uint32_t max_scaled = 2147483000u) {
        static const int32_t kScale[] = {1, 10, 100, 1000};
        // bits of 2147483000 / 10^d, the largest |v| that still fits an int32 once scaled
        static const uint32_t kLimitBits[] = {0x4EFFFFFBu, 0x4D4CCCC9u, 0x4BA3D707u, 0x4A03126Cu};
        uint32_t bits;
        memcpyFloat(bits, v);
        uint32_t abs_bits = bits & 0x7FFFFFFFu;
        if (abs_bits > 0x7F800000u) { put("nan", 3); return; }
        bool neg = (bits >> 31) != 0 && abs_bits != 0;
        // 2 x 10^d: |v| * 2 x 10^d rounded down, +1, halved = |v| x 10^d rounded half up,
        // with one soft-float multiply and no add.
        static const float kTwiceScale[] = {2.0f, 20.0f, 200.0f, 2000.0f};
        int32_t scale = kScale[decimals];
        uint32_t mag;
        if (abs_bits > kLimitBits[decimals]) {
            mag = 2147483000u;
        } else {
            float a;
            memcpyFloatBack(a, abs_bits);
            mag = (static_cast<uint32_t>(a * kTwiceScale[decimals]) + 1u) >> 1;
        }
        if (mag > max_scaled) mag = max_scaled;
        if (mag == 0) neg = false;
        char tmp[16];
        int n = 16;
        if (decimals) {
            uint32_t frac = mag % static_cast<uint32_t>(scale);
            for (int d = 0; d < decimals; ++d) { tmp[--n] = static_cast<char>('0' + frac % 10u); frac /= 10u; }
            tmp[--n] = '.';
        }
        uint32_t whole = mag / static_cast<uint32_t>(scale);
        do { tmp[--n] = static_cast<char>('0' + whole % 10u); whole /= 10u; } while (whole);
        if (neg) tmp[--n] = '-';
        put(tmp + n, static_cast<uint16_t>(16 - n));
    }
    void finish() {
        if (finished_) return;
        finished_ = true;
        static const char kHex[] = "0123456789ABCDEF";
        uint16_t crc = static_cast<uint16_t>(crc_);   // == crc16(buf_, len_)
        char *out = buf_ + len_;
        out[0] = '*';
        out[1] = kHex[(crc >> 12) & 0xFu];
        out[2] = kHex[(crc >> 8) & 0xFu];
        out[3] = kHex[(crc >> 4) & 0xFu];
        out[4] = kHex[crc & 0xFu];
        out[5] = '\n';
        len_ = static_cast<uint16_t>(len_ + 6);
    }
    void reset() { len_ = 0; crc_ = kCrc16Init; cut_ = false; finished_ = false; }
    const uint8_t *data() const { return reinterpret_cast<const uint8_t *>(buf_); }
    uint16_t size() const { return len_; }
    bool cut() const { return cut_; }

private:
    static void memcpyFloat(uint32_t &bits, float v) {
        const unsigned char *src = reinterpret_cast<const unsigned char *>(&v);
        unsigned char *dst = reinterpret_cast<unsigned char *>(&bits);
        for (unsigned i = 0; i < sizeof bits; ++i) dst[i] = src[i];
    }
    static void memcpyFloatBack(float &v, uint32_t bits) {
        const unsigned char *src = reinterpret_cast<const unsigned char *>(&bits);
        unsigned char *dst = reinterpret_cast<unsigned char *>(&v);
        for (unsigned i = 0; i < sizeof bits; ++i) dst[i] = src[i];
    }
    static const uint16_t kBody = kMaxBoardLine - 6;   // room for "*CRC\n"
    char buf_[kMaxBoardLine];
    uint16_t len_;
    uint32_t crc_;   // CRC-16 of buf_[0, len_) in a 32-bit accumulator (see crc16.h)
    bool cut_;
    bool finished_;
};

Protocol::Protocol(BoardControl &board, const BoardInfo &info, ByteSink &tx)
    : board_(board), info_(info), tx_(tx), line_len_(0), line_overflow_(false), expected_seq_(1),
      history_next_(0), telemetry_hz_(0), telemetry_acc_(0), last_tick_(0), ticked_(false),
      hello_pending_(true), reported_board_faults_(0), reported_moving_(0),
      async_synced_(false), last_code_(ErrorCode::Ok) {
    for (uint8_t i = 0; i < kSeqHistory; ++i) { history_[i].seq = 0; history_[i].len = 0; }
    for (uint8_t j = 0; j < kMaxJoints; ++j) {
        reported_joint_faults_[j] = 0;
        reported_homing_[j] = static_cast<uint8_t>(HomingState::NotHomed);
    }
    ProtocolCounters zero = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    counters_ = zero;
    flushHello();
}

void Protocol::flushHello() {
    if (!hello_pending_) return;
    LineWriter w;
    writeHello(0, w);
    if (sendLine(w, false, 0)) hello_pending_ = false;
}

void Protocol::announce() {
    hello_pending_ = true;
    flushHello();
}

void Protocol::hostConnected(bool connected) {
    line_len_ = 0;
    line_overflow_ = false;
    telemetry_hz_ = 0;
    if (connected) {
        // Faults still latched are reported again to the new host, after its hello.
        reported_board_faults_ = 0;
        for (uint8_t j = 0; j < kMaxJoints; ++j) reported_joint_faults_[j] = 0;
        announce();
    } else {
        hello_pending_ = false;
    }
}

bool Protocol::receive(uint8_t byte) {
    if (byte == '\n' || byte == '\r') {
        if (line_overflow_) {
            ++counters_.lines;
            ++counters_.too_long;
            LineWriter w;
            errorLine(0, ErrorCode::TooLong, w);
            w.str(" max=");
            w.u32(kMaxHostLine);
            sendLine(w, true, 0);
        } else if (line_len_ > 0) {
            line_[line_len_] = '\0';
            handleLine(line_, line_len_);
        }
        bool ended = line_overflow_ || line_len_ > 0;
        line_len_ = 0;
        line_overflow_ = false;
        return ended;
    }
    if (line_overflow_) return false;
    if (line_len_ >= kMaxHostLine) {
        line_overflow_ = true;   // discard the rest of this line, answer at its end
        return false;
    }
    line_[line_len_++] = static_cast<char>(byte);
    return false;
}

void Protocol::handleLine(char *line, uint16_t len) {
    ++counters_.lines;
    // Framed iff it ends in '*' + 4 hex digits; any other '*' means a damaged frame.
    int32_t star = -1;
    for (int32_t i = static_cast<int32_t>(len) - 1; i >= 0; --i)
        if (line[i] == '*') { star = i; break; }
    if (star >= 0) {
        uint16_t body_len = static_cast<uint16_t>(star);
        uint16_t want = crc16(reinterpret_cast<const uint8_t *>(line), body_len);
        bool well_formed = (len - body_len) == 5;
        uint16_t got = 0;
        for (uint16_t i = static_cast<uint16_t>(body_len + 1); well_formed && i < len; ++i) {
            int d = hexDigit(line[i]);
            if (d < 0) well_formed = false;
            else got = static_cast<uint16_t>((got << 4) | static_cast<uint16_t>(d));
        }
        if (!well_formed || got != want) {
            ++counters_.crc_errors;
            LineWriter w;
            errorLine(0, ErrorCode::Crc, w);
            if (well_formed) { w.str(" reason=mismatch want="); w.hex(want, 4); }
            else w.str(" reason=malformed");
            sendLine(w, true, 0);
            return;
        }
        line[body_len] = '\0';
        handleFrame(line, body_len, want);
        return;
    }
    handleUnframed(line, len);
}

namespace {
bool printable(const char *s, uint16_t len) {
    for (uint16_t i = 0; i < len; ++i)
        if (s[i] < 0x20 || s[i] > 0x7E) return false;
    return true;
}
// Splits on runs of spaces, in place. Returns the token count, or kMaxTokens + 1 if more.
uint8_t tokenize(char *s, char **tok) {
    uint8_t n = 0;
    while (*s) {
        while (*s == ' ') *s++ = '\0';
        if (!*s) break;
        if (n == kMaxTokens) return static_cast<uint8_t>(kMaxTokens + 1);
        tok[n++] = s;
        while (*s && *s != ' ') ++s;
    }
    return n;
}
} // namespace

void Protocol::handleUnframed(char *line, uint16_t len) {
    char *tok[kMaxTokens];
    bool text = printable(line, len);
    uint8_t ntok = text ? tokenize(line, tok) : 0;
    LineWriter w;
    if (ntok == 1 && (streq(tok[0], "hello") || streq(tok[0], "status") || streq(tok[0], "help"))) {
        // Read-only, so a person may type it; no seq effects (not a frame).
        execute(0, tok, ntok, w);
        sendLine(w, true, 0);
        return;
    }
    if (text && ntok == 0) return;   // a line of spaces
    // Anything else needs seq and CRC (nothing without them can move a motor).
    ++counters_.crc_errors;
    errorLine(0, ErrorCode::Crc, w);
    w.str(" reason=missing");
    sendLine(w, true, 0);
}

void Protocol::handleFrame(char *body, uint16_t len, uint16_t frame_crc) {
    LineWriter w;
    char *tok[kMaxTokens];
    uint32_t seq32 = 0;
    uint8_t ntok = printable(body, len) ? tokenize(body, tok) : 0;
    if (ntok == 0 || parseU32(tok[0], 65535u, seq32) != Num::Ok || seq32 == 0) {
        errorLine(0, ErrorCode::Syntax, w);
        w.str(ntok == 0 ? " reason=bytes" : " reason=seq");
        sendLine(w, true, 0);
        return;
    }
    uint16_t seq = static_cast<uint16_t>(seq32);
    bool is_hello = ntok == 2 && streq(tok[1], "hello");
    if (is_hello) {
        // Resynchronise: a new session starts, older seqs are forgotten.
        for (uint8_t i = 0; i < kSeqHistory; ++i) history_[i].seq = 0;
        expected_seq_ = seq;
    }
    if (seq != expected_seq_) {
        const HistoryEntry *h = findHistory(seq);
        if (h && h->frame_crc == frame_crc) {
            ++counters_.duplicates;
            board_.hostActivity();
            if (h->replay && ntok >= 2 && ntok <= kMaxTokens) {
                execute(seq, tok + 1, static_cast<uint8_t>(ntok - 1), w);
            } else if (h->len) {
                tx_.space() >= h->len ? (void)tx_.write(reinterpret_cast<const uint8_t *>(h->reply), h->len)
                                      : (void)++counters_.reply_drops;
                return;
            } else {
                // Reply was too long to keep: its first words say what happened.
                errorLine(seq, h->code, w);
            }
            sendLine(w, true, 0);
            return;
        }
        ++counters_.seq_errors;
        errorLine(seq, ErrorCode::Seq, w);
        w.str(" expected=");
        w.u32(expected_seq_);
        sendLine(w, true, 0);
        return;
    }
    // The expected frame: applied exactly once, whatever the command's outcome.
    ++counters_.frames_accepted;
    expected_seq_ = static_cast<uint16_t>(seq == 65535u ? 1u : seq + 1u);
    board_.hostActivity();
    bool replay;
    if (ntok > kMaxTokens) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=args");
        replay = false;
    } else if (ntok < 2) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=command");
        replay = false;
    } else {
        replay = execute(seq, tok + 1, static_cast<uint8_t>(ntok - 1), w);
    }
    remember(seq, frame_crc, replay, w);
    sendLine(w, true, 0);
}

void Protocol::remember(uint16_t seq, uint16_t frame_crc, bool replay, LineWriter &w) {
    w.finish();
    HistoryEntry &h = history_[history_next_];
    history_next_ = static_cast<uint8_t>((history_next_ + 1) % kSeqHistory);
    h.seq = seq;
    h.frame_crc = frame_crc;
    h.replay = replay ? 1 : 0;
    h.code = last_code_;
    h.len = 0;
    if (!replay && w.size() <= kMaxStoredReply) {
        for (uint16_t i = 0; i < w.size(); ++i) h.reply[i] = static_cast<char>(w.data()[i]);
        h.len = static_cast<uint8_t>(w.size());
    }
}

const Protocol::HistoryEntry *Protocol::findHistory(uint16_t seq) const {
    for (uint8_t i = 0; i < kSeqHistory; ++i)
        if (history_[i].seq == seq) return &history_[i];
    return 0;
}

int8_t Protocol::jointIndex(const char *name) const {
    uint8_t n = board_.jointCount();
    for (uint8_t j = 0; j < n && j < kMaxJoints; ++j)
        if (streq(name, board_.jointName(j))) return static_cast<int8_t>(j);
    return -1;
}

void Protocol::errorLine(uint16_t seq, ErrorCode code, LineWriter &w) {
    last_code_ = code;
    w.reset();
    w.str("err ");
    w.seq(seq);
    w.ch(' ');
    w.str(errorCodeName(code));
}

// Parses name=counts pairs tok[first..ntok). On a problem writes the error and returns false.
bool Protocol::execJoints(uint16_t seq, char **tok, uint8_t ntok, uint8_t first, uint8_t &mask,
                          int32_t targets[kMaxJoints], LineWriter &w) {
    mask = 0;
    for (uint8_t j = 0; j < kMaxJoints; ++j) targets[j] = 0;
    if (ntok <= first) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=args");
        return false;
    }
    for (uint8_t i = first; i < ntok; ++i) {
        char *eq = tok[i];
        while (*eq && *eq != '=') ++eq;
        if (!*eq) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" arg=");
            w.u32(i);
            return false;
        }
        *eq = '\0';
        int8_t j = jointIndex(tok[i]);
        *eq = '=';
        if (j < 0 || (mask & (1u << j))) {
            errorLine(seq, ErrorCode::BadJoint, w);
            w.str(" arg=");
            w.u32(i);
            return false;
        }
        int32_t v = 0;
        Num r = parseI32(eq + 1, v);
        if (r != Num::Ok) {
            errorLine(seq, r == Num::Overflow ? ErrorCode::BadValue : ErrorCode::Syntax, w);
            w.str(" arg=");
            w.u32(i);
            return false;
        }
        mask = static_cast<uint8_t>(mask | (1u << j));
        targets[j] = v;
    }
    return true;
}

void Protocol::replyBoardError(uint16_t seq, ErrorCode code, uint8_t mask, const int32_t *targets,
                               LineWriter &w) {
    errorLine(seq, code, w);
    uint8_t n = board_.jointCount();
    if (code == ErrorCode::OutOfRange && targets) {
        for (uint8_t j = 0; j < n && j < kMaxJoints; ++j) {
            if (!(mask & (1u << j))) continue;
            if (targets[j] < info_.soft_min[j] || targets[j] > info_.soft_max[j]) {
                w.str(" joint=");
                w.str(board_.jointName(j));
                w.str(" min=");
                w.i32(info_.soft_min[j]);
                w.str(" max=");
                w.i32(info_.soft_max[j]);
                return;
            }
        }
    } else if (code == ErrorCode::NotHomed || code == ErrorCode::Faulted || code == ErrorCode::Busy) {
        board_.status(status_);
        for (uint8_t j = 0; j < n && j < kMaxJoints; ++j) {
            if (!(mask & (1u << j))) continue;
            const JointStatus &js = status_.joint[j];
            bool hit = code == ErrorCode::NotHomed ? !(js.flags & kFlagHomed)
                     : code == ErrorCode::Faulted ? js.faults != 0
                     : (js.homing != HomingState::Homed && js.homing != HomingState::NotHomed &&
                        js.homing != HomingState::Failed);
            if (hit) {
                w.str(" joint=");
                w.str(board_.jointName(j));
                return;
            }
        }
    }
}

bool Protocol::execute(uint16_t seq, char **tok, uint8_t ntok, LineWriter &w) {
    const char *cmd = tok[0];
    uint8_t nargs = static_cast<uint8_t>(ntok - 1);
    int32_t targets[kMaxJoints];
    uint8_t mask = 0;
    last_code_ = ErrorCode::Ok;
    w.reset();

    bool read_only = streq(cmd, "hello") || streq(cmd, "status") || streq(cmd, "help");
    if (read_only && nargs != 0) {
        errorLine(seq, ErrorCode::Syntax, w);
        w.str(" reason=args");
        return false;
    }
    if (streq(cmd, "hello")) {
        writeHello(seq, w);
        return true;
    }
    if (streq(cmd, "status")) {
        w.str("ok ");
        w.seq(seq);
        w.ch(' ');
        writeStatusBody(w);
        return true;
    }
    if (streq(cmd, "help")) {
        w.str("ok ");
        w.seq(seq);
        w.ch(' ');
        w.str(kHelp);
        return true;
    }

    ErrorCode r = ErrorCode::Ok;
    bool extra_free = false, extra_hz = false;
    if (streq(cmd, "move") || streq(cmd, "step")) {
        if (!execJoints(seq, tok, ntok, 1, mask, targets, w)) return false;
        r = cmd[0] == 'm' ? board_.moveTo(mask, targets) : board_.stepTo(mask, targets);
    } else if (streq(cmd, "q")) {
        uint32_t ms = 0;
        if (nargs < 2) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" reason=args");
            return false;
        }
        Num n = parseU32(tok[1], 65535u, ms);
        if (n != Num::Ok || ms == 0) {
            errorLine(seq, n == Num::NotANumber ? ErrorCode::Syntax : ErrorCode::BadValue, w);
            w.str(" arg=1");
            return false;
        }
        if (!execJoints(seq, tok, ntok, 2, mask, targets, w)) return false;
        r = board_.queuePush(mask, targets, static_cast<uint16_t>(ms));
        extra_free = true;
    } else if (streq(cmd, "ctl")) {
        if (nargs != 2) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" reason=args");
            return false;
        }
        int8_t j = jointIndex(tok[1]);
        if (j < 0) {
            errorLine(seq, ErrorCode::BadJoint, w);
            w.str(" arg=1");
            return false;
        }
        ControllerKind kind;
        if (streq(tok[2], "adrc")) kind = ControllerKind::Adrc;
        else if (streq(tok[2], "pd")) kind = ControllerKind::Pd;
        else if (streq(tok[2], "off")) kind = ControllerKind::Off;
        else {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" arg=2");
            return false;
        }
        mask = static_cast<uint8_t>(1u << j);
        r = board_.setController(static_cast<uint8_t>(j), kind);
    } else if (streq(cmd, "pd") || streq(cmd, "relay")) {
        // pd JOINT KP TD  |  relay JOINT AMPLITUDE HYSTERESIS: a joint and two numbers >= 0.
        if (nargs != 3) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" reason=args");
            return false;
        }
        int8_t j = jointIndex(tok[1]);
        if (j < 0) {
            errorLine(seq, ErrorCode::BadJoint, w);
            w.str(" arg=1");
            return false;
        }
        float gain[2] = {0.0f, 0.0f};
        for (uint8_t i = 0; i < 2; ++i) {
            Num n = parseFloat(tok[2 + i], gain[i]);
            if (n != Num::Ok || gain[i] < 0.0f) {
                errorLine(seq, n == Num::NotANumber ? ErrorCode::Syntax : ErrorCode::BadValue, w);
                w.str(" arg=");
                w.u32(2u + i);
                return false;
            }
        }
        mask = static_cast<uint8_t>(1u << j);
        r = cmd[0] == 'p' ? board_.setPdGains(static_cast<uint8_t>(j), gain[0], gain[1])
                          : board_.setRelay(static_cast<uint8_t>(j), gain[0], gain[1]);
    } else if (streq(cmd, "home")) {
        uint8_t n = board_.jointCount();
        if (nargs == 0) {
            mask = static_cast<uint8_t>((1u << (n < kMaxJoints ? n : kMaxJoints)) - 1u);
        } else {
            for (uint8_t i = 1; i < ntok; ++i) {
                int8_t j = jointIndex(tok[i]);
                if (j < 0 || (mask & (1u << j))) {
                    errorLine(seq, ErrorCode::BadJoint, w);
                    w.str(" arg=");
                    w.u32(i);
                    return false;
                }
                mask = static_cast<uint8_t>(mask | (1u << j));
            }
        }
        r = board_.home(mask);
    } else if (streq(cmd, "telem")) {
        uint32_t hz = 0;
        Num n = nargs == 1 ? parseU32(tok[1], 65535u, hz) : Num::NotANumber;
        if (nargs != 1 || n == Num::NotANumber) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(nargs != 1 ? " reason=args" : " arg=1");
            return false;
        }
        if (n == Num::Overflow || hz > info_.telemetry_max_hz) {
            errorLine(seq, ErrorCode::BadValue, w);
            w.str(" arg=1 max=");
            w.u32(info_.telemetry_max_hz);
            return false;
        }
        if (hz != telemetry_hz_) {
            telemetry_hz_ = static_cast<uint16_t>(hz);
            uint32_t tps = ticksPerSecond();
            // First line on the next tick, then evenly spaced.
            telemetry_acc_ = tps > hz ? tps - hz : 0;
        }
        extra_hz = true;
    } else if (streq(cmd, "stop") || streq(cmd, "estop") || streq(cmd, "clear") || streq(cmd, "qclear")) {
        if (nargs != 0) {
            errorLine(seq, ErrorCode::Syntax, w);
            w.str(" reason=args");
            return false;
        }
        if (streq(cmd, "stop")) r = board_.stop();
        else if (streq(cmd, "estop")) board_.estop();
        else if (streq(cmd, "clear")) r = board_.clear();
        else r = board_.queueClear();
    } else {
        errorLine(seq, ErrorCode::UnknownCommand, w);
        return false;
    }

    if (r != ErrorCode::Ok) {
        replyBoardError(seq, r, mask, targets, w);
        if (r == ErrorCode::QueueFull) {
            w.str(" free=0");
        }
        return false;
    }
    w.str("ok ");
    w.seq(seq);
    if (extra_free) {
        board_.status(status_);
        w.str(" free=");
        w.u32(status_.queue_free);
    }
    if (extra_hz) {
        w.str(" hz=");
        w.u32(telemetry_hz_);
    }
    return false;
}

void Protocol::writeHello(uint16_t seq, LineWriter &w) {
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    w.reset();
    w.str("hello ");
    w.seq(seq);
    w.str(" fw=");
    w.str(info_.firmware_version, kMaxTextField);
    w.str(" proto=");
    w.u32(kProtocolVersion);
    w.str(" boot=");
    w.hex(info_.boot_id, 8);
    w.str(" reset=");
    w.str(resetCauseName(info_.reset_cause));
    w.str(" config=");
    w.str(info_.config_hash, kMaxTextField);
    w.str(" period_us=");
    w.u32(info_.sample_period_us);
    w.str(" tmax=");
    w.u32(info_.telemetry_max_hz);
    w.str(" queue=");
    w.u32(info_.queue_capacity);
    w.str(" joints=");
    w.u32(n);
    w.str(" names=");
    for (uint8_t j = 0; j < n; ++j) {
        if (j) w.ch(',');
        w.str(board_.jointName(j), kMaxJointName);
    }
}

void Protocol::writeStatusBody(LineWriter &w) {
    board_.status(status_);
    const BoardStatus &s = status_;
    w.str("tick=");
    w.u32(s.tick);
    w.str(" bf=");
    w.hex(s.faults, 1);
    w.str(" ovr=");
    w.u32(s.overruns);
    w.str(" qf=");
    w.u32(s.queue_free);
    // Setpoints waiting = capacity - free (BoardStatus::queue_depth is the capacity on the
    // real Board; hello reports it as queue=).
    w.str(" qd=");
    w.u32(s.queue_free < info_.queue_capacity ? static_cast<uint32_t>(info_.queue_capacity - s.queue_free) : 0u);
    w.str(" qa=");
    w.u32(s.queue_applied);
    w.str(" fa=");
    w.u32(s.frames_applied);
    w.str(" crc=");
    w.u32(counters_.crc_errors);
    w.str(" seqe=");
    w.u32(counters_.seq_errors);
    w.str(" dup=");
    w.u32(counters_.duplicates);
    w.str(" long=");
    w.u32(counters_.too_long);
    w.str(" rdrop=");
    w.u32(counters_.reply_drops);
    w.str(" tskip=");
    w.u32(counters_.telemetry_skipped);
    uint8_t n = board_.jointCount();
    for (uint8_t j = 0; j < n && j < kMaxJoints; ++j) {
        const JointStatus &js = s.joint[j];
        w.ch(' ');
        w.str(board_.jointName(j), kMaxJointName);
        w.ch(':');
        w.i32(js.position);
        w.ch(',');
        w.i32(js.target);
        w.ch(',');
        w.fixed(js.reference, 0);
        w.ch(',');
        w.fixed(js.drive, 3, 9999u);         // -1..1 by construction; clamped at 9.999
        w.ch(',');
        w.fixed(js.current_a, 2, 9999u);     // clamped at 99.99 A (an L298 trips far below)
        w.ch(',');
        w.str(controllerName(js.controller));
        w.ch(',');
        w.str(homingStateName(js.homing));
        w.ch(',');
        w.hex(js.faults, 1);
        w.ch(',');
        w.hex(js.flags, 1);
    }
}

bool Protocol::sendLine(LineWriter &w, bool is_reply, uint16_t reserve) {
    w.finish();
    if (tx_.space() >= static_cast<size_t>(w.size()) + reserve && tx_.write(w.data(), w.size())) return true;
    if (is_reply) ++counters_.reply_drops;
    return false;
}

uint32_t Protocol::ticksPerSecond() const {
    return info_.sample_period_us ? 1000000u / info_.sample_period_us : 1000u;
}

void Protocol::tick(uint32_t now_tick) {
    uint32_t elapsed = ticked_ ? now_tick - last_tick_ : 1u;
    ticked_ = true;
    last_tick_ = now_tick;
    flushHello();
    board_.status(status_);
    emitAsync();
    if (telemetry_hz_ == 0) return;
    uint32_t tps = ticksPerSecond();
    if (elapsed > tps) elapsed = tps;   // a long gap gives one line, not a burst
    telemetry_acc_ += static_cast<uint32_t>(telemetry_hz_) * elapsed;
    if (telemetry_acc_ < tps) return;
    telemetry_acc_ -= tps;
    if (telemetry_acc_ >= tps) telemetry_acc_ = 0;
    LineWriter w;
    w.str("t ");
    writeStatusBody(w);
    if (sendLine(w, false, kMaxBoardLine)) ++counters_.telemetry_sent;
    else ++counters_.telemetry_skipped;
}

// fault / event lines from the difference between the board's state and what was last
// reported. A line that does not fit now is retried next tick (the state is not updated).
void Protocol::emitAsync() {
    const BoardStatus &s = status_;
    LineWriter w;
    uint8_t n = board_.jointCount();
    if (n > kMaxJoints) n = kMaxJoints;
    if (!async_synced_) {
        // Homing and motion state at boot are in hello / status, not news. Latched faults
        // are reported (reported_*_faults_ start at 0).
        async_synced_ = true;
        for (uint8_t j = 0; j < n; ++j) {
            reported_homing_[j] = static_cast<uint8_t>(s.joint[j].homing);
            if (s.joint[j].flags & kFlagMoving) reported_moving_ = static_cast<uint8_t>(reported_moving_ | (1u << j));
        }
    }

    // Bit loops only when something changed: this runs every tick.
    for (uint8_t bit = 0; s.faults != reported_board_faults_ && bit < 16; ++bit) {
        uint16_t m = static_cast<uint16_t>(1u << bit);
        bool now = (s.faults & m) != 0, was = (reported_board_faults_ & m) != 0;
        if (now == was) continue;
        w.reset();
        if (m == kBoardFaultHostTimeout) {
            w.str(now ? "event watchdog hold" : "event watchdog resume");
        } else if (now) {
            w.str("fault board ");
            if (bit < sizeof(kBoardFaultNames) / sizeof(kBoardFaultNames[0])) w.str(kBoardFaultNames[bit]);
            else { w.str("BIT"); w.u32(bit); }
        } else {
            reported_board_faults_ = static_cast<uint16_t>(reported_board_faults_ & ~m);   // cleared: silent
            continue;
        }
        if (!sendLine(w, false, kMaxBoardLine)) return;
        reported_board_faults_ = static_cast<uint16_t>(now ? (reported_board_faults_ | m) : (reported_board_faults_ & ~m));
    }
    for (uint8_t j = 0; j < n; ++j) {
        const JointStatus &js = s.joint[j];
        reported_joint_faults_[j] = static_cast<uint16_t>(reported_joint_faults_[j] & js.faults);
        for (uint8_t bit = 0; (js.faults & ~reported_joint_faults_[j]) && bit < 16; ++bit) {
            uint16_t m = static_cast<uint16_t>(1u << bit);
            if (!(js.faults & m) || (reported_joint_faults_[j] & m)) continue;
            w.reset();
            w.str("fault ");
            w.str(board_.jointName(j), kMaxJointName);
            w.ch(' ');
            if (bit < sizeof(kJointFaultNames) / sizeof(kJointFaultNames[0])) w.str(kJointFaultNames[bit]);
            else { w.str("BIT"); w.u32(bit); }
            if (!sendLine(w, false, kMaxBoardLine)) return;
            reported_joint_faults_[j] = static_cast<uint16_t>(reported_joint_faults_[j] | m);
        }
        uint8_t homing = static_cast<uint8_t>(js.homing);
        if (homing != reported_homing_[j]) {
            if (js.homing == HomingState::Homed || js.homing == HomingState::Failed) {
                w.reset();
                w.str("event home ");
                w.str(board_.jointName(j), kMaxJointName);
                w.str(js.homing == HomingState::Homed ? " done" : " failed");
                if (!sendLine(w, false, kMaxBoardLine)) return;
            }
            reported_homing_[j] = homing;
        }
        uint8_t bitj = static_cast<uint8_t>(1u << j);
        bool moving = (js.flags & kFlagMoving) != 0;
        if (moving) {
            reported_moving_ = static_cast<uint8_t>(reported_moving_ | bitj);
        } else if (reported_moving_ & bitj) {
            w.reset();
            w.str("event idle ");
            w.str(board_.jointName(j), kMaxJointName);
            if (!sendLine(w, false, kMaxBoardLine)) return;
            reported_moving_ = static_cast<uint8_t>(reported_moving_ & ~bitj);
        }
    }
}

} // namespace edarm
