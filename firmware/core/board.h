// The board: six joints {encoder -> controller (ADRC | PD | off) -> supervisor -> bridge},
// LSPB profiles, the timed setpoint queue, homing, host watchdog, e-stop and the protocol.
// Board::tick() runs once per sample period (SysTick on the Due, the emulator's clock in
// the SIL) and is the only place anything moves. On the Due it is split: controlTick() (the
// control interrupt) is integer arithmetic only in its normal paths - sensors, references
// (hold, ProfileTrack, the setpoint queue), JointSupervisorQ, JointControllerQ, the current
// limiter, the bridges - and serviceHost() (the main loop) parses, plans profiles in float and
// formats replies. Nothing here blocks, allocates or uses double.
#ifndef EDARM_BOARD_H
#define EDARM_BOARD_H

#include <stdint.h>

#include "board_control.h"
#include "bridge.h"
#include "controller_q.h"
#include "generated/edarm_gains.h"
#include "homing.h"
#include "profile_track.h"
#include "protocol.h"
#include "ring_buffer.h"
#include "setpoint_queue.h"
#include "supervisor_q.h"

namespace edarm {

static_assert(gains::kJointCount <= kMaxJoints, "generated header has more joints than the board");

// Test builds (host, SIL; never the Cortex-M3 image): a hook the commands call at their plan
// points, between the planning they do with interrupts enabled and the masked section that
// re-validates and publishes. On the Due the control interrupt may run there; the
// single-threaded builds cannot interleave, so tests run control ticks from the hook.
#if !defined(__arm__)
#define EDARM_PLAN_HOOKS 1
#endif
enum class PlanPoint : uint8_t { Move, Queue, Stop };

// Sensor readings for one tick (filled by the Due HAL or the SIL).
struct BoardInputs {
    int32_t encoder_count[kMaxJoints];      // raw quadrature count
    uint16_t encoder_illegal[kMaxJoints];   // illegal transitions since the previous tick
    int32_t current_ma[kMaxJoints];         // shunt current magnitude, mA
    bool limit_switch[kMaxJoints];          // true = closed
    bool estop_input;                       // true = hardware e-stop pressed (or its wire broken)
    bool host_connected;                    // host has the port open (DTR)
};

struct BoardOutputs {
    BridgeCommand bridge[kMaxJoints];   // drive_polarity already applied
};

static const uint16_t kRxRingSize = 512;   // like the Due's SerialUSB RX buffer
static const uint16_t kTxRingSize = 2048;
static const uint16_t kRxBytesPerTick = 192;   // > one full host line per tick
static const uint8_t kLinesPerService = 4;     // host lines per serviceHost(): bounds its cost

typedef SpscRing<kRxRingSize> RxRing;
typedef SpscRing<kTxRingSize> TxRing;

class Board : public BoardControl {
public:
    Board(uint32_t boot_id, ResetCause reset_cause);

    // One control period in order: the control path, then the host link (SIL, tests).
    void tick(const BoardInputs &in, BoardOutputs &out);
    // tick() split for the Due. controlTick() runs in the control interrupt: sensors, e-stop,
    // watchdog, setpoints, motion, supervisor, controller, bridges; no parsing, replies or
    // telemetry formatting. serviceHost() runs in the main loop: at most kLinesPerService
    // host lines, then due telemetry / fault / event lines; the commands it applies (the
    // BoardControl methods) and the status it reads change or copy shared state only inside
    // short CriticalSections (their planning runs unmasked, docs/realtime.md "Scheduling"),
    // so the interrupt sees a command whole and a reply sees one tick's state.
    void controlTick(const BoardInputs &in, BoardOutputs &out);
    void serviceHost(bool host_connected);

    RxRing &rxRing() { return rx_; }      // producer: glue / SIL receive
    TxRing &txRing() { return tx_; }      // consumer: glue / SIL transmit
    void noteOverrun() { ++overruns_; }   // the glue measured a tick longer than the period

