// Board motion on the rig: homing (count set at the switch edge, park), profiled moves
// within limits to the target, the timed setpoint queue, stop, controller switching.
#include "board_rig.h"
#include "tiny_test.h"

using namespace edarm;
using rig::maskOf;
using rig::Rig;

namespace {
void only(int32_t t[kMaxJoints], int j, int32_t v) {
    for (int i = 0; i < kMaxJoints; ++i) t[i] = 0;
    t[j] = v;
}
}   // namespace

TEST(homing_sets_the_count_at_the_switch_edge_and_parks) {
    Rig r;
    r.plant[1].pos = 800.0;   // shoulder starts somewhere above its switch
    CHECK(r.board.home(maskOf(1)) == ErrorCode::Ok);
    HomingState seen[8];
    int nseen = 0;
    HomingState last = HomingState::NotHomed;
    for (int i = 0; i < 40000; ++i) {
        r.step();
        const HomingState h = r.joint(1).homing;
        if (h != last && nseen < 8) seen[nseen++] = h;
        last = h;
        if (h == HomingState::Homed || h == HomingState::Failed) break;
    }
    CHECK(last == HomingState::Homed);
    CHECK(nseen == 5);
    if (nseen == 5) {
        CHECK(seen[0] == HomingState::Seeking);
        CHECK(seen[1] == HomingState::BackingOff);
        CHECK(seen[2] == HomingState::Approaching);
        CHECK(seen[3] == HomingState::Parking);
        CHECK(seen[4] == HomingState::Homed);
    }
    const gains::HomingParams &h = gains::kJoints[1].homing;
    // board count = plant count - switch edge + switch_counts (the edge is at -100 in the rig)
    r.step(1500);   // settle at the park position
    const double offset = r.joint(1).position - floor(r.plant[1].pos);
    CHECK_NEAR(offset, h.switch_counts - r.plant[1].switch_below, 2.0);
    CHECK_NEAR(r.joint(1).position, h.park_counts, 2.0);
    CHECK(r.joint(1).flags & kFlagHomed);
    CHECK_EQ(r.joint(1).faults, 0);
}

TEST(homing_starting_on_the_switch_backs_off_first) {
    Rig r;
    r.plant[2].pos = -150.0;   // already pressing the switch (closed at power-up)
    r.step();
    CHECK(r.joint(2).flags & kFlagAtLimit);
    CHECK_EQ(r.joint(2).faults, 0);
    CHECK(r.board.home(maskOf(2)) == ErrorCode::Ok);
    r.step();
    CHECK(r.joint(2).homing == HomingState::BackingOff);
    const int n = r.stepUntil([&] { return r.joint(2).homing == HomingState::Homed; }, 40000);
    CHECK(n > 0);
}

TEST(profiled_move_reaches_the_target_within_limits) {
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    r.step(1000);
    const int32_t start = r.joint(0).position;
    int32_t t[kMaxJoints];
    only(t, 0, start + 3000);
    CHECK(r.board.moveTo(maskOf(0), t) == ErrorCode::Ok);
    const gains::MotionLimits &m = gains::kJoints[0].motion;
    float prev = r.joint(0).reference;
    float max_speed = 0.0f;
    const int ticks = r.stepUntil(
        [&] {
            const float ref = r.joint(0).reference;
            const float v = (ref - prev) / gains::kSamplePeriodS;
            prev = ref;
            if (fabsf(v) > max_speed) max_speed = fabsf(v);
            return (r.joint(0).flags & kFlagMoving) == 0;
        },
        10000);
    const float expected = 3000.0f / m.max_speed_cps + m.max_speed_cps / m.max_accel_cps2;
    CHECK_NEAR(ticks * gains::kSamplePeriodS, expected, 0.003);
    // The reference is Q8 (1/256 count): a per-tick difference carries up to one LSB of it.
    CHECK(max_speed <= m.max_speed_cps * 1.001f + 1.0f / 256.0f / gains::kSamplePeriodS);
    CHECK_EQ(r.joint(0).target, start + 3000);
    r.step(1500);
    CHECK_NEAR(r.joint(0).position, start + 3000, 2.0);
    CHECK_EQ(r.joint(0).faults, 0);
}

