// Every supervisor fault, triggered on the board closed around the rig's plant, must
// latch within its documented detection bound (docs/firmware.md) and put the bridge in
// its safe state on that same tick. Plus e-stop, host watchdog, refusals, clear.
#include "board_rig.h"
#include "tiny_test.h"

using namespace edarm;
using rig::maskOf;
using rig::Rig;

namespace {

const int kBase = 0;
const int kElbow = 2;

// Safe state of a joint fault other than ENCODER / OVERCURRENT: a gravity axis
// (fault_hold_drive > 0) holds position on a bounded drive, every other joint brakes.
BridgeMode holdOrBrake(int j) {
    return gains::kJoints[j].supervisor.fault_hold_drive > 0.0f ? BridgeMode::Drive : BridgeMode::Brake;
}

int32_t targetsOf(int32_t t[kMaxJoints], int j, int32_t v) {
    for (int i = 0; i < kMaxJoints; ++i) t[i] = 0;
    t[j] = v;
    return v;
}

// Ticks until the joint latches `fault`; checks the bridge is in `safe` on that tick.
int ticksToFault(Rig &r, int j, uint16_t fault, BridgeMode safe, int max_ticks) {
    for (int i = 1; i <= max_ticks; ++i) {
        r.step();
        if (r.joint(j).faults & fault) {
            CHECK(r.out.bridge[j].mode() == safe);
            return i;
        }
    }
    return -1;
}

bool homeJoint(Rig &r, int j) { return r.homeAll(maskOf(j)); }

}   // namespace

TEST(following_error_trips_on_the_tick_it_exceeds_the_limit) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    r.plant[kBase].b0 = 1500.0;   // too weak to follow the profile (but still moving: no stall)
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 14000);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Ok);
    const float limit = static_cast<float>(gains::kJoints[kBase].supervisor.following_error_counts);
    // The board latches inside the tick where |r - y| > limit (then resets r to y), so
    // from outside: the last healthy tick must be within one tick's growth of the limit.
    float last_healthy_error = 0.0f;
    int latched_at = -1;
    for (int i = 1; i <= 5000 && latched_at < 0; ++i) {
        r.step();
        const JointStatus s = r.joint(kBase);
        if (s.faults & kFaultFollowing) {
            latched_at = i;
            CHECK(r.out.bridge[kBase].mode() == BridgeMode::Brake);
            CHECK((s.faults & kFaultStall) == 0);
        } else {
            last_healthy_error = fabsf(s.reference - static_cast<float>(s.position));
        }
    }
    CHECK(latched_at > 0);
    CHECK(last_healthy_error <= limit);                                                               // not early
    CHECK(last_healthy_error > limit - gains::kJoints[kBase].motion.max_speed_cps * 0.002f - 2.0f);   // not late
    // The move is cancelled: refused until clear, then it holds where it is.
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Faulted);
    CHECK(r.board.clear() == ErrorCode::Ok);
    r.step();
    CHECK(r.out.bridge[kBase].mode() == BridgeMode::Drive);
    CHECK_EQ(r.joint(kBase).faults, 0);
}

TEST(stall_trips_within_stall_ms_plus_one_window) {
    Rig r;
    CHECK(homeJoint(r, kElbow));
    r.plant[kElbow].jam = true;
    int32_t t[kMaxJoints];
    targetsOf(t, kElbow, r.joint(kElbow).position + 200);
    CHECK(r.board.stepTo(maskOf(kElbow), t) == ErrorCode::Ok);   // raw jump: no following check
    const gains::SupervisorLimits &lim = gains::kJoints[kElbow].supervisor;
    r.step(50);
    // Drive saturation is reported (flag, not a fault) and the clamped drive is what is applied.
    CHECK(r.joint(kElbow).flags & kFlagSaturated);
    CHECK_EQ(fabsf(r.board.appliedDrive(kElbow)), gains::kJoints[kElbow].adrc.drive_limit);
    CHECK_EQ(r.joint(kElbow).faults, 0);
    const int n = 50 + ticksToFault(r, kElbow, kFaultStall, holdOrBrake(kElbow), 2000);
    CHECK(n >= lim.stall_ms);
    CHECK(n <= lim.stall_ms + 100 + 1);
    // Fault hold on the jammed gravity axis: the observer restarts without load, so the drive
    // falls back towards 0 (the hold latch's friction allowance at most) instead of staying at
    // the stall drive, and never exceeds the bound.
    r.step(300);
    CHECK(fabsf(r.joint(kElbow).drive) <= lim.fault_hold_drive + 1e-6f);
    CHECK(fabsf(r.joint(kElbow).drive) <= gains::kJoints[kElbow].adrc.hold_friction_drive + 0.02f);
}

