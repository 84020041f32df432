#include "homing.h"

#include "lspb.h"

namespace edarm {

namespace {

// A non-negative float in Q32 (configure time only), as whole counts and a fraction: a direct
// float -> int64 conversion would pull in libgcc's double-based helper. 0 <= v < 2^31.
int64_t toQ32(float v) {
    int32_t whole = static_cast<int32_t>(v);
    if (static_cast<float>(whole) > v) --whole;
    const float frac = v - static_cast<float>(whole);   // exact, in [0, 1)
    return static_cast<int64_t>(whole) * 4294967296LL + static_cast<uint32_t>(frac * 4294967296.0f);
}

// A rate or step in Q32 per tick that a positive config value never rounds to 0.
int64_t atLeastOneLsb(int64_t v) { return v > 0 ? v : 1; }

int32_t countsToRef(int32_t c) { return fx::shl32(c, gains::kQPos); }

}   // namespace

HomingMachine::HomingMachine()
    : direction_(1), switch_counts_(0), timeout_ticks_(0), rate_(1000), seek_q32_(1), slow_q32_(1), accel_q32_(1),
      state_(HomingState::NotHomed), state_ticks_(0), position_q32_(0), velocity_q32_(0), backoff_from_q8_(0),
      reference_q8_(0), velocity_q8_(0) {}

void HomingMachine::configure(const gains::HomingParams &params, const gains::MotionLimits &limits,
                              float sample_period_s, int32_t rate_hz) {
    direction_ = params.direction < 0 ? -1 : 1;
    switch_counts_ = params.switch_counts;
    rate_ = rate_hz;
    timeout_ticks_ = static_cast<uint32_t>(static_cast<float>(params.timeout_ms) * 0.001f / sample_period_s + 0.5f);
    seek_q32_ = atLeastOneLsb(toQ32(params.seek_cps * sample_period_s));
    slow_q32_ = atLeastOneLsb(toQ32(params.slow_cps * sample_period_s));
    accel_q32_ = atLeastOneLsb(toQ32(limits.max_accel_cps2 * sample_period_s * sample_period_s));
    // The two moves, from rest: the backoff (relative: from 0, away from the switch, at the seek
    // speed) and the park (from switch_counts, where the re-zeroing puts the reference).
    LspbProfile plan;
    plan.plan(0.0f, 0.0f, -static_cast<float>(direction_) * static_cast<float>(params.backoff_counts), params.seek_cps,
              limits.max_accel_cps2);
    backoff_.load(plan, sample_period_s, rate_hz);
    plan.plan(static_cast<float>(params.switch_counts), 0.0f, static_cast<float>(params.park_counts),
              limits.max_speed_cps, limits.max_accel_cps2);
    park_.load(plan, sample_period_s, rate_hz);
}

void HomingMachine::enter(HomingState s) {
    state_ = s;
    state_ticks_ = 0;
}

void HomingMachine::beginBackoff(int32_t from_q8, bool new_state) {
    backoff_from_q8_ = from_q8;
    backoff_.rewind();
    if (new_state) enter(HomingState::BackingOff);
}

void HomingMachine::start(int32_t reference_q8, bool switch_closed) {
    position_q32_ = fx::shl64(reference_q8, kQ32ToRef);
    velocity_q32_ = 0;
    reference_q8_ = reference_q8;
    velocity_q8_ = 0;
    if (switch_closed) {
        beginBackoff(reference_q8, true);
    } else {
        enter(HomingState::Seeking);
    }
}

void HomingMachine::timeOut() {
    enter(HomingState::Failed);
    velocity_q32_ = 0;
    velocity_q8_ = 0;
}

// Stop the reference where the joint is; back off from there.
void HomingMachine::seekEnded(int32_t position) {
    reference_q8_ = countsToRef(position);
    velocity_q32_ = 0;
    velocity_q8_ = 0;
    beginBackoff(reference_q8_, true);
}

void HomingMachine::backoffEnded(bool switch_closed) {
    velocity_q8_ = 0;
    if (switch_closed) {
        // Still on the switch: back off once more (the state timeout keeps running).
        beginBackoff(reference_q8_, false);
    } else {
        // The approach ramps from rest where the backoff ended.
        position_q32_ = fx::shl64(reference_q8_, kQ32ToRef);
        velocity_q32_ = 0;
        enter(HomingState::Approaching);
    }
}

// Switch edge: this position is switch_counts from now on; park from there.
int32_t HomingMachine::switchEdge(int32_t position) {
    reference_q8_ = countsToRef(switch_counts_);
    velocity_q32_ = 0;
    velocity_q8_ = 0;
    park_.rewind();
    enter(HomingState::Parking);
    return switch_counts_ - position;
}

void HomingMachine::parked() {
    velocity_q8_ = 0;
    enter(HomingState::Homed);
}

HomingMachine::Step HomingMachine::step(int32_t position, bool switch_closed) {
    Step out;
    out.rezero_delta = 0;
    out.rezero = tick(position, switch_closed, out.reference_q8, out.velocity_q8, out.rezero_delta);
    return out;
}

}   // namespace edarm