TEST(adrc_follows_a_profile_without_the_ramp_lag) {
    // The law uses kd*(r_dot - z2): at cruise the position follows the reference within a few
    // counts instead of lagging kd/kp*v (160 counts at 1200 counts/s).
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    r.step(1000);
    const int32_t start = r.joint(0).position;
    int32_t t[kMaxJoints];
    only(t, 0, start + 4000);
    CHECK(r.board.moveTo(maskOf(0), t) == ErrorCode::Ok);
    float worst = 0.0f;
    r.stepUntil(
        [&] {
            const float e = fabsf(r.joint(0).reference - static_cast<float>(r.joint(0).position));
            if (e > worst) worst = e;
            return (r.joint(0).flags & kFlagMoving) == 0;
        },
        10000);
    const gains::AdrcGains &g = gains::kJoints[0].adrc;
    const float lag_without = g.kd / g.kp * gains::kJoints[0].motion.max_speed_cps;
    printf("profile tracking: worst |r - y| %.1f counts (ramp lag without r_dot: %.0f)\n", static_cast<double>(worst),
           static_cast<double>(lag_without));
    CHECK(worst < 0.25f * lag_without);
    CHECK_EQ(r.joint(0).faults, 0);
}

TEST(queue_plays_linear_segments_on_time) {
    Rig r;
    CHECK(r.homeAll(maskOf(3)));
    r.step(1000);
    const int32_t p0 = r.joint(3).position;
    const float ref0 = r.joint(3).reference;
    int32_t t[kMaxJoints];
    const uint32_t applied0 = r.status().queue_applied;
    for (int k = 1; k <= 10; ++k) {
        only(t, 3, p0 + 20 * k);
        CHECK(r.board.queuePush(maskOf(3), t, 50) == ErrorCode::Ok);
    }
    CHECK_EQ(r.status().queue_free, gains::kSetpointQueueDepth - 10);
    CHECK_EQ(r.status().queue_waiting, 10);
    // First segment: from ref0 to p0+20 in 50 ticks, linearly.
    r.step(25);
    CHECK_NEAR(r.joint(3).reference, ref0 + (p0 + 20 - ref0) * 0.5f, 1e-3);
    r.step(25);
    CHECK_NEAR(r.joint(3).reference, p0 + 20, 1e-4);
    CHECK(r.joint(3).flags & kFlagMoving);
    r.step(450);   // the remaining nine segments
    CHECK_NEAR(r.joint(3).reference, p0 + 200, 1e-4);
    CHECK_EQ(r.status().queue_applied - applied0, 10);
    r.step(1);
    CHECK_EQ(r.joint(3).flags & kFlagMoving, 0);   // ran dry: holds the last target
    CHECK_EQ(r.joint(3).target, p0 + 200);
    r.step(1000);
    CHECK_NEAR(r.joint(3).position, p0 + 200, 2.0);
    CHECK_EQ(r.joint(3).faults, 0);
}

TEST(queue_refuses_full_too_fast_and_zero_duration) {
    Rig r;
    CHECK(r.homeAll(maskOf(3)));
    const int32_t p0 = static_cast<int32_t>(r.joint(3).reference);   // segments start at the reference
    int32_t t[kMaxJoints];
    only(t, 3, p0 + 2000);
    CHECK(r.board.queuePush(maskOf(3), t, 100) == ErrorCode::BadValue);   // 20000 cps > limit
    only(t, 3, p0 + 1);
    CHECK(r.board.queuePush(maskOf(3), t, 0) == ErrorCode::BadValue);
    only(t, 3, gains::kJoints[3].soft_max + 5);
    CHECK(r.board.queuePush(maskOf(3), t, 60000) == ErrorCode::OutOfRange);
    for (int k = 0; k < gains::kSetpointQueueDepth; ++k) {
        only(t, 3, p0 + k);
        CHECK(r.board.queuePush(maskOf(3), t, 100) == ErrorCode::Ok);
    }
    only(t, 3, p0);
    CHECK(r.board.queuePush(maskOf(3), t, 100) == ErrorCode::QueueFull);
    CHECK(r.board.moveTo(maskOf(3), t) == ErrorCode::Busy);   // streaming joint
    CHECK(r.board.queueClear() == ErrorCode::Ok);
    CHECK_EQ(r.status().queue_free, gains::kSetpointQueueDepth);
    CHECK_EQ(r.status().queue_waiting, 0);
}

