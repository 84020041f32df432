#include "board.h"

#include "critical_section.h"
#include "firmware_version.h"

namespace edarm {

namespace {

const float kPeriod = gains::kSamplePeriodS;
const int32_t kRate = gains::kSampleRateHz;   // ticks per second (the integer references)
const int32_t kFullScaleQ16 = 1 << gains::kQDrive;
// Current limiter recovery: back to full drive 50 ms after the current fell below the limit
// (0.02 of full scale per tick, Q16).
const int32_t kCurrentScaleRecoveryQ16 = 1311;

int32_t roundToCount(float v) { return static_cast<int32_t>(v >= 0.0f ? v + 0.5f : v - 0.5f); }
int32_t countToQ8(int32_t c) { return fx::shl32(c, gains::kQPos); }   // |c| < 2^21 (the design check)
// Whole counts of a Q8 reference, half away from zero (= roundToCount(q8ToFloat(v)), integer).
int32_t q8ToCount(int32_t v) { return v >= 0 ? (v + 128) >> 8 : -((-v + 128) >> 8); }
float q8ToFloat(int32_t v) { return fx::toFloat(v, gains::kQPos); }
// u * scale / 2^16, rounded; scale in 0..65536 (the current limiter's multiplier).
EDARM_FX_INLINE int32_t scaleDrive(int32_t u, int32_t scale_q16) {
    return scale_q16 == kFullScaleQ16 ? u : fx::narrow(fx::mul(u, scale_q16), 16);   // full scale: exactly u
}
bool isFinite(float v) { return v == v && (v - v) == 0.0f; }   // false for NaN and +-inf
uint32_t msToTicks(uint32_t ms) {
    uint32_t t = static_cast<uint32_t>(static_cast<float>(ms) * 0.001f / kPeriod + 0.5f);
    return t < 1 ? 1 : t;
}
uint8_t bit(uint8_t j) { return static_cast<uint8_t>(1u << j); }

// Switch inputs near motor leads pick up spikes: a new level counts only after
// kInputDebounceSamples equal samples in a row (the first sample after power-up counts at once).
bool debounced(bool sample, bool &state, uint8_t &agree, bool first) {
    if (first || sample == state) {
        state = sample;
        agree = 0;
    } else if (++agree >= gains::kInputDebounceSamples) {
        state = sample;
        agree = 0;
    }
    return state;
}

BoardInfo makeInfo(uint32_t boot_id, ResetCause cause) {
    BoardInfo info;
    info.firmware_version = EDARM_FIRMWARE_VERSION;
    info.config_hash = EDARM_CONFIG_HASH;
    info.boot_id = boot_id;
    info.reset_cause = cause;
    info.sample_period_us = static_cast<uint32_t>(gains::kSamplePeriodS * 1.0e6f + 0.5f);
    info.telemetry_max_hz = gains::kTelemetryMaxHz;
    info.queue_capacity = gains::kSetpointQueueDepth;
    for (uint8_t j = 0; j < kMaxJoints; ++j) {
        info.soft_min[j] = j < gains::kJointCount ? gains::kJoints[j].soft_min : 0;
        info.soft_max[j] = j < gains::kJointCount ? gains::kJoints[j].soft_max : 0;
    }
    return info;
}

}   // namespace

Board::Joints::Joints() {
    for (uint8_t i = 0; i < kMaxJoints; ++i) {
        Joint &jt = j[i];
        jt.cfg = i < gains::kJointCount ? &gains::kJoints[i] : 0;
        jt.current_limit_ma = 0;
        jt.fault_hold_drive_q16 = 0;
        if (jt.cfg) {
            jt.ctl.configure(gains::kJointsQ[i]);
            jt.sup.configure(jt.cfg->supervisor, kPeriod);
            jt.homing.configure(jt.cfg->homing, jt.cfg->motion, kPeriod, kRate);
            // Thresholds of the tick, converted once.
            jt.current_limit_ma = milliamps(jt.cfg->supervisor.current_limit_a);
            jt.fault_hold_drive_q16 = fx::fromFloat(jt.cfg->supervisor.fault_hold_drive, gains::kQDrive);
            // Controller kind from the config now; the first tick re-initialises it bumplessly
            // at the measured position.
            jt.ctl.select(static_cast<ControllerKind>(jt.cfg->initial_controller), 0, 0);
        }
        jt.live = 0;
        jt.profile_target = 0;
        jt.motion = Motion::Hold;
        jt.raw_prev = 0;
        jt.offset = 0;
        jt.position = 0;
        jt.raw_delta = 0;
        jt.illegal = 0;
        jt.current_ma = 0;
        jt.switch_closed = false;
        jt.switch_agree = 0;
        jt.ref_q8 = 0;
        jt.vel_q8 = 0;
        jt.acc_q4 = 0;
        jt.drive_q16 = 0;
        jt.current_scale_q16 = kFullScaleQ16;
        jt.hold_target_q8 = 0;
        jt.homed = false;
        jt.faults = 0;
        jt.safe_mode = BridgeMode::Brake;
        jt.fault_hold = false;
    }
}

Board::Board(uint32_t boot_id, ResetCause reset_cause)
    : tick_(0), overruns_(0), frames_applied_(0), refused_joint_(kNoJoint), last_host_tick_(0), report_epoch_(1),
      host_timeout_ticks_(msToTicks(gains::kHostTimeoutMs)), board_faults_(0), watchdog_armed_(false),
      estop_latched_(false), estop_input_(false), estop_agree_(0), started_(false), stop_pending_(false),
      host_connected_(false), joints_(all_.j), info_(makeInfo(boot_id, reset_cause)), tx_sink_(tx_),
      protocol_(*this, info_, tx_sink_) {
#if EDARM_PLAN_HOOKS
    plan_hook_ = 0;
    plan_hook_context_ = 0;
#endif
}

const char *Board::jointName(uint8_t joint) const {
    // From the config table, not joints_: the protocol may ask while the board is constructed.
    return joint < gains::kJointCount ? gains::kJoints[joint].name : "?";
}

// ---------------------------------------------------------------- tick

void Board::tick(const BoardInputs &in, BoardOutputs &out) {
    sense(in);
    applyPendingStop();
    // Host link: commands act on this tick's positions.
    serviceLink(in.host_connected);
    act(out);
    finishLink();
}

void Board::controlTick(const BoardInputs &in, BoardOutputs &out) {
    sense(in);
    act(out);
}

void Board::serviceHost(bool host_connected) {
    applyPendingStop();
    serviceLink(host_connected);
    finishLink();
}

void Board::sense(const BoardInputs &in) {
    ++tick_;
    const uint8_t n = gains::kJointCount;

    // 1. Sensors.
    for (uint8_t i = 0; i < n; ++i) {
        Joint &j = joints_[i];
        const int32_t raw = in.encoder_count[i];
        if (!started_) j.raw_prev = raw;
        // Difference in unsigned arithmetic: a counter wrap is a small step, not a jump.
        j.raw_delta = static_cast<int32_t>(static_cast<uint32_t>(raw) - static_cast<uint32_t>(j.raw_prev));
        j.raw_prev = raw;
        j.position = raw + j.offset;
        j.illegal = in.encoder_illegal[i];
        j.current_ma = in.current_ma[i];
        debounced(in.limit_switch[i], j.switch_closed, j.switch_agree, !started_);
    }
    if (!started_) {
        // Power-up: hold wherever the arm is, with the configured controller (a command
        // given through the API before the first tick keeps its motion).
        for (uint8_t i = 0; i < n; ++i) {
            Joint &j = joints_[i];
            if (j.motion == Motion::Hold) holdHere(j);
            j.ctl.select(static_cast<ControllerKind>(j.cfg->initial_controller), countToQ8(j.position), j.position);
            j.sup.reset(j.switch_closed);
        }
        started_ = true;
    }

    // 2. Hardware e-stop (latched; clear() refuses while the input is still active).
    debounced(in.estop_input, estop_input_, estop_agree_, tick_ == 1);
    if (estop_input_ && !estop_latched_) latchEstop();
}

void Board::act(BoardOutputs &out) {
    const uint8_t n = gains::kJointCount;
    // 4. Host watchdog: silence while commanded motion runs => stop and hold, report.
    //    Armed by a motion command, disarmed once every joint is at rest again.
    if (watchdog_armed_ && !anyMotion()) watchdog_armed_ = false;
    if (watchdog_armed_ && tick_ - last_host_tick_ > host_timeout_ticks_) {
        stop_pending_ = true;   // planned outside the interrupt (applyPendingStop)
        board_faults_ |= kBoardFaultHostTimeout;
        watchdog_armed_ = false;
        noteReport();
    }

    // 5. Streamed setpoints (nothing to do while the queue is idle: its step would return 0).
    uint8_t queue_driven = 0;
    if (!estop_latched_ && !player_.idle()) {
        int32_t refs[kMaxJoints];
        int32_t vels[kMaxJoints];
        for (uint8_t i = 0; i < kMaxJoints; ++i) {
            refs[i] = joints_[i].ref_q8;
            vels[i] = joints_[i].vel_q8;
        }
        queue_driven = player_.step(refs, vels, kRate);
        for (uint8_t i = 0; i < n; ++i) {
            if ((queue_driven & bit(i)) && joints_[i].motion == Motion::Queue) {
                joints_[i].ref_q8 = refs[i];
                joints_[i].vel_q8 = vels[i];
            }
        }
    }

    // 6. Per joint: reference, supervisor, controller, bridge; one copy of the code per joint,
    //    with that joint's generated gains folded in (actJoint<J>).
    EachJoint<0>::act(*this, queue_driven, out);
    for (uint8_t i = n; i < kMaxJoints; ++i) out.bridge[i] = BridgeCommand::coast();
}

inline __attribute__((always_inline)) int32_t Board::limitCurrent(Joint &j) {
    // The L298 has no current limit of its own: reversing a motor at speed (plugging) draws
    // (V + E)/R, up to twice the stall current. Above current_limit_a the drive is scaled down
    // in proportion to the overshoot (the current is quasi-static, so this lands near the limit
    // in 2-3 ticks) and recovers by 0.02 of full scale per tick. The observer is fed the scaled
    // drive, exactly like saturation. Q16; the one division is the M3's hardware UDIV.
    if (j.current_ma > j.current_limit_ma) {
        j.current_scale_q16 =
            static_cast<int32_t>(static_cast<uint32_t>(j.current_scale_q16) *
                                 static_cast<uint32_t>(j.current_limit_ma) / static_cast<uint32_t>(j.current_ma));
    } else {
        j.current_scale_q16 += kCurrentScaleRecoveryQ16;
        if (j.current_scale_q16 > kFullScaleQ16) j.current_scale_q16 = kFullScaleQ16;
    }
    return j.current_scale_q16;
}

void Board::updateMotion(uint8_t index, uint8_t queue_driven) {
    Joint &j = joints_[index];
    if (estop_latched_ || j.faults) return;   // held where the fault / e-stop found it
    switch (j.motion) {
    case Motion::Hold:
        j.ref_q8 = j.hold_target_q8;
        j.vel_q8 = 0;
        j.acc_q4 = 0;
        break;
    case Motion::Profile:
        if (j.track[j.live].step(j.ref_q8, j.vel_q8, j.acc_q4)) {
            noteReport();
            j.motion = Motion::Hold;
            j.hold_target_q8 = j.ref_q8;
        }
        break;
    case Motion::Queue:
        j.acc_q4 = 0;   // piecewise-linear segments: no acceleration to feed forward
        if (!(queue_driven & bit(index)) && player_.idle()) {
            noteReport();
            j.motion = Motion::Hold;
            j.hold_target_q8 = j.ref_q8;
            j.vel_q8 = 0;
        }
        break;
    case Motion::Homing: {
        int32_t delta;   // integer (core/homing.h)
        if (j.homing.tick(j.position, j.switch_closed, j.ref_q8, j.vel_q8, delta)) {
            j.offset += delta;
            j.position += delta;
            j.ctl.shiftPosition(delta);
        }
        j.acc_q4 = 0;
        if (j.homing.state() == HomingState::Homed) {
            noteReport();
            j.homed = true;
            j.motion = Motion::Hold;
            j.hold_target_q8 = j.ref_q8;
        } else if (j.homing.state() == HomingState::Failed) {
            latch(index, kFaultHomingTimeout);
        }
        break;
    }
    }
}

template <uint8_t J> void Board::actJoint(uint8_t queue_driven, BoardOutputs &out) {
    const gains::QJointGains &g = gains::kJointsQ[J];
    updateMotion(J, queue_driven);
    Joint &j = joints_[J];
    const int32_t y = j.position;

    SupervisorInputQ si;
    si.raw_delta = j.raw_delta;
    si.illegal = j.illegal;
    si.current_ma = j.current_ma;
    si.switch_closed = j.switch_closed;
    si.homing = j.homing.active();
    si.following_applies = j.motion == Motion::Profile || j.motion == Motion::Queue;
    si.following_error_q8 = fx::subSat(j.ref_q8, countToQ8(y));   // = sat32(int64 difference)
    si.drive_q16 = j.drive_q16;
    const uint16_t detected = j.sup.check(si);
    if (detected & ~j.faults) latch(J, detected);

    const int32_t requested = j.ctl.computeWith(g, j.ref_q8, y, j.vel_q8, j.acc_q4);
    int32_t applied = 0;
    BridgeCommand cmd;
    if (estop_latched_) {
        cmd = BridgeCommand::brake();
    } else if (j.faults && j.fault_hold && j.ctl.kind() != ControllerKind::Off) {
        // Gravity axis: hold where the fault found it, drive bounded and current-limited,
        // so the arm does not fall on a shorted motor (docs/firmware.md, "Safe states").
        const int32_t u = fx::clamp(requested, -j.fault_hold_drive_q16, j.fault_hold_drive_q16);
        applied = scaleDrive(u, limitCurrent(j));
        cmd = BridgeCommand::driveQ16(gains::kJoints[J].drive_polarity < 0 ? -applied : applied);
    } else if (j.faults) {
        cmd = j.safe_mode == BridgeMode::Coast ? BridgeCommand::coast() : BridgeCommand::brake();
    } else if (j.ctl.kind() == ControllerKind::Off) {
        cmd = BridgeCommand::coast();
    } else {
        applied = scaleDrive(requested, limitCurrent(j));
        cmd = BridgeCommand::driveQ16(gains::kJoints[J].drive_polarity < 0 ? -applied : applied);
    }
    j.ctl.commitAfterCompute(g, applied);
    j.drive_q16 = applied;
    out.bridge[J] = cmd;
}

// ---------------------------------------------------------------- faults and stops

void Board::holdHere(Joint &j) {
    noteReport();
    j.motion = Motion::Hold;
    j.ref_q8 = countToQ8(j.position);
    j.hold_target_q8 = j.ref_q8;
    j.vel_q8 = 0;
    j.acc_q4 = 0;
}

// The observer restarts from rest (no load assumed) at the measured position: a fault that
// came from a jam or a saturated drive must not carry that drive into the hold, and a real
// gravity load is learnt again within a few observer time constants.
void Board::enterFaultHold(Joint &j) {
    j.ctl.select(j.ctl.kind(), countToQ8(j.position), j.position);
    j.ctl.forgetDrive(j.position);
}

// ---------------------------------------------------------------- planning outside the mask
//
// A command's float planning (6 LSPB plans ~ 50 k instructions on the M3) must not run with
// the control interrupt masked. snapshot() copies what the plans start from inside a short
// CriticalSection; the plans are made unmasked into each joint's spare track; publishProfile()
// flips them live inside a second short one, after the command re-validated the state the
// tick may have changed meanwhile (a fault, the e-stop, a queue that drained).
//
// Ticks that ran between the two sections (e = tick_ - snap.tick: 0 in the SIL and the tests;
// on the Due the unmasked planning, <= ~2 ms, spans e <= 2 ticks at 1 kHz, <= ~20 at 10 kHz)
// are fast-forwarded: a joint whose reference did not move (holding) starts its plan fresh,
// exactly where it stands; a moving joint's new track is advanced by e ticks
// (ProfileTrack::advance). The old motion and the new plan both left the snapshot's (ref, vel)
// with |accel| <= max_accel, so at the first tick the new track plays (e + 1 after the
// snapshot) its reference differs from the one the old motion would have played by at most
// 1/2*|a_new - a_old|*((e+1)*T)^2 <= max_accel*((e+1)*T)^2 counts, its velocity by
// 2*max_accel*(e+1)*T: with 20,000 counts/s^2 (the fastest joint) and (e+1)*T = 3 ms,
// 0.18 counts (firmware/tests/test_profile_track.cpp checks the bound).

void Board::snapshot(MotionSnapshot &snap) const {
    snap.tick = tick_;
    snap.streaming = player_.streamingMask();
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {
        snap.ref_q8[i] = joints_[i].ref_q8;
        snap.vel_q8[i] = joints_[i].vel_q8;
        snap.motion[i] = joints_[i].motion;
    }
}

// Inside a CriticalSection: the spare track of joint `index` (planned from `snap`) goes live.
void Board::publishProfile(uint8_t index, const MotionSnapshot &snap, int32_t target_count) {
    Joint &j = joints_[index];
    ProfileTrack &next = spare(j);
    if (j.ref_q8 != snap.ref_q8[index] || snap.vel_q8[index] != 0) next.advance(tick_ - snap.tick);
    j.live ^= 1;
    j.profile_target = target_count;
    j.motion = Motion::Profile;
}

// Controlled stop of joint `index`, planned (unmasked) from `snap`: decelerate from the
// reference velocity at max_accel, then hold. A homed joint never stops beyond its soft
// limits: if the braking distance at max_accel would cross one (a streamed segment ending at
// the limit, stopped early), it brakes harder, just enough to come to rest on the limit.
Board::StopPlan Board::planStop(uint8_t index, const MotionSnapshot &snap, int32_t &target_count) {
    Joint &j = joints_[index];
    if (snap.motion[index] == Motion::Hold) return StopPlan::None;
    const float amax = j.cfg->motion.max_accel_cps2;
    const float ref = q8ToFloat(snap.ref_q8[index]), vel = q8ToFloat(snap.vel_q8[index]);
    LspbProfile plan;
    plan.planStop(ref, vel, amax);
    if (j.homed) {   // a moving joint's `homed` changes only by a fault (then it is held)
        const float lo = static_cast<float>(j.cfg->soft_min);
        const float hi = static_cast<float>(j.cfg->soft_max);
        const float stop = plan.finalPosition();
        if (stop > hi || stop < lo) {
            const int32_t limit = stop > hi ? j.cfg->soft_max : j.cfg->soft_min;
            float room = static_cast<float>(limit) - ref;
            if (room < 0.0f) room = -room;
            if (room < 0.5f) {
                target_count = limit;
                return StopPlan::HoldAtLimit;
            }
            const float needed = vel * vel / (2.0f * room);
            plan.planStop(ref, vel, needed > amax ? needed : amax);
        }
    }
    spare(j).load(plan, kPeriod, kRate);
    target_count = roundToCount(plan.finalPosition());
    return StopPlan::Profile;
}

// Stop every moving joint (queued_only: those in queue motion) and clear the setpoint queue.
void Board::stopJoints(bool queued_only) {
    MotionSnapshot snap;
    {
        CriticalSection cs;
        snapshot(snap);
    }
    StopPlan plans[kMaxJoints];
    int32_t targets[kMaxJoints];
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {   // unmasked: the tick runs meanwhile
        plans[i] = StopPlan::None;
        targets[i] = 0;
        if (!queued_only || snap.motion[i] == Motion::Queue) plans[i] = planStop(i, snap, targets[i]);
    }
    planPoint(PlanPoint::Stop);
    CriticalSection cs;
    player_.clear();
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {
        Joint &j = joints_[i];
        // Held meanwhile (a fault, the e-stop, the end of its motion): it stays held.
        if (plans[i] == StopPlan::None || j.motion == Motion::Hold) continue;
        if (j.motion == Motion::Homing) j.homing.abort();
        if (plans[i] == StopPlan::HoldAtLimit) {
            holdHere(j);
            j.hold_target_q8 = j.ref_q8 = countToQ8(targets[i]);
        } else {
            publishProfile(i, snap, targets[i]);
        }
    }
}

bool Board::anyMotion() const {
    if (!player_.idle()) return true;
    for (uint8_t i = 0; i < gains::kJointCount; ++i)
        if (joints_[i].motion != Motion::Hold) return true;
    return false;
}

// A stop the control interrupt asked for (host watchdog, a joint's first fault): the six stop
// profiles are float planning, so the main loop makes them at its next pass (serviceHost; in
// tick() right after sense). Until then the other joints go on along their references.
void Board::applyPendingStop() {
    bool pending;
    {
        CriticalSection cs;
        pending = stop_pending_;
        stop_pending_ = false;
    }
    if (pending) stopJoints(false);
}

void Board::latch(uint8_t index, uint16_t faults) {
    Joint &j = joints_[index];
    noteReport();
    const bool first = j.faults == 0;
    j.faults = static_cast<uint16_t>(j.faults | faults);
    // Overcurrent: take the supply off the motor (coast); everything else brakes, except on a
    // gravity axis (fault_hold_drive > 0), which holds position unless the count or the motor
    // current can no longer be trusted (encoder, overcurrent).
    j.safe_mode = (j.faults & kFaultOvercurrent) ? BridgeMode::Coast : BridgeMode::Brake;
    const bool could_hold = j.fault_hold;
    j.fault_hold = j.fault_hold_drive_q16 > 0 && !(j.faults & (kFaultEncoder | kFaultOvercurrent));
    if (faults & kFaultEncoder) j.homed = false;   // the count can no longer be trusted
    if (j.homing.active() || j.homing.state() == HomingState::Failed) {
        j.homing.fail();
        j.homed = false;
    }
    holdHere(j);
    if (j.fault_hold && !could_hold) enterFaultHold(j);
    // Coordinated motion must not go on with one joint missing: every other joint stops
    // (stopJoints() skips the faulted ones, which hold already).
    if (first) stop_pending_ = true;
}

// ---------------------------------------------------------------- BoardControl

ErrorCode Board::checkMotion(uint8_t mask, const int32_t *targets, bool queued) const {
    const uint8_t n = gains::kJointCount;
    refused_joint_ = kNoJoint;
    if (mask == 0) return ErrorCode::Syntax;
    if (mask >> n) return ErrorCode::BadJoint;
    if (estop_latched_) return ErrorCode::EStop;
    for (uint8_t i = 0; i < n; ++i)
        if ((mask & bit(i)) && joints_[i].faults) return refuse(i, ErrorCode::Faulted);
    for (uint8_t i = 0; i < n; ++i) {
        if (!(mask & bit(i))) continue;
        const Joint &j = joints_[i];
        if (j.homing.active()) return refuse(i, ErrorCode::Busy);
        if (!queued && (player_.streamingMask() & bit(i))) return refuse(i, ErrorCode::Busy);
        if (queued && j.motion == Motion::Profile) return refuse(i, ErrorCode::Busy);
    }
    for (uint8_t i = 0; i < n; ++i)
        if ((mask & bit(i)) && joints_[i].ctl.kind() == ControllerKind::Off) return refuse(i, ErrorCode::BadValue);
    for (uint8_t i = 0; i < n; ++i)
        if ((mask & bit(i)) && !joints_[i].homed) return refuse(i, ErrorCode::NotHomed);
    for (uint8_t i = 0; i < n; ++i) {
        if (!(mask & bit(i))) continue;
        const gains::JointConfig &c = *joints_[i].cfg;
        if (targets[i] < c.soft_min || targets[i] > c.soft_max) return refuse(i, ErrorCode::OutOfRange);
    }
    return ErrorCode::Ok;
}

// checkMotion again, after planning unmasked: of what it checks, the tick can only latch the
// e-stop or a fault (which also clears `homed`); the rest it changes only towards passing (a
// profile, the stream or homing ends) or not at all (controller kind, soft limits: commands).
ErrorCode Board::recheckMotion(uint8_t mask) const {
    refused_joint_ = kNoJoint;
    if (estop_latched_) return ErrorCode::EStop;
    for (uint8_t i = 0; i < gains::kJointCount; ++i)
        if ((mask & bit(i)) && joints_[i].faults) return refuse(i, ErrorCode::Faulted);
    return ErrorCode::Ok;
}

ErrorCode Board::moveTo(uint8_t mask, const int32_t targets[kMaxJoints]) {
    MotionSnapshot snap;
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        ++frames_applied_;
        const ErrorCode err = checkMotion(mask, targets, false);
        if (err != ErrorCode::Ok) return err;
        snapshot(snap);
    }
    int32_t finals[kMaxJoints];
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {   // unmasked: the tick runs meanwhile
        if (!(mask & bit(i))) continue;
        Joint &j = joints_[i];
        LspbProfile plan;
        plan.plan(q8ToFloat(snap.ref_q8[i]), q8ToFloat(snap.vel_q8[i]), static_cast<float>(targets[i]),
                  j.cfg->motion.max_speed_cps, j.cfg->motion.max_accel_cps2);
        spare(j).load(plan, kPeriod, kRate);
        finals[i] = roundToCount(plan.finalPosition());
    }
    planPoint(PlanPoint::Move);
    CriticalSection cs;
    const ErrorCode err = recheckMotion(mask);   // a fault or the e-stop meanwhile
    if (err != ErrorCode::Ok) return err;
    for (uint8_t i = 0; i < gains::kJointCount; ++i)
        if (mask & bit(i)) publishProfile(i, snap, finals[i]);
    armWatchdog();
    return ErrorCode::Ok;
}

