// Software quadrature decoder for encoders on pin-change interrupts: a 16-entry table
// indexed by (previous AB, new AB) gives +1, -1, 0 (no change) or an illegal double
// transition (both channels changed: a count was missed), which is counted so the
// supervisor can raise kFaultEncoder.
#ifndef EDARM_QUADRATURE_H
#define EDARM_QUADRATURE_H

#include <stdint.h>

namespace edarm {

class QuadratureDecoder {
public:
    QuadratureDecoder() : count_(0), illegal_(0), state_(0) {}

    // Set the starting level before enabling the interrupts, so the first edge is legal.
    void reset(bool a, bool b) { state_ = ab(a, b); }

    // Call on every edge of A or B with both current levels (from the ISR).
    void update(bool a, bool b) {
        uint8_t next = ab(a, b);
        int8_t step = transition(static_cast<uint8_t>((state_ << 2) | next));
        state_ = next;
        if (step == kIllegal) {
            ++illegal_;
        } else {
            count_ += step;
        }
    }

    int32_t count() const { return count_; }
    // Monotonic (wrapping) total of illegal transitions; readers take differences, so the
    // ISR never needs a read-modify-write shared with the tick.
    uint16_t illegalTotal() const { return illegal_; }

private:
    static const int8_t kIllegal = 2;
    static uint8_t ab(bool a, bool b) { return static_cast<uint8_t>((a ? 2u : 0u) | (b ? 1u : 0u)); }
    // Gray sequence for +1: 00 -> 01 -> 11 -> 10 -> 00 (states written AB).
    // Index = previous state * 4 + next state, states ordered 00, 01, 10, 11.
    static int8_t transition(uint8_t index) {
        static const int8_t kTable[16] = {
            /* from 00 */ 0,        +1,       -1,       kIllegal,
            /* from 01 */ -1,       0,        kIllegal, +1,
            /* from 10 */ +1,       kIllegal, 0,        -1,
            /* from 11 */ kIllegal, -1,       +1,       0,
        };
        return kTable[index & 15u];
    }

    volatile int32_t count_;
    volatile uint16_t illegal_;
    uint8_t state_;
};

}   // namespace edarm
#endif
