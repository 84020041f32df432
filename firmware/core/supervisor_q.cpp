#include "supervisor_q.h"

#include "fixed_point.h"

namespace edarm {

namespace {
int32_t absi(int32_t v) { return v < 0 ? -v : v; }
uint32_t msToTicks(uint32_t ms, float period) {
    uint32_t t = static_cast<uint32_t>(static_cast<float>(ms) * 0.001f / period + 0.5f);
    return t < 1 ? 1 : t;
}
}   // namespace

JointSupervisorQ::JointSupervisorQ()
    : configured_(false), following_q8_(0), stall_error_q8_(0), stall_drive_q16_(0), stall_min_counts_(0),
      encoder_jump_counts_(0), overcurrent_ma_(0), peak_ma_(0), runaway_counts_(250), stall_limit_ticks_(1),
      window_ticks_(1), overcurrent_limit_ticks_(1), peak_limit_ticks_(1), stall_ticks_(0), window_elapsed_(0),
      window_motion_(0), overcurrent_ticks_(0), peak_ticks_(0), against_drive_(0), switch_prev_(false) {}

void JointSupervisorQ::configure(const gains::SupervisorLimits &limits, float sample_period_s) {
    configured_ = true;
    following_q8_ = fx::fromFloat(static_cast<float>(limits.following_error_counts), 8);
    stall_error_q8_ = fx::fromFloat(static_cast<float>(limits.stall_error_counts), 8);
    stall_drive_q16_ = fx::fromFloat(limits.stall_drive, 16);
    stall_min_counts_ = limits.stall_min_counts;
    encoder_jump_counts_ = limits.encoder_jump_counts;
    overcurrent_ma_ = milliamps(limits.overcurrent_a);
    peak_ma_ = milliamps(limits.peak_current_a);
    // Well beyond a braking distance (a hard stop from full speed under the current limiter
    // takes < 100 counts) and beyond an encoder jump.
    const int32_t k = 5 * limits.encoder_jump_counts;
    runaway_counts_ = k > 200 ? k : 200;
    stall_limit_ticks_ = msToTicks(limits.stall_ms, sample_period_s);
    // Stall = fewer than stall_min_counts of motion per 100 ms (scorbot retrofit rule).
    window_ticks_ = msToTicks(limits.stall_ms < 100 ? limits.stall_ms : 100, sample_period_s);
    overcurrent_limit_ticks_ = msToTicks(limits.overcurrent_ms, sample_period_s);
    peak_limit_ticks_ = msToTicks(limits.peak_ms, sample_period_s);
}

void JointSupervisorQ::reset(bool switch_closed) {
    stall_ticks_ = 0;
    window_elapsed_ = 0;
    window_motion_ = 0;
    overcurrent_ticks_ = 0;
    peak_ticks_ = 0;
    against_drive_ = 0;
    switch_prev_ = switch_closed;
}

uint16_t JointSupervisorQ::check(const SupervisorInputQ &in) {
    uint16_t faults = 0;
    if (!configured_) return 0;

    // Encoder: any illegal transition (a count was lost), or more counts in one tick than
    // the motor can turn (noise, a loose connector).
    if (in.illegal != 0 || absi(in.raw_delta) > encoder_jump_counts_) faults |= kFaultEncoder;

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
            against_drive_ += absi(in.raw_delta);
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
            if (absi(window_motion_) >= stall_min_counts_) stall_ticks_ = 0;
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
