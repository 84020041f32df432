#include "supervisor_q.h"

#include "fixed_point.h"

namespace edarm {

namespace {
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

}   // namespace edarm