ErrorCode Board::stepTo(uint8_t mask, const int32_t targets[kMaxJoints]) {
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    const ErrorCode err = checkMotion(mask, targets, false);
    if (err != ErrorCode::Ok) return err;
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {
        if (!(mask & bit(i))) continue;
        Joint &j = joints_[i];
        j.motion = Motion::Hold;   // a raw jump: no profile, no following-error check
        j.hold_target_q8 = countToQ8(targets[i]);
        j.vel_q8 = 0;
    }
    armWatchdog();
    return ErrorCode::Ok;
}

ErrorCode Board::setController(uint8_t joint, ControllerKind kind) {
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    if (joint >= gains::kJointCount) return ErrorCode::BadJoint;
    if (kind != ControllerKind::Off && kind != ControllerKind::Adrc && kind != ControllerKind::Pd)
        return ErrorCode::BadValue;
    Joint &j = joints_[joint];
    if (j.homing.active() || (player_.streamingMask() & bit(joint))) return ErrorCode::Busy;
    const ControllerKind before = j.ctl.kind();
    // From off (coasting, the joint may have been moved by hand) or to off: hold here.
    if (before == ControllerKind::Off || kind == ControllerKind::Off) holdHere(j);
    j.ctl.select(kind, j.ref_q8, j.position);
    return ErrorCode::Ok;
}