TEST(moving_joint_with_high_drive_is_not_a_stall) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    r.plant[kBase].friction = 60.0;   // needs > 0.5 drive to move at speed, but moves
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 14000);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Ok);
    int high = 0;
    for (int i = 0; i < 3000; ++i) {
        r.step();
        if (fabs(r.board.appliedDrive(kBase)) > 0.5f) ++high;
    }
    CHECK(high > 400);   // the test really ran with high drive
    CHECK_EQ(r.joint(kBase).faults & kFaultStall, 0);
}

TEST(illegal_quadrature_transition_is_an_encoder_fault_at_once) {
    Rig r;
    CHECK(homeJoint(r, kElbow));
    r.step(10);
    r.in.encoder_illegal[kElbow] = 1;
    r.step();
    r.in.encoder_illegal[kElbow] = 0;
    const JointStatus s = r.joint(kElbow);
    CHECK(s.faults & kFaultEncoder);
    CHECK(r.out.bridge[kElbow].mode() == BridgeMode::Brake);
    CHECK((s.flags & kFlagHomed) == 0);   // position no longer trusted
    int32_t t[kMaxJoints];
    targetsOf(t, kElbow, 1000);
    CHECK(r.board.clear() == ErrorCode::Ok);
    CHECK(r.board.moveTo(maskOf(kElbow), t) == ErrorCode::NotHomed);
}

TEST(encoder_jump_is_an_encoder_fault_at_once) {
    Rig r;
    r.step(5);
    r.plant[kBase].pos += gains::kJoints[kBase].supervisor.encoder_jump_counts + 5;
    r.step();
    CHECK(r.joint(kBase).faults & kFaultEncoder);
    CHECK(r.out.bridge[kBase].mode() == BridgeMode::Brake);
}

TEST(overcurrent_sustained_and_peak) {
    Rig r;
    r.step(5);
    const gains::SupervisorLimits &lim = gains::kJoints[kBase].supervisor;
    r.in.current_ma[kBase] = milliamps((lim.overcurrent_a + lim.peak_current_a) * 0.5f);
    const int n = ticksToFault(r, kBase, kFaultOvercurrent, BridgeMode::Coast, 1000);
    CHECK_EQ(n, lim.overcurrent_ms);   // bound: overcurrent_ms (1 kHz ticks)
    Rig p;
    p.step(5);
    p.in.current_ma[1] = milliamps(lim.peak_current_a + 0.1f);
    CHECK_EQ(ticksToFault(p, 1, kFaultOvercurrent, BridgeMode::Coast, 10), lim.peak_ms);   // peak: peak_ms
    // A reversal spike above the peak that lasts less than peak_ms is not a fault.
    Rig s;
    s.step(5);
    s.in.current_ma[1] = milliamps(lim.peak_current_a + 0.5f);
    s.step(lim.peak_ms - 1);
    s.in.current_ma[1] = milliamps(0.0f);
    s.step(20);
    CHECK_EQ(s.joint(1).faults, 0);
    // A current spike shorter than overcurrent_ms is not a fault.
    Rig q;
    q.in.current_ma[kBase] = milliamps(lim.overcurrent_a + 0.1f);
    q.step(lim.overcurrent_ms - 1);
    q.in.current_ma[kBase] = milliamps(0.0f);
    q.step(200);
    CHECK_EQ(q.joint(kBase).faults, 0);
}

