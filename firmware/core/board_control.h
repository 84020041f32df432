// The boundary between the protocol layer (protocol.*) and the board (board.*).
// The protocol parses and validates frames, then calls these operations; the board
// implements them and never sees text. Both run inside the control tick (see
// docs/firmware.md: the Due's loop() only moves bytes between SerialUSB and two rings).
#ifndef EDARM_BOARD_CONTROL_H
#define EDARM_BOARD_CONTROL_H

#include <stdint.h>

#include "generated/protocol_tables.h"

namespace edarm {

// Limits (kMaxJoints, ...), ErrorCode, ControllerKind, HomingState, ResetCause and the
// fault / flag bits (JointFault, BoardFault, JointFlag) come from the protocol schema,
// protocol/protocol.toml: the wire names and the numbers are defined once, there.
// Relay (ControllerKind::Relay): u = +-amplitude switched on the sign of (r - y) with
// hysteresis, the Astrom-Hagglund relay experiment that gives Ziegler-Nichols' ultimate gain
// and period. Each fault has a detection bound and a safe state in docs/firmware.md.

// BoardControl::refusedJoint() when a refusal is not about one joint.
static const uint8_t kNoJoint = 0xFF;

struct JointStatus {
    int32_t position;   // counts
    int32_t target;     // final target of the current move (counts)
    float reference;    // reference this tick (counts; profile output)
    float drive;        // applied drive, -1..1, in the joint's count direction (before drive_polarity)
    float current_a;
    uint16_t faults;   // JointFault bits (latched)
    uint16_t flags;    // JointFlag bits
    ControllerKind controller;
    HomingState homing;
};

struct BoardStatus {
    uint32_t tick;             // control ticks since boot
    uint16_t faults;           // BoardFault bits
    uint32_t overruns;         // control ticks that overran their period
    uint16_t queue_free;       // free slots in the timed setpoint queue
    uint16_t queue_waiting;    // setpoints waiting in the queue (capacity: hello's queue=)
    uint32_t queue_applied;    // setpoints taken from the queue since boot
    uint32_t frames_applied;   // host frames applied since boot (each exactly once)
    JointStatus joint[kMaxJoints];
};

class BoardControl {
public:
    // Profiled absolute move (LSPB within the joint's speed/accel limits). mask bit j =
    // joint j takes targets[j]. All-or-nothing: any refused joint refuses the whole frame.
    virtual ErrorCode moveTo(uint8_t mask, const int32_t targets[kMaxJoints]) = 0;
    // Raw reference jump (step test); same checks as moveTo.
    virtual ErrorCode stepTo(uint8_t mask, const int32_t targets[kMaxJoints]) = 0;
    virtual ErrorCode setController(uint8_t joint, ControllerKind kind) = 0;
    virtual ErrorCode setPdGains(uint8_t joint, float kp, float td) = 0;
    // Switch the joint into relay mode about its current reference (0 < amplitude <=
    // drive_limit, hysteresis >= 0 counts). Leave it with setController().
    virtual ErrorCode setRelay(uint8_t joint, float amplitude, float hysteresis_counts) {
        (void)joint;
        (void)amplitude;
        (void)hysteresis_counts;
        return ErrorCode::UnknownCommand;
    }
    virtual ErrorCode home(uint8_t mask) = 0;
    // Timed setpoint: reached `duration_ms` after the previous one (linear in between).
    virtual ErrorCode queuePush(uint8_t mask, const int32_t targets[kMaxJoints], uint16_t duration_ms) = 0;
    virtual ErrorCode queueClear() = 0;
    virtual ErrorCode stop() = 0;      // decelerate every joint and hold
    virtual void estop() = 0;          // all bridges brake, latched until clear()
    virtual ErrorCode clear() = 0;     // clear latched faults and e-stop
    virtual void hostActivity() = 0;   // a valid frame arrived: feed the host watchdog
    // The joint (board order) the last call that returned an error was refused for, or
    // kNoJoint when the refusal is not about one joint (or the board does not say). The
    // protocol names it in the reply (`joint=`); without it the protocol works it out from
    // status() for the refusals it can (docs/protocol.md, error details).
    virtual uint8_t refusedJoint() const { return kNoJoint; }
    virtual void status(BoardStatus &out) const = 0;
    // Changes whenever the board changed something that `fault` / `event` lines report on
    // its own (a fault latched, a move or the queue finished, homing ended, the host watchdog
    // tripped, the e-stop input latched); commands from the protocol need not change it (the
    // protocol looks after each command itself). The protocol compares status() with what it
    // last reported only when this moved, not every tick. 0: the board does not track it
    // (the protocol then compares every tick).
    virtual uint32_t reportEpoch() const { return 0; }
    virtual uint8_t jointCount() const = 0;
    virtual const char *jointName(uint8_t joint) const = 0;

protected:
    ~BoardControl() {}
};

}   // namespace edarm
#endif
