// The boundary between the protocol layer (protocol.*) and the board (board.*).
// The protocol parses and validates frames, then calls these operations; the board
// implements them and never sees text. Both run inside the control tick (see
// docs/firmware.md: the Due's loop() only moves bytes between SerialUSB and two rings).
#ifndef EDARM_BOARD_CONTROL_H
#define EDARM_BOARD_CONTROL_H

#include <stdint.h>

namespace edarm {

static const uint8_t kMaxJoints = 6;

// Error codes on the wire are the names (docs/protocol.md); numbers are for C++ only.
enum class ErrorCode : uint8_t {
    Ok = 0,
    Crc,           // E_CRC       frame integrity check failed
    Seq,           // E_SEQ       unexpected sequence number (not applied)
    TooLong,       // E_TOO_LONG  line over the maximum length (discarded whole)
    Syntax,        // E_SYNTAX    malformed frame or arguments
    UnknownCommand,// E_UNKNOWN   unknown command
    BadJoint,      // E_JOINT     unknown joint name
    OutOfRange,    // E_RANGE     target outside the soft limits (refused, not clamped)
    NotHomed,      // E_NOT_HOMED absolute move on a joint that is not homed
    Faulted,       // E_FAULT     a fault is latched on the joint or board (clear first)
    EStop,         // E_ESTOP     e-stop latched (clear first)
    Busy,          // E_BUSY      joint is homing / queue streaming
    QueueFull,     // E_QUEUE_FULL setpoint queue has no free slot
    BadValue,      // E_VALUE     numeric argument out of its allowed range
    Count_
};

// Relay: u = +-amplitude switched on the sign of (r - y) with hysteresis, for the
// Astrom-Hagglund relay experiment that gives Ziegler-Nichols' ultimate gain and period.
enum class ControllerKind : uint8_t { Off = 0, Adrc = 1, Pd = 2, Relay = 3 };

enum class HomingState : uint8_t { NotHomed = 0, Seeking, BackingOff, Approaching, Parking, Homed, Failed };

// Fault bits per joint (JointStatus::faults) and board-wide (BoardStatus::faults).
// Each has a code, a detection bound and a safe state documented in docs/firmware.md.
enum JointFault : uint16_t {
    kFaultStall          = 1u << 0,
    kFaultFollowing      = 1u << 1,
    kFaultEncoder        = 1u << 2,
    kFaultOvercurrent    = 1u << 3,
    kFaultLimitSwitch    = 1u << 4,
    kFaultHomingTimeout  = 1u << 5,
};
enum BoardFault : uint16_t {
    kBoardFaultEStop        = 1u << 0,
    kBoardFaultHostTimeout  = 1u << 1,   // watchdog: holding position (not latched as a joint fault)
};
// Informational flags per joint (JointStatus::flags).
enum JointFlag : uint16_t {
    kFlagHomed      = 1u << 0,
    kFlagMoving     = 1u << 1,  // profile or queue still running
    kFlagSaturated  = 1u << 2,  // drive at its limit this tick
    kFlagInDeadband = 1u << 3,
    kFlagAtLimit    = 1u << 4,  // limit switch closed
    kFlagCurrentLimited = 1u << 5,  // the current limiter is scaling the drive down
};

struct JointStatus {
    int32_t position;      // counts
    int32_t target;        // final target of the current move (counts)
    float reference;       // reference this tick (counts; profile output)
    float drive;           // applied drive, -1..1, in the joint's count direction (before drive_polarity)
    float current_a;
    uint16_t faults;       // JointFault bits (latched)
    uint16_t flags;        // JointFlag bits
    ControllerKind controller;
    HomingState homing;
};

struct BoardStatus {
    uint32_t tick;               // control ticks since boot
    uint16_t faults;             // BoardFault bits
    uint32_t overruns;           // control ticks that overran their period
    uint16_t queue_free;         // free slots in the timed setpoint queue
    uint16_t queue_waiting;      // setpoints waiting in the queue (capacity: hello's queue=)
    uint32_t queue_applied;      // setpoints taken from the queue since boot
    uint32_t frames_applied;     // host frames applied since boot (each exactly once)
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
        (void)joint; (void)amplitude; (void)hysteresis_counts;
        return ErrorCode::UnknownCommand;
    }
    virtual ErrorCode home(uint8_t mask) = 0;
    // Timed setpoint: reached `duration_ms` after the previous one (linear in between).
    virtual ErrorCode queuePush(uint8_t mask, const int32_t targets[kMaxJoints], uint16_t duration_ms) = 0;
    virtual ErrorCode queueClear() = 0;
    virtual ErrorCode stop() = 0;        // decelerate every joint and hold
    virtual void estop() = 0;            // all bridges brake, latched until clear()
    virtual ErrorCode clear() = 0;       // clear latched faults and e-stop
    virtual void hostActivity() = 0;     // a valid frame arrived: feed the host watchdog
    virtual void status(BoardStatus &out) const = 0;
    virtual uint8_t jointCount() const = 0;
    virtual const char *jointName(uint8_t joint) const = 0;
protected:
    ~BoardControl() {}
};

} // namespace edarm
#endif
