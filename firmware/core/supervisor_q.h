// Per-joint fault detection in the control interrupt (the table of codes, detection bounds and
// safe states is in docs/firmware.md), on integer inputs, with the
// config's thresholds converted once in configure(): following / stall errors in Q8 counts,
// drives in Q16, currents in mA. No float in check().
#ifndef EDARM_SUPERVISOR_Q_H
#define EDARM_SUPERVISOR_Q_H

#include <stdint.h>

#include "board_control.h"
#include "fixed_point.h"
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
    // Returns the JointFault bits detected this tick (0 = healthy). Inline: the control tick
    // builds `in` in registers and this folds into it.
    inline __attribute__((always_inline)) uint16_t check(const SupervisorInputQ &in);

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

namespace supervisor_detail {
inline __attribute__((always_inline)) int32_t absi(int32_t v) { return v < 0 ? -v : v; }
}   // namespace supervisor_detail

inline __attribute__((always_inline)) uint16_t JointSupervisorQ::check(const SupervisorInputQ &in) {
    uint16_t faults = 0;
    if (!configured_) return 0;

    // Encoder: any illegal transition (a count was lost), or more counts in one tick than
    // the motor can turn (noise, a loose connector).
    if (in.illegal != 0 || supervisor_detail::absi(in.raw_delta) > encoder_jump_counts_) faults |= kFaultEncoder;

    // Overcurrent: above the peak for peak_ms (the board's current limiter pulls a reversal
    // spike down within 2-3 ticks), or above the sustained level for overcurrent_ms.
    if (in.current_ma > peak_ma_) {
        if (++peak_ticks_ >= peak_limit_ticks_) faults |= kFaultOvercurrent;
    } else {
        peak_ticks_ = 0;
    }
    if (in.current_ma > overcurrent_ma_) {
        if (++overcurrent_ticks_ >= overcurrent_limit_ticks_) faults |= kFaultOvercurrent;
    } else {
        overcurrent_ticks_ = 0;
    }

    // Limit switch closing outside homing.
    if (in.switch_closed && !switch_prev_ && !in.homing) faults |= kFaultLimitSwitch;
    switch_prev_ = in.switch_closed;

    // Following error: profiled / queued motion only.
    const int32_t abs_error = fx::abs32(in.following_error_q8);
    if (in.following_applies && abs_error > following_q8_) faults |= kFaultFollowing;

    // Runaway (encoder or motor reversed): under a strong drive the joint keeps moving the
    // other way. Positive feedback would otherwise drive it into its hard stop.
    const bool strong = fx::abs32(in.drive_q16) > stall_drive_q16_;
    if (strong && in.raw_delta != 0) {
        if ((in.raw_delta > 0) != (in.drive_q16 > 0)) {
            against_drive_ += supervisor_detail::absi(in.raw_delta);
            if (against_drive_ >= runaway_counts_) faults |= kFaultEncoder;
        } else {
            against_drive_ = 0;
        }
    } else if (!strong) {
        against_drive_ = 0;
    }

    // Stall: drive above stall_drive for stall_ms while each motion window saw fewer than
    // stall_min_counts, and the joint is away from its reference by more than
    // stall_error_counts (a gravity axis holding at rest under the hold latch is not stuck).
    if (strong && abs_error > stall_error_q8_) {
        ++stall_ticks_;
        window_motion_ += in.raw_delta;
        if (++window_elapsed_ >= window_ticks_) {
            if (supervisor_detail::absi(window_motion_) >= stall_min_counts_) stall_ticks_ = 0;
            window_elapsed_ = 0;
            window_motion_ = 0;
        }
        if (stall_ticks_ >= stall_limit_ticks_) faults |= kFaultStall;
    } else {
        stall_ticks_ = 0;
        window_elapsed_ = 0;
        window_motion_ = 0;
    }
    return faults;
}

}   // namespace edarm
#endif