    // BoardControl
    ErrorCode moveTo(uint8_t mask, const int32_t targets[kMaxJoints]);
    ErrorCode stepTo(uint8_t mask, const int32_t targets[kMaxJoints]);
    ErrorCode setController(uint8_t joint, ControllerKind kind);
    ErrorCode setPdGains(uint8_t joint, float kp, float td);
    ErrorCode setRelay(uint8_t joint, float amplitude, float hysteresis_counts);
    ErrorCode home(uint8_t mask);
    ErrorCode queuePush(uint8_t mask, const int32_t targets[kMaxJoints], uint16_t duration_ms);
    ErrorCode queueClear();
    ErrorCode stop();
    void estop();
    ErrorCode clear();
    void hostActivity();
    void status(BoardStatus &out) const;
    uint8_t jointCount() const { return gains::kJointCount; }
    const char *jointName(uint8_t joint) const;
    uint8_t refusedJoint() const { return refused_joint_; }
    uint32_t reportEpoch() const { return report_epoch_; }

    // Test / SIL visibility (not reachable from the protocol).
    const JointControllerQ &controller(uint8_t joint) const { return joints_[joint].ctl; }
    float reference(uint8_t joint) const { return fx::toFloat(joints_[joint].ref_q8, gains::kQPos); }
    float appliedDrive(uint8_t joint) const { return fx::toFloat(joints_[joint].drive_q16, gains::kQDrive); }
    int32_t position(uint8_t joint) const { return joints_[joint].position; }
    bool watchdogArmed() const { return watchdog_armed_; }
    bool estopLatched() const { return estop_latched_; }
    const BoardInfo &info() const { return info_; }
    const Protocol &protocol() const { return protocol_; }
#if EDARM_PLAN_HOOKS
    typedef void (*PlanHook)(void *context, PlanPoint point);
    void setPlanHook(PlanHook hook, void *context) {
        plan_hook_ = hook;
        plan_hook_context_ = context;
    }
#endif

private:
    enum class Motion : uint8_t { Hold, Profile, Queue, Homing };
    // The tick's state is integer: references in Q8 counts (gains::kQPos), velocities in Q8
    // counts/s, accelerations in Q4 counts/s^2, drives in Q16 (65536 = full), currents in mA.
    struct Joint {
        const gains::JointConfig *cfg;
        JointControllerQ ctl;
        JointSupervisorQ sup;
        HomingMachine homing;
        // What the tick plays of an LSPB plan: track[live]. The main loop plans into the spare
        // track[live ^ 1] with interrupts enabled (the tick never reads it) and publishes it by
        // flipping `live` inside a short CriticalSection.
        ProfileTrack track[2];
        uint8_t live;
        int32_t profile_target;   // the plan's final position, whole counts (status)
        Motion motion;
        int32_t raw_prev;
        int32_t offset;   // position = raw + offset (set by homing)
        int32_t position;
        int32_t raw_delta;
        uint16_t illegal;
        int32_t current_ma;
        bool switch_closed;     // debounced (gains::kInputDebounceSamples equal samples)
        uint8_t switch_agree;   // consecutive samples that disagree with switch_closed
        int32_t ref_q8;
        int32_t vel_q8;
        int32_t acc_q4;              // reference acceleration (profile), feed-forward r_ddot
        int32_t drive_q16;           // applied this tick, joint count direction
        int32_t current_scale_q16;   // current limiter: drive multiplier, 0..65536
        int32_t hold_target_q8;
        int32_t current_limit_ma;   // supervisor.current_limit_a, converted once
        int32_t fault_hold_drive_q16;
        bool homed;
        uint16_t faults;
        BridgeMode safe_mode;   // what the bridge does while faults are latched ...
        bool fault_hold;        // ... unless this gravity axis holds position (|u| <= fault_hold_drive)
    };