ErrorCode Board::setPdGains(uint8_t joint, float kp, float td) {
    // The checks and the float conversion depend on no shared state: unmasked.
    ErrorCode err = ErrorCode::Ok;
    int32_t kp_q = 0, kd_q = 0;
    if (joint >= gains::kJointCount) err = ErrorCode::BadJoint;
    else if (!isFinite(kp) || !isFinite(td) || kp < 0.0f || td < 0.0f) err = ErrorCode::BadValue;
    else if (!JointControllerQ::pdGainsQ(kp, td, kPeriod, kp_q, kd_q))   // below 2 drive per count, kd too
        err = ErrorCode::BadValue;
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    if (err == ErrorCode::Ok) joints_[joint].ctl.setPdGainsQ(kp_q, kd_q);
    return err;
}

ErrorCode Board::setRelay(uint8_t joint, float amplitude, float hysteresis_counts) {
    // Argument checks and float conversions unmasked (the drive limit is the config's).
    ErrorCode err = ErrorCode::Ok;
    int32_t amplitude_q16 = 0, hysteresis_q8 = 0;
    if (joint >= gains::kJointCount) {
        err = ErrorCode::BadJoint;
    } else if (!isFinite(amplitude) || !isFinite(hysteresis_counts) || amplitude <= 0.0f ||
               amplitude > fx::toFloat(joints_[joint].ctl.driveLimit(), gains::kQDrive) || hysteresis_counts < 0.0f ||
               hysteresis_counts > static_cast<float>(gains::kQMaxPosition)) {
        err = ErrorCode::BadValue;
    } else {
        amplitude_q16 = fx::fromFloat(amplitude, gains::kQDrive);
        hysteresis_q8 = fx::fromFloat(hysteresis_counts, gains::kQPos);
    }
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    if (err != ErrorCode::Ok) return err;
    Joint &j = joints_[joint];
    if (estop_latched_) return ErrorCode::EStop;
    if (j.faults) return ErrorCode::Faulted;
    if (!j.homed) return ErrorCode::NotHomed;
    if (j.homing.active() || j.motion != Motion::Hold || (player_.streamingMask() & bit(joint))) return ErrorCode::Busy;
    if (j.ctl.kind() == ControllerKind::Off) holdHere(j);
    j.ctl.setRelay(amplitude_q16, hysteresis_q8);
    j.ctl.select(ControllerKind::Relay, j.ref_q8, j.position);
    armWatchdog();
    return ErrorCode::Ok;
}

