// Per-joint fault detection (docs/firmware.md has the table of codes, detection bounds and
// safe states). Pure logic over one tick's measurements; the board latches the returned
// bits and puts the joint into its safe state.
#ifndef EDARM_SUPERVISOR_H
#define EDARM_SUPERVISOR_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"

namespace edarm {

struct SupervisorInput {
    int32_t raw_delta;   // encoder counts moved since the previous tick (raw, no offset)
    uint16_t illegal;    // illegal quadrature transitions since the previous tick
    float current_a;     // shunt current magnitude
    bool switch_closed;
    bool homing;              // limit switch expected (no kFaultLimitSwitch)
    bool following_applies;   // profiled or queued motion
    float following_error;    // reference - position (counts), every tick (stall uses it too)
    float drive;              // drive applied last tick (-1..1)
};

class JointSupervisor {
public:
    JointSupervisor();
    void configure(const gains::SupervisorLimits &limits, float sample_period_s);
    // Forget timers (after clear / e-stop release). `switch_closed` = current switch state,
    // so a switch that is already closed is not taken for a new closing edge.
    void reset(bool switch_closed);
    // Returns the JointFault bits detected this tick (0 = healthy).
    uint16_t check(const SupervisorInput &in);

    uint32_t stallTicks() const { return stall_ticks_; }
    uint32_t overcurrentTicks() const { return overcurrent_ticks_; }

    // Detection bounds in ticks (documented; tests assert them).
    uint32_t stallBoundTicks() const { return stall_limit_ticks_ + window_ticks_; }
    uint32_t overcurrentBoundTicks() const { return overcurrent_limit_ticks_; }
    // Runaway: this many counts moved against a drive above stall_drive, with no tick of motion
    // in the drive's direction in between, is an encoder (or motor) wired the wrong way round.
    int32_t runawayCounts() const;

private:
    const gains::SupervisorLimits *lim_;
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

}   // namespace edarm
#endif