TEST(current_limiter_scales_the_drive_and_recovers) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    const gains::SupervisorLimits &lim = gains::kJoints[kBase].supervisor;
    // A large raw step under PD, so the controller requests full drive at once (ADRC shapes a
    // raw step; the limiter does not care which law asked).
    CHECK(r.board.setController(kBase, ControllerKind::Pd) == ErrorCode::Ok);
    int32_t targets[kMaxJoints];
    targetsOf(targets, kBase, r.joint(kBase).position + 2000);
    CHECK(r.board.stepTo(maskOf(kBase), targets) == ErrorCode::Ok);
    r.step(2);
    const float full = r.joint(kBase).drive;
    CHECK(full > 0.9f);
    r.in.current_ma[kBase] = milliamps(2.0f * lim.current_limit_a);   // twice the limit: halve the drive
    r.step();
    CHECK(r.joint(kBase).drive < 0.55f * full);
    CHECK(r.joint(kBase).flags & kFlagCurrentLimited);
    r.in.current_ma[kBase] = milliamps(0.5f * lim.current_limit_a);
    r.step(60);   // 0.02 per tick: back to full in 50 ms
    CHECK(r.joint(kBase).drive > 0.9f);
    CHECK(!(r.joint(kBase).flags & kFlagCurrentLimited));
    CHECK_EQ(r.joint(kBase).faults, 0);
}

TEST(reversed_encoder_runaway_is_an_encoder_fault_before_the_hard_stop) {
    Rig r;
    CHECK(homeJoint(r, kElbow));
    r.plant[kElbow].b0 = -r.plant[kElbow].b0;   // motor (or encoder) wired the wrong way round
    const float start = static_cast<float>(r.joint(kElbow).position);
    int32_t t[kMaxJoints];
    targetsOf(t, kElbow, static_cast<int32_t>(start) + 600);
    CHECK(r.board.stepTo(maskOf(kElbow), t) == ErrorCode::Ok);
    int ticks = 0;
    while (!(r.joint(kElbow).faults & kFaultEncoder) && ticks < 2000) {
        r.step();
        ++ticks;
    }
    CHECK(r.joint(kElbow).faults & kFaultEncoder);
    // It ran the wrong way by about the runaway distance, then the joint brakes.
    const float moved = start - static_cast<float>(r.joint(kElbow).position);
    CHECK(moved > 150.0f && moved < 400.0f);
    CHECK(r.out.bridge[kElbow].mode() == BridgeMode::Brake);
    printf("runaway: fault after %d ticks, %.0f counts the wrong way\n", ticks, static_cast<double>(moved));
}

TEST(hard_braking_against_the_motion_is_not_a_runaway) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    // Back-EMF limits the real motor to ~1500 counts/s at full drive: damping b0/v_max.
    r.plant[kBase].friction = gains::kJoints[kBase].adrc.b0 / 1500.0;
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, r.joint(kBase).position + 3000);   // long saturated run, then a hard stop
    CHECK(r.board.stepTo(maskOf(kBase), t) == ErrorCode::Ok);
    r.step(3000);
    CHECK_EQ(r.joint(kBase).faults, 0);
    CHECK(r.joint(kBase).position > t[kBase] - 5 && r.joint(kBase).position < t[kBase] + 5);
}

TEST(limit_switch_closing_outside_homing) {
    Rig r;
    r.plant_drives_switches = false;
    r.in.limit_switch[kElbow] = true;   // closed at power-up: not a closing edge
    r.step(20);
    CHECK_EQ(r.joint(kElbow).faults, 0);
    CHECK(r.joint(kElbow).flags & kFlagAtLimit);
    r.in.limit_switch[1] = true;            // closes while holding
    r.step(gains::kInputDebounceSamples);   // counts once it read closed that many ticks
    CHECK(r.joint(1).faults & kFaultLimitSwitch);
    CHECK(r.out.bridge[1].mode() == holdOrBrake(1));
}

