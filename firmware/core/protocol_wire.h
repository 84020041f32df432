// The wire format of the host link (docs/protocol.md sections 2-3): the number and token
// grammar, the CRC-32 suffix, and LineWriter, which builds one board line with its CRC.
// No heap, no double, no printf: numbers are parsed and printed with integer code so the
// Cortex-M3 build pulls in no double helpers.
#ifndef EDARM_PROTOCOL_WIRE_H
#define EDARM_PROTOCOL_WIRE_H

#include <stddef.h>
#include <stdint.h>

#include "crc32.h"
#include "generated/protocol_tables.h"

namespace edarm {
namespace wire {

static const uint16_t kCrcSuffix = 10;   // "*" + 8 hex digits + "\n"
static_assert(kCrcSuffix == 2 + kCrcDigits, "CRC suffix: '*', the digits, '\\n'");

// Outcome of reading a number token.
enum class Num : uint8_t { Ok, NotANumber, Overflow };

bool streq(const char *a, const char *b);
int hexDigit(char c);
// Exactly kNonceDigits hex digits (either case): a hello's session nonce.
bool isNonce(const char *s);
// Digits only (no sign): the seq. Overflow when above max (the token is still all digits).
Num parseU32(const char *s, uint32_t max, uint32_t &out);
// An optional sign, then digits; must fit int32.
Num parseI32(const char *s, int32_t &out);
// [+-]digits[.digits][(e|E)[+-]digits] in float arithmetic only; |v| >= 1e30 overflows,
// |v| < 1e-30 reads as 0.
Num parseFloat(const char *s, float &out);
// Every byte 0x20..0x7E.
bool printable(const char *s, uint16_t len);
// Splits on runs of spaces, in place. Returns the token count, or max_tokens + 1 if more.
uint8_t tokenize(char *s, char **tok, uint8_t max_tokens);

// Builds one board line in a fixed buffer; finish() appends "*CRC\n". Text that would not
// fit is cut (and flagged), never written past the buffer. Written for the Cortex-M3: every
// field is copied with one bounds check and a local index (a char store may alias the
// members, so a loop over ch() would reload them per character), and floats are checked
// through their bits, not with soft-float compares.
class LineWriter {
public:
    LineWriter() : len_(0), crc_(kCrc32Init), cut_(false), finished_(false) {}
    // Copies a field and runs the CRC over it in the same loop (no second pass over the
    // line at finish(), and no memcpy call for a 1-6 byte field).
    void put(const char *s, uint16_t n) {
        uint16_t len = len_;
        if (n > kBody - len) {
            n = static_cast<uint16_t>(kBody - len);
            cut_ = true;
        }
        char *out = buf_ + len;
        uint32_t crc = crc_;
        for (uint16_t i = 0; i < n; ++i) {
            uint8_t c = static_cast<uint8_t>(s[i]);
            out[i] = static_cast<char>(c);
            crc = crc32Update(crc, c);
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
            if (i == room) {
                cut_ = true;
                break;
            }
            uint8_t c = static_cast<uint8_t>(s[i]);
            out[i] = static_cast<char>(c);
            crc = crc32Update(crc, c);
        }
        crc_ = crc;
        len_ = static_cast<uint16_t>(len + i);
    }
    void u32(uint32_t v) {
        char tmp[10];
        int n = 10;
        do {
            tmp[--n] = static_cast<char>('0' + v % 10u);
            v /= 10u;
        } while (v);
        put(tmp + n, static_cast<uint16_t>(10 - n));
    }
    void i32(int32_t v) {
        if (v < 0) {
            ch('-');
            u32(0u - static_cast<uint32_t>(v));
        } else u32(static_cast<uint32_t>(v));
    }
    void hex(uint32_t v, int min_digits) {
        static const char kHex[] = "0123456789ABCDEF";
        char tmp[8];
        int n = 8;
        do {
            tmp[--n] = kHex[v & 0xFu];
            v >>= 4;
        } while (v || 8 - n < min_digits);
        put(tmp + n, static_cast<uint16_t>(8 - n));
    }
    // `n` bytes as base64 (RFC 4648, '=' padding): 4 characters per 3 bytes, no terminator,
    // no '*' and no space in the output (compact telemetry, docs/protocol.md section 7).
    void base64(const uint8_t *data, uint16_t n) {
        static const char kB64[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
        uint16_t len = len_;
        const uint16_t need = static_cast<uint16_t>((n + 2u) / 3u * 4u);
        if (need > kBody - len) {
            cut_ = true;
            return;
        }   // whole or nothing
        char *out = buf_ + len;
        uint32_t crc = crc_;
        uint16_t o = 0;
        for (uint16_t i = 0; i < n; i = static_cast<uint16_t>(i + 3u)) {
            const uint16_t left = static_cast<uint16_t>(n - i);
            const uint32_t v = (static_cast<uint32_t>(data[i]) << 16) |
                               (left > 1 ? static_cast<uint32_t>(data[i + 1]) << 8 : 0u) |
                               (left > 2 ? static_cast<uint32_t>(data[i + 2]) : 0u);
            char c[4] = {kB64[(v >> 18) & 63u], kB64[(v >> 12) & 63u], left > 1 ? kB64[(v >> 6) & 63u] : '=',
                         left > 2 ? kB64[v & 63u] : '='};
            for (int k = 0; k < 4; ++k) {
                out[o++] = c[k];
                crc = crc32Update(crc, static_cast<uint8_t>(c[k]));
            }
        }
        crc_ = crc;
        len_ = static_cast<uint16_t>(len + o);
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
        if (abs_bits > 0x7F800000u) {
            put("nan", 3);
            return;
        }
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
            for (int d = 0; d < decimals; ++d) {
                tmp[--n] = static_cast<char>('0' + frac % 10u);
                frac /= 10u;
            }
            tmp[--n] = '.';
        }
        uint32_t whole = mag / static_cast<uint32_t>(scale);
        do {
            tmp[--n] = static_cast<char>('0' + whole % 10u);
            whole /= 10u;
        } while (whole);
        if (neg) tmp[--n] = '-';
        put(tmp + n, static_cast<uint16_t>(16 - n));
    }
    void finish() {
        if (finished_) return;
        finished_ = true;
        static const char kHex[] = "0123456789ABCDEF";
        uint32_t crc = crc32Final(crc_);   // == crc32(buf_, len_)
        char *out = buf_ + len_;
        out[0] = '*';
        for (int i = 8; i >= 1; --i) {
            out[i] = kHex[crc & 0xFu];
            crc >>= 4;
        }
        out[9] = '\n';
        len_ = static_cast<uint16_t>(len_ + kCrcSuffix);
    }
    void reset() {
        len_ = 0;
        crc_ = kCrc32Init;
        cut_ = false;
        finished_ = false;
    }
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
    static const uint16_t kBody = kMaxBoardLine - kCrcSuffix;   // room for "*" + CRC + "\n"
    char buf_[kMaxBoardLine];
    uint16_t len_;
    uint32_t crc_;   // CRC-32 register over buf_[0, len_) (crc32Final gives the CRC; see crc32.h)
    bool cut_;
    bool finished_;
};

}   // namespace wire
}   // namespace edarm
#endif
