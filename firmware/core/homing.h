// Homing of one joint on its limit switch (config homing.*):
//   Seeking     move in `direction` at seek_cps (accel-limited) until the switch closes;
//   BackingOff  LSPB move backoff_counts away from the switch (repeated while it stays closed);
//   Approaching move towards the switch at slow_cps; at the closing edge the count becomes
//               switch_counts (the board shifts encoder offset, reference and observer);
//   Parking     LSPB move to park_counts; then Homed.
// Each state has its own timeout (timeout_ms): exceeding it ends in Failed
// (kFaultHomingTimeout). The machine only produces a reference; the board does the rest.
#ifndef EDARM_HOMING_H
#define EDARM_HOMING_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"
#include "lspb.h"

namespace edarm {

class HomingMachine {
public:
    HomingMachine();
    void configure(const gains::HomingParams &params, const gains::MotionLimits &limits, float sample_period_s);

    // Begin from the current reference / position; switch_closed = switch state now.
    void start(float reference, bool switch_closed);
    void abort() { state_ = HomingState::NotHomed; }
    void fail() { state_ = HomingState::Failed; }

    struct Step {
        float reference;   // reference for this tick (counts, after any re-zeroing)
        float velocity;
        bool rezero;          // the switch edge was seen this tick:
        float rezero_delta;   //   add this to the encoder offset, reference and observer
    };
    // One control tick. position = measured count (before this tick's re-zeroing).
    Step step(float position, bool switch_closed);

    HomingState state() const { return state_; }
    bool active() const {
        return state_ == HomingState::Seeking || state_ == HomingState::BackingOff ||
               state_ == HomingState::Approaching || state_ == HomingState::Parking;
    }
    uint32_t ticksInState() const { return state_ticks_; }

private:
    void enter(HomingState s);
    void planBackoff(float from, bool new_state);
    float ramp(float target_speed);

    const gains::HomingParams *p_;
    const gains::MotionLimits *limits_;
    float period_;
    uint32_t timeout_ticks_;
    HomingState state_;
    uint32_t state_ticks_;
    uint32_t profile_start_;   // state tick at which profile_ was planned
    float reference_;
    float velocity_;
    LspbProfile profile_;
};

}   // namespace edarm
#endif