TEST(homing_timeout_when_the_switch_never_closes) {
    Rig r;
    const int j = 5;   // gripper
    r.plant[j].switch_below = -1e9;
    r.plant[j].hard_stop = -1e9;
    CHECK(r.board.home(maskOf(j)) == ErrorCode::Ok);
    const uint32_t timeout = gains::kJoints[j].homing.timeout_ms;
    const int n = ticksToFault(r, j, kFaultHomingTimeout, BridgeMode::Brake, static_cast<int>(timeout) + 100);
    CHECK_EQ(n, static_cast<int>(timeout) + 1);   // bound: timeout of the state
    CHECK(r.joint(j).homing == HomingState::Failed);
    CHECK(r.board.clear() == ErrorCode::Ok);
    CHECK(r.joint(j).homing == HomingState::NotHomed);
}

TEST(host_watchdog_holds_position_after_silence) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    r.host_polls = false;
    r.step(2000);   // silence after homing ended and before a motion command: no watchdog
    CHECK_EQ(r.status().faults & kBoardFaultHostTimeout, 0);
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 14000);
    r.board.hostActivity();
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Ok);
    const int n = r.stepUntil([&] { return (r.status().faults & kBoardFaultHostTimeout) != 0; }, 5000);
    CHECK_EQ(n, gains::kHostTimeoutMs + 1);   // bound: host_timeout_ms + 1 tick
    // Decelerates at max_accel and holds (1200 cps / 20000 cps^2 = 60 ms).
    const int stopped = r.stepUntil([&] { return (r.joint(kBase).flags & kFlagMoving) == 0; }, 1000);
    CHECK(stopped > 0 && stopped <= 61);
    const float held = r.joint(kBase).reference;
    r.step(500);
    CHECK_EQ(r.joint(kBase).reference, held);
    CHECK(r.joint(kBase).target != 14000);
    r.board.hostActivity();   // the next valid frame clears the bit
    CHECK_EQ(r.status().faults & kBoardFaultHostTimeout, 0);
}

TEST(estop_brakes_every_bridge_and_latches) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 9000);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Ok);
    r.step(300);
    r.board.estop();
    r.step();
    for (int j = 0; j < gains::kJointCount; ++j) CHECK(r.out.bridge[j].mode() == BridgeMode::Brake);
    CHECK(r.status().faults & kBoardFaultEStop);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::EStop);
    CHECK(r.board.home(maskOf(1)) == ErrorCode::EStop);
    r.step(1000);
    for (int j = 0; j < gains::kJointCount; ++j) CHECK(r.out.bridge[j].mode() == BridgeMode::Brake);
    CHECK(r.board.clear() == ErrorCode::Ok);
    r.step();
    CHECK(r.out.bridge[kBase].mode() == BridgeMode::Drive);
    CHECK_EQ(r.status().faults, 0);
    // Bumpless restart: holds where it stopped, no jump in drive.
    CHECK(fabs(r.board.appliedDrive(kBase)) < 0.05f);
}

TEST(hardware_estop_input_cannot_be_cleared_while_pressed) {
    Rig r;
    r.step(5);
    r.in.estop_input = true;
    r.step(gains::kInputDebounceSamples);   // debounced like the limit switches
    for (int j = 0; j < gains::kJointCount; ++j) CHECK(r.out.bridge[j].mode() == BridgeMode::Brake);
    CHECK(r.board.clear() == ErrorCode::EStop);
    r.in.estop_input = false;
    r.step(gains::kInputDebounceSamples);
    CHECK(r.out.bridge[0].mode() == BridgeMode::Brake);   // still latched
    CHECK(r.board.clear() == ErrorCode::Ok);
    r.step();
    CHECK(r.out.bridge[0].mode() == BridgeMode::Drive);
}

