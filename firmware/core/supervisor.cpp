#include "supervisor.h"

namespace edarm {

namespace {
float absf(float v) { return v < 0.0f ? -v : v; }
int32_t absi(int32_t v) { return v < 0 ? -v : v; }
uint32_t msToTicks(uint32_t ms, float period) {
    uint32_t t = static_cast<uint32_t>(static_cast<float>(ms) * 0.001f / period + 0.5f);
    return t < 1 ? 1 : t;
}
}   // namespace

JointSupervisor::JointSupervisor()
    : lim_(0), stall_limit_ticks_(1), window_ticks_(1), overcurrent_limit_ticks_(1), peak_limit_ticks_(1),
      stall_ticks_(0), window_elapsed_(0), window_motion_(0), overcurrent_ticks_(0), peak_ticks_(0), against_drive_(0),
      switch_prev_(false) {}

void JointSupervisor::configure(const gains::SupervisorLimits &limits, float sample_period_s) {
    lim_ = &limits;
    stall_limit_ticks_ = msToTicks(limits.stall_ms, sample_period_s);
    // Stall = fewer than stall_min_counts of motion per 100 ms (scorbot retrofit rule).
    window_ticks_ = msToTicks(limits.stall_ms < 100 ? limits.stall_ms : 100, sample_period_s);
    overcurrent_limit_ticks_ = msToTicks(limits.overcurrent_ms, sample_period_s);
    peak_limit_ticks_ = msToTicks(limits.peak_ms, sample_period_s);
}

void JointSupervisor::reset(bool switch_closed) {
    stall_ticks_ = 0;
    window_elapsed_ = 0;
    window_motion_ = 0;
    overcurrent_ticks_ = 0;
    peak_ticks_ = 0;
    against_drive_ = 0;
    switch_prev_ = switch_closed;
}

int32_t JointSupervisor::runawayCounts() const {
    // Well beyond a braking distance (a hard stop from full speed under the current limiter
    // takes < 100 counts) and beyond an encoder jump.
    const int32_t k = lim_ ? 5 * lim_->encoder_jump_counts : 250;
    return k > 200 ? k : 200;
}

uint16_t JointSupervisor::check(const SupervisorInput &in) {
    uint16_t faults = 0;
    if (!lim_) return 0;

    // Encoder: any illegal transition (a count was lost), or more counts in one tick than
    // the motor can turn (noise, a loose connector).
    if (in.illegal != 0 || absi(in.raw_delta) > lim_->encoder_jump_counts) faults |= kFaultEncoder;

    // Overcurrent: above the peak for peak_ms (the board's current limiter pulls a reversal
    // spike down within 2-3 ticks), or above the sustained level for overcurrent_ms.
    if (in.current_a > lim_->peak_current_a) {
        if (++peak_ticks_ >= peak_limit_ticks_) faults |= kFaultOvercurrent;
    } else {
        peak_ticks_ = 0;
    }
    if (in.current_a > lim_->overcurrent_a) {
        if (++overcurrent_ticks_ >= overcurrent_limit_ticks_) faults |= kFaultOvercurrent;
    } else {
        overcurrent_ticks_ = 0;
    }

    // Limit switch closing outside homing.
    if (in.switch_closed && !switch_prev_ && !in.homing) faults |= kFaultLimitSwitch;
    switch_prev_ = in.switch_closed;

    // Following error: profiled / queued motion only.
    if (in.following_applies && absf(in.following_error) > static_cast<float>(lim_->following_error_counts))
        faults |= kFaultFollowing;

    // Runaway (encoder or motor reversed): under a strong drive the joint keeps moving the
    // other way. Positive feedback would otherwise drive it into its hard stop.
    if (absf(in.drive) > lim_->stall_drive && in.raw_delta != 0) {
        if ((in.raw_delta > 0) != (in.drive > 0.0f)) {
            against_drive_ += absi(in.raw_delta);
            if (against_drive_ >= runawayCounts()) faults |= kFaultEncoder;
        } else {
            against_drive_ = 0;
        }
    } else if (absf(in.drive) <= lim_->stall_drive) {
        against_drive_ = 0;
    }

    // Stall: drive above stall_drive for stall_ms while each motion window saw fewer than
    // stall_min_counts, and the joint is away from its reference by more than
    // stall_error_counts. Motion in a window restarts the timer. The error condition tells
    // "stuck" from "holding": a gravity axis at rated payload may hold at rest with a drive
    // above stall_drive (the hold latch freezes it there), which is not a fault.
    if (absf(in.drive) > lim_->stall_drive && absf(in.following_error) > static_cast<float>(lim_->stall_error_counts)) {
        ++stall_ticks_;
        window_motion_ += in.raw_delta;
        if (++window_elapsed_ >= window_ticks_) {
            if (absi(window_motion_) >= lim_->stall_min_counts) stall_ticks_ = 0;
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