ErrorCode Board::home(uint8_t mask) {
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    refused_joint_ = kNoJoint;
    const uint8_t n = gains::kJointCount;
    if (mask == 0) return ErrorCode::Syntax;
    if (mask >> n) return ErrorCode::BadJoint;
    if (estop_latched_) return ErrorCode::EStop;
    for (uint8_t i = 0; i < n; ++i)
        if ((mask & bit(i)) && joints_[i].faults) return refuse(i, ErrorCode::Faulted);
    for (uint8_t i = 0; i < n; ++i) {
        if (!(mask & bit(i))) continue;
        const Joint &j = joints_[i];
        if (j.homing.active() || j.motion != Motion::Hold || (player_.streamingMask() & bit(i)))
            return refuse(i, ErrorCode::Busy);
    }
    for (uint8_t i = 0; i < n; ++i)
        if ((mask & bit(i)) && joints_[i].ctl.kind() == ControllerKind::Off) return refuse(i, ErrorCode::BadValue);
    for (uint8_t i = 0; i < n; ++i) {
        if (!(mask & bit(i))) continue;
        Joint &j = joints_[i];
        j.homed = false;
        j.homing.start(j.ref_q8, j.switch_closed);
        j.motion = Motion::Homing;
    }
    armWatchdog();
    return ErrorCode::Ok;
}

