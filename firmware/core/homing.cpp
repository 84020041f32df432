#include "homing.h"

namespace edarm {

HomingMachine::HomingMachine()
    : p_(0), limits_(0), period_(0.001f), timeout_ticks_(0), state_(HomingState::NotHomed), state_ticks_(0),
      profile_start_(0), reference_(0.0f), velocity_(0.0f) {}

void HomingMachine::configure(const gains::HomingParams &params, const gains::MotionLimits &limits,
                              float sample_period_s) {
    p_ = &params;
    limits_ = &limits;
    period_ = sample_period_s;
    timeout_ticks_ = static_cast<uint32_t>(static_cast<float>(params.timeout_ms) * 0.001f / sample_period_s + 0.5f);
}

void HomingMachine::enter(HomingState s) {
    state_ = s;
    state_ticks_ = 0;
}

void HomingMachine::planBackoff(float from, bool new_state) {
    const float away = -static_cast<float>(p_->direction) * static_cast<float>(p_->backoff_counts);
    profile_.plan(from, 0.0f, from + away, p_->seek_cps, limits_->max_accel_cps2);
    if (new_state) enter(HomingState::BackingOff);
    profile_start_ = state_ticks_;
}

void HomingMachine::start(float reference, bool switch_closed) {
    reference_ = reference;
    velocity_ = 0.0f;
    if (switch_closed) {
        planBackoff(reference, true);
    } else {
        enter(HomingState::Seeking);
    }
}

// Accelerate the velocity reference towards `direction * target_speed` within max_accel.
float HomingMachine::ramp(float target_speed) {
    const float goal = static_cast<float>(p_->direction) * target_speed;
    const float dv = limits_->max_accel_cps2 * period_;
    if (velocity_ < goal) {
        velocity_ += dv;
        if (velocity_ > goal) velocity_ = goal;
    } else if (velocity_ > goal) {
        velocity_ -= dv;
        if (velocity_ < goal) velocity_ = goal;
    }
    reference_ += velocity_ * period_;
    return reference_;
}

HomingMachine::Step HomingMachine::step(float position, bool switch_closed) {
    Step out;
    out.rezero = false;
    out.rezero_delta = 0.0f;
    if (!active()) {
        out.reference = reference_;
        out.velocity = 0.0f;
        return out;
    }
    ++state_ticks_;
    if (state_ticks_ > timeout_ticks_) {
        enter(HomingState::Failed);
        velocity_ = 0.0f;
        out.reference = reference_;
        out.velocity = 0.0f;
        return out;
    }
    switch (state_) {
    case HomingState::Seeking:
        if (switch_closed) {
            // Stop the reference where the joint is; back off from there.
            reference_ = position;
            velocity_ = 0.0f;
            planBackoff(position, true);
        } else {
            ramp(p_->seek_cps);
        }
        break;
    case HomingState::BackingOff: {
        const float t = static_cast<float>(state_ticks_ - profile_start_) * period_;
        profile_.sample(t, reference_, velocity_);
        if (profile_.finished(t)) {
            velocity_ = 0.0f;
            if (switch_closed) {
                // Still on the switch: back off once more (the state timeout keeps running).
                planBackoff(reference_, false);
            } else {
                enter(HomingState::Approaching);
            }
        }
        break;
    }
    case HomingState::Approaching:
        if (switch_closed) {
            // Switch edge: this position is switch_counts from now on.
            out.rezero = true;
            out.rezero_delta = static_cast<float>(p_->switch_counts) - position;
            reference_ = static_cast<float>(p_->switch_counts);
            velocity_ = 0.0f;
            profile_.plan(reference_, 0.0f, static_cast<float>(p_->park_counts), limits_->max_speed_cps,
                          limits_->max_accel_cps2);
            enter(HomingState::Parking);
            profile_start_ = 0;
        } else {
            ramp(p_->slow_cps);
        }
        break;
    case HomingState::Parking: {
        const float t = static_cast<float>(state_ticks_ - profile_start_) * period_;
        profile_.sample(t, reference_, velocity_);
        if (profile_.finished(t)) {
            velocity_ = 0.0f;
            enter(HomingState::Homed);
        }
        break;
    }
    default: break;
    }
    out.reference = reference_;
    out.velocity = velocity_;
    return out;
}

}   // namespace edarm