TEST(a_fault_stops_the_other_joints_and_the_queue) {
    Rig r;
    CHECK(r.homeAll(maskOf(kBase) | maskOf(1)));
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 12000);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::Ok);
    int32_t q[kMaxJoints];
    targetsOf(q, 1, r.joint(1).position + 50);   // within the shoulder's speed limit
    CHECK(r.board.queuePush(maskOf(1), q, 500) == ErrorCode::Ok);
    r.step(100);
    r.in.encoder_illegal[1] = 1;
    r.step();
    r.in.encoder_illegal[1] = 0;
    CHECK(r.joint(1).faults & kFaultEncoder);
    CHECK_EQ(r.status().queue_free, gains::kSetpointQueueDepth);
    CHECK_EQ(r.status().queue_waiting, 0);
    const int stopped = r.stepUntil([&] { return (r.joint(kBase).flags & kFlagMoving) == 0; }, 200);
    CHECK(stopped > 0 && stopped <= 61);
    CHECK(r.joint(kBase).target != 12000);
    CHECK_EQ(r.joint(kBase).faults, 0);   // the other joint is healthy, just stopped
}

TEST(refusals_range_not_homed_and_busy) {
    Rig r;
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 100);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::NotHomed);
    CHECK(r.board.stepTo(maskOf(kBase), t) == ErrorCode::NotHomed);
    CHECK(r.board.queuePush(maskOf(kBase), t, 100) == ErrorCode::NotHomed);
    CHECK(homeJoint(r, kBase));
    const float before = r.joint(kBase).reference;
    targetsOf(t, kBase, gains::kJoints[kBase].soft_max + 1);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::OutOfRange);
    CHECK(r.board.stepTo(maskOf(kBase), t) == ErrorCode::OutOfRange);
    targetsOf(t, kBase, gains::kJoints[kBase].soft_min - 1);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::OutOfRange);
    r.step(10);
    CHECK_EQ(r.joint(kBase).reference, before);   // refused, not clamped: nothing moved
    CHECK_EQ(r.joint(kBase).flags & kFlagMoving, 0);
    // All or nothing: one bad joint refuses the whole frame.
    int32_t both[kMaxJoints];
    targetsOf(both, kBase, 9000);
    both[1] = 10;   // joint 1 not homed
    CHECK(r.board.moveTo(maskOf(kBase) | maskOf(1), both) == ErrorCode::NotHomed);
    r.step(10);
    CHECK_EQ(r.joint(kBase).flags & kFlagMoving, 0);
    CHECK(r.board.moveTo(0x40, both) == ErrorCode::BadJoint);
    CHECK(r.board.setController(7, ControllerKind::Pd) == ErrorCode::BadJoint);
    CHECK(r.board.setPdGains(0, -1.0f, 0.1f) == ErrorCode::BadValue);
    CHECK(r.board.setPdGains(0, __builtin_nanf(""), 0.1f) == ErrorCode::BadValue);
    CHECK(r.board.home(maskOf(1)) == ErrorCode::Ok);
    CHECK(r.board.home(maskOf(1)) == ErrorCode::Busy);
    CHECK(r.board.setController(1, ControllerKind::Off) == ErrorCode::Busy);
}

TEST(overrun_counter_is_reported) {
    Rig r;
    r.step();
    r.board.noteOverrun();
    r.board.noteOverrun();
    CHECK_EQ(r.status().overruns, 2);
}

TEST(controller_off_coasts_and_motion_is_refused) {
    Rig r;
    CHECK(homeJoint(r, kBase));
    CHECK(r.board.setController(kBase, ControllerKind::Off) == ErrorCode::Ok);
    r.step();
    CHECK(r.out.bridge[kBase].mode() == BridgeMode::Coast);
    int32_t t[kMaxJoints];
    targetsOf(t, kBase, 8000);
    CHECK(r.board.moveTo(maskOf(kBase), t) == ErrorCode::BadValue);
    r.plant[kBase].pos += 30.0;   // moved by hand while off
    // homeAll returns on the homed flag with the joint still settling: let the coasting joint
    // come to rest (viscous friction, 0.2 s), else the observer rightly sees motion on re-enable.
    r.step(1000);
    CHECK(r.board.setController(kBase, ControllerKind::Adrc) == ErrorCode::Ok);
    r.step();
    CHECK_NEAR(r.joint(kBase).reference, r.joint(kBase).position, 1.0);   // holds where it is now
    CHECK(fabs(r.board.appliedDrive(kBase)) < 0.05f);
}

TEST_MAIN("board_faults")