ErrorCode Board::queuePush(uint8_t mask, const int32_t targets[kMaxJoints], uint16_t duration_ms) {
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        ++frames_applied_;
    }
    // Validated and prepared unmasked against a snapshot, queued only if what that depended on
    // (which joints stream, where a joint new to the stream stands) is unchanged, else done
    // again. The tick changes it at most twice (the queue drains, clearing every streaming bit
    // at once; a stepped joint's reference jumps to its target once), so the third attempt
    // succeeds; a fourth is refused busy rather than looping.
    for (uint8_t attempt = 0;; ++attempt) {
        MotionSnapshot snap;
        {
            CriticalSection cs;
            const ErrorCode err = checkMotion(mask, targets, true);
            if (err != ErrorCode::Ok) return err;
            snapshot(snap);
        }
        if (duration_ms == 0) return ErrorCode::BadValue;
        const uint32_t ticks = msToTicks(duration_ms);
        if (ticks > 0xFFFFu) return ErrorCode::BadValue;
        const float seconds = static_cast<float>(ticks) * kPeriod;
        for (uint8_t i = 0; i < gains::kJointCount; ++i) {
            if (!(mask & bit(i))) continue;
            const Joint &j = joints_[i];
            const bool streaming = snap.streaming & bit(i);
            const float from = streaming ? player_.tailTarget(i) : q8ToFloat(snap.ref_q8[i]);
            float dist = static_cast<float>(targets[i]) - from;
            if (dist < 0.0f) dist = -dist;
            // A streamed segment faster than the joint's speed limit is refused, not slowed.
            if (dist > j.cfg->motion.max_speed_cps * seconds * 1.0001f + 0.5f) return refuse(i, ErrorCode::BadValue);
            // So is one whose speed change from the previous segment (from rest when the joint
            // is not streaming) exceeds max_accel over the time between the two segments'
            // midpoints; whole-count targets may add one count per segment to each speed (a
            // stopped joint's "previous segment" counts as one of the same duration, so a stream
            // that resumes after the queue ran dry may restart with a count or two).
            const float prev_s = streaming ? player_.lastSeconds() : 0.0f;
            float dv = (static_cast<float>(targets[i]) - from) / seconds - (streaming ? player_.lastSpeed(i) : 0.0f);
            if (dv < 0.0f) dv = -dv;
            const float slack = 1.0f / seconds + 1.0f / (prev_s > 0.0f ? prev_s : seconds);
            if (dv > j.cfg->motion.max_accel_cps2 * 0.5f * (seconds + prev_s) * 1.0001f + slack)
                return refuse(i, ErrorCode::BadValue);
        }
        TimedSetpoint s;
        s.mask = mask;
        s.duration_ticks = static_cast<uint16_t>(ticks);
        float from[kMaxJoints];
        for (uint8_t i = 0; i < kMaxJoints; ++i) {
            s.target[i] = targets[i];
            from[i] = i < gains::kJointCount ? q8ToFloat(snap.ref_q8[i]) : 0.0f;
        }
        SetpointPlayer<gains::kSetpointQueueDepth>::Prepared prepared;
        player_.prepare(s, from, seconds, snap.streaming, prepared);
        planPoint(PlanPoint::Queue);

        CriticalSection cs;
        const ErrorCode err = recheckMotion(mask);   // a fault or the e-stop meanwhile
        if (err != ErrorCode::Ok) return err;
        bool unchanged = (player_.streamingMask() & mask) == (snap.streaming & mask);
        for (uint8_t i = 0; i < gains::kJointCount; ++i)
            if ((mask & bit(i)) && !(snap.streaming & bit(i)) && joints_[i].ref_q8 != snap.ref_q8[i]) unchanged = false;
        if (!unchanged) {
            if (attempt < 2) continue;
            return ErrorCode::Busy;
        }
        if (!player_.commit(prepared)) return ErrorCode::QueueFull;
        for (uint8_t i = 0; i < gains::kJointCount; ++i) {
            if (!(mask & bit(i))) continue;
            joints_[i].motion = Motion::Queue;
            joints_[i].vel_q8 = 0;
        }
        armWatchdog();
        return ErrorCode::Ok;
    }
}

