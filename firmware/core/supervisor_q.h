// Per-joint fault detection in the control interrupt (the table of codes, detection bounds and
// safe states is in docs/firmware.md), on integer inputs, with the
// config's thresholds converted once in configure(): following / stall errors in Q8 counts,
// drives in Q16, currents in mA. No float in check().
#ifndef EDARM_SUPERVISOR_Q_H
#define EDARM_SUPERVISOR_Q_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"

namespace edarm {

struct SupervisorInputQ {
    int32_t raw_delta;    // encoder counts moved since the previous tick (raw, no offset)
    uint16_t illegal;     // illegal quadrature transitions since the previous tick
    int32_t current_ma;   // shunt current magnitude, mA
    bool switch_closed;
    bool homing;                  // limit switch expected (no kFaultLimitSwitch)
    bool following_applies;       // profiled or queued motion
    int32_t following_error_q8;   // reference - position (Q8 counts), every tick (stall uses it too)
    int32_t drive_q16;            // drive applied last tick (Q16, 65536 = full)
};

class JointSupervisorQ {
public:
    JointSupervisorQ();
    // Not in the tick (float): thresholds to the integer formats, times to ticks.
    void configure(const gains::SupervisorLimits &limits, float sample_period_s);
    // Forget timers (after clear / e-stop release). `switch_closed` = current switch state,
    // so a switch that is already closed is not taken for a new closing edge.
    void reset(bool switch_closed);
    // Returns the JointFault bits detected this tick (0 = healthy).
    uint16_t check(const SupervisorInputQ &in);

    uint32_t stallTicks() const { return stall_ticks_; }
    uint32_t overcurrentTicks() const { return overcurrent_ticks_; }
    uint32_t stallBoundTicks() const { return stall_limit_ticks_ + window_ticks_; }
    uint32_t overcurrentBoundTicks() const { return overcurrent_limit_ticks_; }
    // Runaway: this many counts moved against a drive above stall_drive, with no tick of motion
    // in the drive's direction in between, is an encoder (or motor) wired the wrong way round.
    int32_t runawayCounts() const { return runaway_counts_; }

private:
    bool configured_;
    int32_t following_q8_;
    int32_t stall_error_q8_;
    int32_t stall_drive_q16_;
    int32_t stall_min_counts_;
    int32_t encoder_jump_counts_;
    int32_t overcurrent_ma_;
    int32_t peak_ma_;
    int32_t runaway_counts_;
    uint32_t stall_limit_ticks_;
    uint32_t window_ticks_;   // motion window for stall (100 ms, or stall_ms if shorter)
    uint32_t overcurrent_limit_ticks_;
    uint32_t peak_limit_ticks_;
    uint32_t stall_ticks_;
    uint32_t window_elapsed_;
    int32_t window_motion_;
    uint32_t overcurrent_ticks_;
    uint32_t peak_ticks_;
    int32_t against_drive_;   // counts moved against a strong drive, since it last agreed
    bool switch_prev_;
};

// Amps -> mA, rounded (configure time and the HAL boundaries that hand over float amps).
inline int32_t milliamps(float amps) {
    const float ma = amps * 1000.0f;
    if (!(ma < 2.0e9f)) return ma != ma ? 0 : 2000000000;
    if (!(ma > -2.0e9f)) return -2000000000;
    return static_cast<int32_t>(ma >= 0.0f ? ma + 0.5f : ma - 0.5f);
}

}   // namespace edarm
#endif
