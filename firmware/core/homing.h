// Homing of one joint on its limit switch (config homing.*):
//   Seeking     move in `direction` at seek_cps (accel-limited) until the switch closes;
//   BackingOff  LSPB move backoff_counts away from the switch (repeated while it stays closed);
//   Approaching move towards the switch at slow_cps; at the closing edge the count becomes
//               switch_counts (the board shifts encoder offset, reference and observer);
//   Parking     LSPB move to park_counts; then Homed.
// Each state has its own timeout (timeout_ms): exceeding it ends in Failed
// (kFaultHomingTimeout). The machine only produces a reference; the board does the rest.
//
// step() runs in the control interrupt and is integer arithmetic only. The ramps integrate in
// Q32 counts and Q32 counts per tick (int64; the same units as ProfileTrack), their speed and
// acceleration converted once in configure(). Both LSPB moves start from rest over a distance
// the config fixes (the backoff: backoff_counts from wherever the switch stopped the seek; the
// park: switch_counts to park_counts), so configure() plans them in float once and the tick
// only replays them (ProfileTrack::rewind), the backoff shifted to where it starts.
#ifndef EDARM_HOMING_H
#define EDARM_HOMING_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"
#include "profile_track.h"

namespace edarm {

class HomingMachine {
public:
    HomingMachine();
    // Float work, once (board construction): ramp constants, the two LSPB moves, the timeout.
    void configure(const gains::HomingParams &params, const gains::MotionLimits &limits, float sample_period_s,
                   int32_t rate_hz);

    // Begin from the current reference (Q8 counts) at rest; switch_closed = switch state now.
    void start(int32_t reference_q8, bool switch_closed);
    void abort() { state_ = HomingState::NotHomed; }
    void fail() { state_ = HomingState::Failed; }

    struct Step {
        int32_t reference_q8;   // reference for this tick (Q8 counts, after any re-zeroing)
        int32_t velocity_q8;    // Q8 counts/s
        bool rezero;            // the switch edge was seen this tick:
        int32_t rezero_delta;   //   add this to the encoder offset, reference and observer (counts)
    };
    // One control tick (the control interrupt; inlined there): position = measured count
    // (before this tick's re-zeroing); writes this tick's reference (Q8 counts) and velocity
    // (Q8 counts/s). Returns true on the tick the switch edge was seen: add rezero_delta to the
    // encoder offset, reference and observer. The transitions are out of line.
    EDARM_FX_INLINE bool tick(int32_t position, bool switch_closed, int32_t &reference_q8, int32_t &velocity_q8,
                              int32_t &rezero_delta) {
        bool rezero = false;
        int32_t acc_q4;   // the moves' acceleration: not fed forward while homing
        if (!active()) {
            reference_q8 = reference_q8_;
            velocity_q8 = 0;
            return false;
        }
        if (++state_ticks_ > timeout_ticks_) {
            timeOut();
        } else {
            switch (state_) {
            case HomingState::Seeking:
                if (switch_closed) seekEnded(position);
                else ramp(seek_q32_);
                break;
            case HomingState::BackingOff: {
                int32_t rel_q8;
                const bool finished = backoff_.step(rel_q8, velocity_q8_, acc_q4);
                reference_q8_ = backoff_from_q8_ + rel_q8;
                if (finished) backoffEnded(switch_closed);
                break;
            }
            case HomingState::Approaching:
                if (switch_closed) {
                    rezero_delta = switchEdge(position);
                    rezero = true;
                } else {
                    ramp(slow_q32_);
                }
                break;
            case HomingState::Parking:
                if (park_.step(reference_q8_, velocity_q8_, acc_q4)) parked();
                break;
            default: break;
            }
        }
        reference_q8 = reference_q8_;
        velocity_q8 = velocity_q8_;
        return rezero;
    }
    // tick() as one value (tests).
    Step step(int32_t position, bool switch_closed);

    HomingState state() const { return state_; }
    bool active() const {
        return state_ == HomingState::Seeking || state_ == HomingState::BackingOff ||
               state_ == HomingState::Approaching || state_ == HomingState::Parking;
    }
    uint32_t ticksInState() const { return state_ticks_; }
    // Ramp constants (tests): the seek / approach speeds and the per-tick speed change, in Q32
    // counts per tick (never 0: a positive speed or acceleration that rounds below one LSB
    // becomes one LSB, so the machine never stalls on rounding).
    int64_t seekSpeedQ32() const { return seek_q32_; }
    int64_t slowSpeedQ32() const { return slow_q32_; }
    int64_t accelQ32() const { return accel_q32_; }

private:
    void enter(HomingState s);
    void beginBackoff(int32_t from_q8, bool new_state);
    // Accelerate the velocity towards `direction * target_speed` within max_accel, integrate.
    EDARM_FX_INLINE void ramp(int64_t target_speed_q32) {
        const int64_t goal = direction_ < 0 ? -target_speed_q32 : target_speed_q32;
        if (velocity_q32_ != goal) {   // at speed (most ticks) the velocity output stands
            if (velocity_q32_ < goal) {
                velocity_q32_ += accel_q32_;
                if (velocity_q32_ > goal) velocity_q32_ = goal;
            } else {
                velocity_q32_ -= accel_q32_;
                if (velocity_q32_ < goal) velocity_q32_ = goal;
            }
            velocity_q8_ = fx::narrow(velocity_q32_ * rate_, kQ32ToRef);
        }
        position_q32_ += velocity_q32_;
        reference_q8_ = fx::narrow(position_q32_, kQ32ToRef);
    }
    void timeOut();
    void seekEnded(int32_t position);
    void backoffEnded(bool switch_closed);
    int32_t switchEdge(int32_t position);
    void parked();

    static const uint8_t kQ32ToRef = 32 - gains::kQPos;   // Q32 counts -> the board's Q8 reference

    int8_t direction_;
    int32_t switch_counts_;
    uint32_t timeout_ticks_;
    int32_t rate_;        // ticks per second
    int64_t seek_q32_;    // seek_cps, Q32 counts per tick
    int64_t slow_q32_;    // slow_cps, Q32 counts per tick
    int64_t accel_q32_;   // max_accel, Q32 counts per tick^2 (the ramp's speed change per tick)
    HomingState state_;
    uint32_t state_ticks_;
    int64_t position_q32_;   // the ramp's reference, Q32 counts
    int64_t velocity_q32_;   // the ramp's velocity, Q32 counts per tick
    // The LSPB moves: the backoff relative to backoff_from_q8_, the park absolute.
    ProfileTrack backoff_;
    ProfileTrack park_;
    int32_t backoff_from_q8_;
    int32_t reference_q8_;   // this tick's output
    int32_t velocity_q8_;
};

}   // namespace edarm
#endif