ErrorCode Board::queueClear() {
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        ++frames_applied_;
    }
    stopJoints(true);
    return ErrorCode::Ok;
}

ErrorCode Board::stop() {
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        ++frames_applied_;
    }
    stopJoints(false);
    return ErrorCode::Ok;
}

void Board::estop() {
    CriticalSection cs;   // called from the host link (main loop on the Due)
    ++frames_applied_;
    latchEstop();
}

void Board::latchEstop() {
    noteReport();
    estop_latched_ = true;
    board_faults_ |= kBoardFaultEStop;
    player_.clear();
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {
        Joint &j = joints_[i];
        if (j.homing.active()) {
            j.homing.abort();
            j.homed = false;
        }
        holdHere(j);
    }
}

ErrorCode Board::clear() {
    // One short masked section per joint, then one for the board: each joint restarts whole
    // (faults off, supervisor reset, bumpless hold where it stands) inside its own, so the
    // interrupt is never masked for six restarts at once. While the e-stop is latched the
    // restarted joints still brake; it is released last, once every joint has restarted.
    bool was_estop;
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        ++frames_applied_;
        if (estop_input_) return ErrorCode::EStop;   // the hardware button is still pressed
        was_estop = estop_latched_;
    }
    for (uint8_t i = 0; i < gains::kJointCount; ++i) {
        CriticalSection cs;
        Joint &j = joints_[i];
        if (!j.faults && !was_estop) continue;   // a fault latched from here on is newer than the clear
        j.faults = 0;
        j.fault_hold = false;
        if (j.homing.state() == HomingState::Failed) j.homing.abort();
        j.sup.reset(j.switch_closed);
        j.current_scale_q16 = kFullScaleQ16;
        holdHere(j);
        j.ctl.select(j.ctl.kind(), countToQ8(j.position), j.position);   // bumpless restart where it is
    }
    CriticalSection cs;
    if (estop_input_) return ErrorCode::EStop;   // pressed meanwhile: the latch stays
    estop_latched_ = false;
    board_faults_ = 0;
    return ErrorCode::Ok;
}

