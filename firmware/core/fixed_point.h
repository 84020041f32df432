// Integer helpers of the fixed-point control path (controller_q.h). The formats, the rounding
// and the saturation are specified once in tools/codegen/edarm_codegen/fixed_point.py, whose
// Python model the C++ must match bit for bit (tests/firmware/test_firmware_fixed_point.py).
//
//   roundShift(a, s)  (a + 2^(s-1)) >> s, s >= 1: round half up. >> of a negative int64 is an
//                     arithmetic shift on GCC (implementation-defined in C++11; GCC documents it).
//   sat32(a)          clamp an int64 to the int32 range: every state and every difference that
//                     leaves its format saturates, it never wraps.
// A 32 x 32 -> 64 multiply is one SMULL on the Cortex-M3, an add to an int64 accumulator two
// instructions (ADDS/ADC), so a 4-term row is ~12 instructions plus the shift.
#ifndef EDARM_FIXED_POINT_H
#define EDARM_FIXED_POINT_H

#include <stdint.h>

// Forced inline: at -Os GCC would call these with 64-bit arguments (a dozen instructions of
// call overhead around a ten-instruction body) in the control interrupt.
#define EDARM_FX_INLINE inline __attribute__((always_inline))

namespace edarm {
namespace fx {

EDARM_FX_INLINE int32_t sat32(int64_t a) {
    return a > INT32_MAX ? INT32_MAX : (a < INT32_MIN ? INT32_MIN : static_cast<int32_t>(a));
}
// sat32(int64(a) + b) and sat32(int64(a) - b) in 32-bit arithmetic (overflow from the signs).
// On Thumb-2 (the Cortex-M3) from the V flag instead: ADDS/SUBS, then under IT VS the saturated
// value ~(a >> 31) ^ 2^31 = INT32_MIN for a < 0, INT32_MAX otherwise (the sign the true sum
// has when it overflows is a's): four instructions and no branch, the same results.
#if defined(__thumb2__)
EDARM_FX_INLINE int32_t addSat(int32_t a, int32_t b) {
    int32_t r;
    __asm__("adds %0, %1, %2\n\t"
            "itt vs\n\t"
            "mvnvs %0, %1, asr #31\n\t"
            "eorvs %0, %0, #0x80000000"
            : "=&r"(r)
            : "r"(a), "r"(b)
            : "cc");
    return r;
}
EDARM_FX_INLINE int32_t subSat(int32_t a, int32_t b) {
    int32_t r;
    __asm__("subs %0, %1, %2\n\t"
            "itt vs\n\t"
            "mvnvs %0, %1, asr #31\n\t"
            "eorvs %0, %0, #0x80000000"
            : "=&r"(r)
            : "r"(a), "r"(b)
            : "cc");
    return r;
}
#else
EDARM_FX_INLINE int32_t addSat(int32_t a, int32_t b) {
    const uint32_t r = static_cast<uint32_t>(a) + static_cast<uint32_t>(b);
    if (static_cast<int32_t>((static_cast<uint32_t>(a) ^ r) & (static_cast<uint32_t>(b) ^ r)) < 0)
        return a < 0 ? INT32_MIN : INT32_MAX;
    return static_cast<int32_t>(r);
}
EDARM_FX_INLINE int32_t subSat(int32_t a, int32_t b) {
    const uint32_t r = static_cast<uint32_t>(a) - static_cast<uint32_t>(b);
    if (static_cast<int32_t>((static_cast<uint32_t>(a) ^ static_cast<uint32_t>(b)) & (static_cast<uint32_t>(a) ^ r)) <
        0)
        return a < 0 ? INT32_MIN : INT32_MAX;
    return static_cast<int32_t>(r);
}
#endif
EDARM_FX_INLINE int64_t mul(int32_t a, int32_t b) { return static_cast<int64_t>(a) * b; }
// v * 2^s: a left shift that is defined for negative v too (C++11 leaves `<<` of a negative
// value undefined); GCC emits the same shift instruction for it.
EDARM_FX_INLINE int64_t shl64(int64_t v, uint8_t s) { return v * (static_cast<int64_t>(1) << s); }
EDARM_FX_INLINE int32_t shl32(int32_t v, uint8_t s) { return v * (static_cast<int32_t>(1) << s); }
EDARM_FX_INLINE int64_t roundShift(int64_t a, uint8_t s) { return (a + (static_cast<int64_t>(1) << (s - 1))) >> s; }
// roundShift + sat32 for 1 <= s <= 31 (every shift the generator emits), on the two 32-bit
// halves: the rounding add, a 3-instruction funnel shift and a fit check, no 64-bit shifter.
EDARM_FX_INLINE int32_t narrow(int64_t acc, uint8_t s) {
    acc += static_cast<int32_t>(1u << (s - 1));
    const uint32_t lo = static_cast<uint32_t>(acc);
    const int32_t hi = static_cast<int32_t>(acc >> 32);
    const int32_t res = static_cast<int32_t>((lo >> s) | (static_cast<uint32_t>(hi) << (32 - s)));
    if ((hi >> s) != (res >> 31)) return hi < 0 ? INT32_MIN : INT32_MAX;   // does not fit: saturate
    return res;
}
// roundShift(a, 8) of an int32 without the overflow of a + 128.
EDARM_FX_INLINE int32_t roundShift8(int32_t a) { return (a >> 8) + ((a >> 7) & 1); }
// float -> Qq (round half away from zero, saturated). Soft float on the M3: for the edges of
// the fixed-point path (commands, the board's float references), not for its arithmetic.
inline int32_t fromFloat(float v, uint8_t q) {
    const float scaled = v * static_cast<float>(1ul << q);
    if (!(scaled < 2147483520.0f)) return scaled != scaled ? 0 : INT32_MAX;   // NaN -> 0
    if (!(scaled > -2147483520.0f)) return INT32_MIN;
    return static_cast<int32_t>(scaled >= 0.0f ? scaled + 0.5f : scaled - 0.5f);
}
inline float toFloat(int32_t v, uint8_t q) { return static_cast<float>(v) * (1.0f / static_cast<float>(1ul << q)); }
EDARM_FX_INLINE int32_t clamp(int32_t a, int32_t lo, int32_t hi) { return a > hi ? hi : (a < lo ? lo : a); }
// clamp(a, -lim, lim) for 0 <= lim < 2^31: one unsigned compare finds both sides (a + lim wraps
// below 0 exactly when a < -lim), so the common in-range case is an add, a compare and a branch.
EDARM_FX_INLINE int32_t clampSym(int32_t a, int32_t lim) {
    if (static_cast<uint32_t>(a) + static_cast<uint32_t>(lim) > 2u * static_cast<uint32_t>(lim))
        return a < 0 ? -lim : lim;
    return a;
}
EDARM_FX_INLINE int32_t abs32(int32_t a) { return a < 0 ? (a == INT32_MIN ? INT32_MAX : -a) : a; }
EDARM_FX_INLINE int64_t abs64(int64_t a) { return a < 0 ? -a : a; }   // |a| < 2^63 wherever it is used

// floor(sqrt(x)) of a uint32 >= 2^30: three Newton steps (hardware UDIV) from a chord below
// the root, then an exact correction.
inline uint32_t isqrtNormalized32(uint32_t x) {
    uint32_t g = (x >> 17) + 24576u;   // within 12.5 % of the root on [2^30, 2^32)
    g = (g + x / g) >> 1;
    g = (g + x / g) >> 1;
    g = (g + x / g) >> 1;
    while (static_cast<uint64_t>(g) * g > x) --g;
    while (static_cast<uint64_t>(g + 1) * (g + 1) <= x) ++g;
    return g;
}

// floor(sqrt(n)), exact, for any uint64 (Python: math.isqrt). Normalise n by an even shift so
// that its top word is >= 2^30, take the 16-bit root of the top word, refine it with one Newton
// step on the remainder (a 32-bit UDIV), correct to the floor, shift back.
inline uint32_t isqrt64(uint64_t n) {
    if (n == 0) return 0;
    const uint32_t hi0 = static_cast<uint32_t>(n >> 32);
    uint32_t k = hi0 ? static_cast<uint32_t>(__builtin_clz(hi0))
                     : 32u + static_cast<uint32_t>(__builtin_clz(static_cast<uint32_t>(n)));
    k &= ~1u;
    const uint64_t m = n << k;
    const uint32_t hi = static_cast<uint32_t>(m >> 32), lo = static_cast<uint32_t>(m);
    const uint32_t s = isqrtNormalized32(hi);   // 2^15 <= s < 2^16
    const uint32_t rem = hi - s * s;            // <= 2s < 2^17
    uint64_t t = (static_cast<uint64_t>(s) << 16) + ((rem << 15) | (lo >> 17)) / s;
    if (t > 0xFFFFFFFFu) t = 0xFFFFFFFFu;   // t*t below cannot wrap
    while (t * t > m) --t;
    while (t < 0xFFFFFFFFu && (t + 1) * (t + 1) <= m) ++t;
    return static_cast<uint32_t>(t >> (k >> 1));
}

}   // namespace fx
}   // namespace edarm
#endif