    ErrorCode checkMotion(uint8_t mask, const int32_t *targets, bool queued) const;
    ErrorCode recheckMotion(uint8_t mask) const;
    ErrorCode refuse(uint8_t joint, ErrorCode code) const {
        refused_joint_ = joint;
        return code;
    }
    void latchEstop();
    void holdHere(Joint &j);
    void enterFaultHold(Joint &j);
    void latch(uint8_t index, uint16_t faults);
    void applyPendingStop();
    bool anyMotion() const;
    void updateMotion(uint8_t index, uint8_t queue_driven);
    // Step 6 of the control tick for joint J: reference, supervisor, controller, bridge.
    template <uint8_t J> void actJoint(uint8_t queue_driven, BoardOutputs &out);
    // actJoint<0> .. actJoint<kJointCount - 1>, each a compile-time joint (its gains constant).
    template <uint8_t J, bool End = (J >= gains::kJointCount)> struct EachJoint {
        static void act(Board &b, uint8_t queue_driven, BoardOutputs &out) {
            b.actJoint<J>(queue_driven, out);
            EachJoint<J + 1>::act(b, queue_driven, out);
        }
    };
    template <uint8_t J> struct EachJoint<J, true> {
        static void act(Board &, uint8_t, BoardOutputs &) {}
    };
    int32_t limitCurrent(Joint &j);
    // Commands plan with interrupts enabled (docs/realtime.md, "Scheduling"): a short masked
    // section validates and snapshots what the plan starts from, the float planning runs
    // unmasked into the joints' spare tracks, a second short one re-validates and publishes.
    struct MotionSnapshot {
        uint32_t tick;
        int32_t ref_q8[kMaxJoints];
        int32_t vel_q8[kMaxJoints];
        Motion motion[kMaxJoints];
        uint8_t streaming;
    };
    // A planned stop: nothing to do, a hold on the soft limit, or a profile in the spare track.
    enum class StopPlan : uint8_t { None, HoldAtLimit, Profile };
    void snapshot(MotionSnapshot &snap) const;
    static ProfileTrack &spare(Joint &j) { return j.track[j.live ^ 1]; }
    void publishProfile(uint8_t index, const MotionSnapshot &snap, int32_t target_count);
    StopPlan planStop(uint8_t index, const MotionSnapshot &snap, int32_t &target_count);
    void stopJoints(bool queued_only);
    void armWatchdog() { watchdog_armed_ = true; }
    void planPoint(PlanPoint point) {
#if EDARM_PLAN_HOOKS
        if (plan_hook_) plan_hook_(plan_hook_context_, point);
#else
        (void)point;
#endif
    }
    // Something fault / event lines report changed on the board's own initiative (never 0).
    void noteReport() { report_epoch_ = report_epoch_ + 1u == 0u ? 1u : report_epoch_ + 1u; }
    void sense(const BoardInputs &in);
    void act(BoardOutputs &out);
    void serviceLink(bool host_connected);
    void finishLink();

    // Declaration order = construction order: everything the protocol may read through
    // BoardControl (status, names) is initialised before protocol_ is constructed.
    struct Joints {
        Joints();
        Joint j[kMaxJoints];
    };
    uint32_t tick_;
    uint32_t overruns_;
    uint32_t frames_applied_;
    mutable uint8_t refused_joint_;   // refusedJoint(): set by the checks (const ones too)
    uint32_t last_host_tick_;
    volatile uint32_t report_epoch_;   // reportEpoch(): written by the control tick, read by the link
    uint32_t host_timeout_ticks_;
    uint16_t board_faults_;
    bool watchdog_armed_;
    bool estop_latched_;
    bool estop_input_;   // debounced like the limit switches
    uint8_t estop_agree_;
    bool started_;
    bool stop_pending_;   // the tick asked the loop to stop every joint (applyPendingStop)
    bool host_connected_;
    Joints all_;
    Joint *const joints_;
    SetpointPlayer<gains::kSetpointQueueDepth> player_;
    RxRing rx_;
    TxRing tx_;
    BoardInfo info_;
    RingSink<TxRing> tx_sink_;
    Protocol protocol_;
#if EDARM_PLAN_HOOKS
    PlanHook plan_hook_;
    void *plan_hook_context_;
#endif
};

}   // namespace edarm
#endif