void Board::hostActivity() {
    CriticalSection cs;   // called from the host link (main loop on the Due)
    last_host_tick_ = tick_;
    board_faults_ = static_cast<uint16_t>(board_faults_ & ~kBoardFaultHostTimeout);
}

void Board::status(BoardStatus &out) const {
    // One tick's state, copied as integers inside a short masked section; the float
    // conversions (soft float on the M3) run after it, unmasked.
    struct Raw {
        int32_t ref_q8, drive_q16, current_ma, target;
        bool queued;   // target: the queue's float tail, rounded below
        float queue_target;
    } raw[kMaxJoints];
    {
        CriticalSection cs;   // called from the host link (main loop on the Due)
        out.tick = tick_;
        out.faults = board_faults_;
        out.overruns = overruns_;
        out.queue_free = player_.freeSlots();
        out.queue_waiting = static_cast<uint16_t>(player_.depth() - player_.freeSlots());
        out.queue_applied = player_.applied();
        out.frames_applied = frames_applied_;
        for (uint8_t i = 0; i < kMaxJoints; ++i) {
            JointStatus &s = out.joint[i];
            const Joint &j = joints_[i];
            Raw &r = raw[i];
            s.position = j.position;
            r.ref_q8 = j.ref_q8;
            r.drive_q16 = j.drive_q16;
            r.current_ma = j.current_ma;
            s.faults = j.faults;
            s.controller = j.ctl.kind();
            s.homing = j.homing.state();
            r.queued = j.motion == Motion::Queue;
            r.queue_target = 0.0f;
            switch (j.motion) {
            case Motion::Profile: r.target = j.profile_target; break;
            case Motion::Queue:
                r.target = 0;
                r.queue_target = player_.tailTarget(i);
                break;
            case Motion::Homing: r.target = j.cfg ? j.cfg->homing.park_counts : 0; break;
            case Motion::Hold:
            default: r.target = q8ToCount(j.hold_target_q8); break;
            }
            uint16_t flags = 0;
            if (j.homed) flags |= kFlagHomed;
            if (j.motion != Motion::Hold) flags |= kFlagMoving;
            if (j.ctl.saturated() && j.drive_q16 != 0) flags |= kFlagSaturated;
            if (j.current_scale_q16 < kFullScaleQ16) flags |= kFlagCurrentLimited;
            if (j.ctl.holding()) flags |= kFlagInDeadband;   // the hold latch (bit kept for the protocol)
            if (j.switch_closed) flags |= kFlagAtLimit;
            s.flags = flags;
        }
    }
    for (uint8_t i = 0; i < kMaxJoints; ++i) {
        JointStatus &s = out.joint[i];
        const Raw &r = raw[i];
        s.reference = q8ToFloat(r.ref_q8);
        s.drive = fx::toFloat(r.drive_q16, gains::kQDrive);
        s.current_a = static_cast<float>(r.current_ma) * 0.001f;
        s.target = r.queued ? roundToCount(r.queue_target) : r.target;
    }
}

// ---------------------------------------------------------------- link

void Board::serviceLink(bool host_connected) {
    if (host_connected != host_connected_) {
        host_connected_ = host_connected;
        protocol_.hostConnected(host_connected_);
    }
    protocol_.service(rx_, kRxBytesPerTick, kLinesPerService);
}

void Board::finishLink() { protocol_.tick(tick_); }

}   // namespace edarm