TEST(queue_refuses_segments_beyond_the_acceleration_limit) {
    // A streamed segment's speed may differ from the previous one's (0 when the joint is not
    // streaming) by max_accel times the time between the two segments' midpoints, plus one
    // count per segment of whole-count rounding (a stopped joint's previous segment counts
    // as one of the same duration).
    Rig r;
    CHECK(r.homeAll(maskOf(3)));
    r.step(1000);
    const float a = gains::kJoints[3].motion.max_accel_cps2;
    const float dt = 0.02f;   // 20 ms segments
    const int32_t p0 = static_cast<int32_t>(r.joint(3).reference);
    int32_t t[kMaxJoints];
    // From rest: |v| <= a * dt/2 + 2/dt.
    const int32_t first = static_cast<int32_t>((a * 0.5f * dt + 2.0f / dt) * dt + 1e-3f);
    only(t, 3, p0 + first + 1);
    CHECK(r.board.queuePush(maskOf(3), t, 20) == ErrorCode::BadValue);
    only(t, 3, p0 + first);
    CHECK(r.board.queuePush(maskOf(3), t, 20) == ErrorCode::Ok);
    // Then: |v - v_prev| <= a * dt + 2/dt, in counts per segment: a dt^2 + 2.
    const int32_t more = static_cast<int32_t>(a * dt * dt + 1e-3f) + 2;
    only(t, 3, p0 + first + first + more + 1);
    CHECK(r.board.queuePush(maskOf(3), t, 20) == ErrorCode::BadValue);
    only(t, 3, p0 + first + first + more);
    CHECK(r.board.queuePush(maskOf(3), t, 20) == ErrorCode::Ok);
    // Stopping dead from that speed is a speed change of first + more counts per segment.
    const int32_t here = p0 + 2 * first + more;
    only(t, 3, here);
    CHECK(first + more > more);
    CHECK(r.board.queuePush(maskOf(3), t, 20) == ErrorCode::BadValue);
    // A longer segment spreads the same change over more time: accepted.
    CHECK(r.board.queuePush(maskOf(3), t, 200) == ErrorCode::Ok);
    CHECK(r.board.queueClear() == ErrorCode::Ok);
    CHECK_EQ(r.joint(3).faults, 0);
}

TEST(stop_decelerates_and_holds) {
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    int32_t t[kMaxJoints];
    only(t, 0, 14000);
    CHECK(r.board.moveTo(maskOf(0), t) == ErrorCode::Ok);
    r.step(1000);
    CHECK(r.board.stop() == ErrorCode::Ok);
    const int n = r.stepUntil([&] { return (r.joint(0).flags & kFlagMoving) == 0; }, 1000);
    CHECK(n > 0 && n <= 61);
    CHECK(r.joint(0).target < 14000);
}

TEST(controller_switches_are_bumpless) {
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    r.plant[0].load = -2000.0;   // a constant disturbance the drive must hold against
    r.step(2000);
    // The dead band limit-cycles the drive through 0: switch at a tick where it holds the load.
    r.stepUntil([&] { return fabsf(r.board.appliedDrive(0)) > 0.02f; }, 500);
    const float u_adrc = r.board.appliedDrive(0);
    CHECK(fabsf(u_adrc) > 0.02f);   // holding the load needs drive
    CHECK(r.board.setController(0, ControllerKind::Pd) == ErrorCode::Ok);
    r.step();
    CHECK(r.joint(0).controller == ControllerKind::Pd);
    CHECK(fabsf(r.board.appliedDrive(0)) < 0.2f);   // no derivative kick
    r.step(2000);
    CHECK(r.board.setController(0, ControllerKind::Adrc) == ErrorCode::Ok);
    const float u_pd = r.board.appliedDrive(0);
    const JointStatus before = r.joint(0);
    // z3 starts at -b0*u_last, so the load stays compensated, and the shaped reference starts
    // at the measurement: the joint closes PD's residual error without moving off the other
    // way by more than a couple of counts.
    const float pd_error = before.reference - static_cast<float>(before.position);
    for (int i = 0; i < 200; ++i) {
        r.step();
        const float moved = static_cast<float>(r.joint(0).position - before.position);
        CHECK(pd_error >= 0.0f ? (moved >= -2.0f && moved <= pd_error + 2.0f)
                               : (moved <= 2.0f && moved >= pd_error - 2.0f));
    }
    (void)u_pd;
}

TEST(stopping_a_stream_near_the_soft_limit_does_not_cross_it) {
    Rig r;
    CHECK(r.homeAll(maskOf(5)));   // gripper: soft limits 0..1500
    r.step(1500);
    const gains::JointConfig &c = gains::kJoints[5];
    int32_t t[kMaxJoints];
    // Stream towards soft_max at the speed limit, then stop 10 counts before the end.
    const int32_t start = static_cast<int32_t>(r.joint(5).reference);
    const int32_t end = c.soft_max;
    const uint16_t ms = static_cast<uint16_t>((end - start) * 1000 / c.motion.max_speed_cps + 1);
    only(t, 5, end);
    CHECK(r.board.queuePush(maskOf(5), t, ms) == ErrorCode::Ok);
    r.stepUntil([&] { return r.joint(5).reference > end - 10; }, 10000);
    CHECK(r.board.queueClear() == ErrorCode::Ok);
    float max_ref = 0.0f;
    for (int i = 0; i < 500; ++i) {
        r.step();
        if (r.joint(5).reference > max_ref) max_ref = r.joint(5).reference;
    }
    CHECK(max_ref <= static_cast<float>(c.soft_max));
    CHECK_NEAR(r.joint(5).reference, c.soft_max, 10.0);
}

TEST_MAIN("board_motion")
