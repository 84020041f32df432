// The split planning's concurrency paths: on the Due a command plans with interrupts enabled,
// so control ticks may run between its snapshot and its publishing. The host build's plan
// hook (Board::setPlanHook, EDARM_PLAN_HOOKS) runs real control ticks at exactly that point:
// a fault or the e-stop latched while a move or a stop is planned, a moving joint whose new
// plan is fast-forwarded by the ticks that ran, the queue re-validating when the stream
// drained meanwhile, and its busy fallback when the state keeps changing.
#include <math.h>

#include "board_rig.h"
#include "tiny_test.h"

using namespace edarm;
using rig::maskOf;
using rig::Rig;

namespace {

// What the hook does at the plan point: `ticks` control ticks (the interrupt only: no link
// work), optionally after `before` changes an input or the state.
struct Interleave {
    Rig *r;
    PlanPoint at;
    int ticks;
    int calls;   // times the hook fired at `at`
    void (*before)(Interleave &);
    int32_t value;   // for `before`
    static void fire(void *context, PlanPoint point) {
        Interleave &il = *static_cast<Interleave *>(context);
        if (point != il.at) return;
        ++il.calls;
        if (il.before) il.before(il);
        for (int k = 0; k < il.ticks; ++k) {
            il.r->sense();
            il.r->board.controlTick(il.r->in, il.r->out);
            il.r->integrate();
        }
        il.r->in.encoder_illegal[1] = 0;
    }
};

Interleave interleave(Rig &r, PlanPoint at, int ticks, void (*before)(Interleave &) = 0) {
    Interleave il = {&r, at, ticks, 0, before, 0};
    return il;
}

void encoderGlitchOnJoint1(Interleave &il) { il.r->in.encoder_illegal[1] = 1; }   // ENCODER at once
void pressEstop(Interleave &il) { il.r->in.estop_input = true; }

void set(int32_t t[kMaxJoints], int32_t a, int32_t b) {
    for (int i = 0; i < kMaxJoints; ++i) t[i] = 0;
    t[0] = a;
    t[1] = b;
}

bool moving(Rig &r, int j) { return (r.joint(j).flags & kFlagMoving) != 0; }

}   // namespace

TEST(move_is_refused_whole_when_a_fault_latches_while_it_plans) {
    Rig r;
    CHECK(r.homeAll(maskOf(0) | maskOf(1)));
    r.step(500);
    const int32_t target0 = r.joint(0).target;
    Interleave il = interleave(r, PlanPoint::Move, 1, encoderGlitchOnJoint1);
    r.board.setPlanHook(&Interleave::fire, &il);
    int32_t t[kMaxJoints];
    set(t, r.joint(0).position + 2000, r.joint(1).position + 300);
    CHECK(r.board.moveTo(maskOf(0) | maskOf(1), t) == ErrorCode::Faulted);
    CHECK_EQ(il.calls, 1);
    CHECK_EQ(r.board.refusedJoint(), 1);
    CHECK(r.joint(1).faults & kFaultEncoder);
    // Nothing of the move was published: joint 0 holds where it was.
    CHECK(!moving(r, 0));
    CHECK_EQ(r.joint(0).target, target0);
    r.board.setPlanHook(0, 0);
    r.step(300);
    CHECK(!moving(r, 0));
    CHECK_EQ(r.joint(0).target, target0);
}

TEST(move_is_refused_when_the_estop_latches_while_it_plans) {
    Rig r;
    CHECK(r.homeAll(maskOf(0) | maskOf(1)));
    r.step(500);
    Interleave il = interleave(r, PlanPoint::Move, gains::kInputDebounceSamples + 1, pressEstop);
    r.board.setPlanHook(&Interleave::fire, &il);
    int32_t t[kMaxJoints];
    set(t, r.joint(0).position + 2000, r.joint(1).position + 300);
    CHECK(r.board.moveTo(maskOf(0) | maskOf(1), t) == ErrorCode::EStop);
    CHECK(r.board.estopLatched());
    CHECK(!moving(r, 0) && !moving(r, 1));
    CHECK(r.out.bridge[0].mode() == BridgeMode::Brake);
}

TEST(a_moving_joint_replanned_after_ticks_ran_has_no_reference_jump) {
    // The new plan is fast-forwarded by the e ticks that ran while it was planned: at the first
    // tick it plays, the reference moved by at most one tick at speed plus
    // max_accel*((e+1)*T)^2 (board.cpp, "planning outside the mask").
    const int lags[3] = {1, 3, 20};
    for (int n = 0; n < 3; ++n) {
        const int e = lags[n];
        Rig r;
        CHECK(r.homeAll(maskOf(0)));
        r.step(500);
        int32_t t[kMaxJoints];
        set(t, r.joint(0).position + 4000, 0);
        CHECK(r.board.moveTo(maskOf(0), t) == ErrorCode::Ok);
        r.step(150);   // accelerating / cruising
        Interleave il = interleave(r, PlanPoint::Move, e);
        r.board.setPlanHook(&Interleave::fire, &il);
        set(t, r.joint(0).position - 1000, 0);   // reverse: the new plan brakes first
        CHECK(r.board.moveTo(maskOf(0), t) == ErrorCode::Ok);
        CHECK_EQ(il.calls, 1);
        r.board.setPlanHook(0, 0);
        const float before = r.board.reference(0);   // where the old motion left it after the e ticks
        r.step();
        const float after = r.board.reference(0);
        const double T = gains::kSamplePeriodS;
        const double vmax = gains::kJoints[0].motion.max_speed_cps, amax = gains::kJoints[0].motion.max_accel_cps2;
        CHECK(fabs(after - before) <= vmax * T + amax * pow((e + 1) * T, 2) + 1e-3);
        CHECK(moving(r, 0));
        r.step(6000);
        CHECK(!moving(r, 0));
        CHECK_EQ(r.joint(0).target, t[0]);
        CHECK_EQ(r.joint(0).faults, 0);
    }
}

TEST(queue_revalidates_when_the_stream_drains_while_it_prepares) {
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    r.step(500);
    const int32_t p0 = r.joint(0).position;
    int32_t t[kMaxJoints];
    set(t, p0 + 4, 0);
    CHECK(r.board.queuePush(maskOf(0), t, 20) == ErrorCode::Ok);
    r.step(18);   // two ticks of the segment left
    // The next segment is prepared as a continuation of the stream; five ticks run meanwhile,
    // the stream drains, so the board prepares it again, from where the joint now holds.
    Interleave il = interleave(r, PlanPoint::Queue, 5);
    r.board.setPlanHook(&Interleave::fire, &il);
    set(t, p0 + 8, 0);
    CHECK(r.board.queuePush(maskOf(0), t, 20) == ErrorCode::Ok);
    CHECK_EQ(il.calls, 2);   // prepared twice: the first one was stale
    r.board.setPlanHook(0, 0);
    CHECK(moving(r, 0));   // queued: the joint plays the new segment
    r.step(40);
    CHECK(!moving(r, 0));
    CHECK_NEAR(r.board.reference(0), p0 + 8, 1e-3);
    CHECK_EQ(r.joint(0).faults, 0);
}

TEST(queue_is_refused_busy_when_the_state_keeps_changing) {
    // The tick changes what the preparation depended on at most twice (board.cpp); a third
    // change makes the board refuse `busy` rather than loop. The hook stands in for such
    // changes: a raw step moves the joint's reference before every re-validation.
    Rig r;
    CHECK(r.homeAll(maskOf(0)));
    r.step(500);
    const int32_t p0 = r.joint(0).position;
    struct Nudge {
        static void step(Interleave &x) {
            int32_t t[kMaxJoints];
            set(t, x.value, 0);
            x.value += 1;
            x.r->board.stepTo(maskOf(0), t);
        }
    };
    Interleave il = interleave(r, PlanPoint::Queue, 1, &Nudge::step);
    il.value = p0 + 1;
    r.board.setPlanHook(&Interleave::fire, &il);
    int32_t t[kMaxJoints];
    set(t, p0 + 4, 0);
    const uint32_t applied = r.status().queue_applied;
    CHECK(r.board.queuePush(maskOf(0), t, 20) == ErrorCode::Busy);
    CHECK_EQ(il.calls, 3);
    r.board.setPlanHook(0, 0);
    CHECK_EQ(r.status().queue_waiting, 0);   // nothing queued
    r.step(50);
    CHECK_EQ(r.status().queue_applied, applied);
    CHECK_NEAR(r.board.reference(0), p0 + 3, 1e-3);   // the last raw step, not the refused segment
}

TEST(stop_leaves_a_joint_that_faulted_while_stops_were_planned_held) {
    Rig r;
    CHECK(r.homeAll(maskOf(0) | maskOf(1)));
    r.step(500);
    int32_t t[kMaxJoints];
    set(t, r.joint(0).position + 3000, r.joint(1).position + 400);
    CHECK(r.board.moveTo(maskOf(0) | maskOf(1), t) == ErrorCode::Ok);
    r.step(100);
    Interleave il = interleave(r, PlanPoint::Stop, 1, encoderGlitchOnJoint1);
    r.board.setPlanHook(&Interleave::fire, &il);
    CHECK(r.board.stop() == ErrorCode::Ok);
    CHECK(il.calls >= 1);
    r.board.setPlanHook(0, 0);
    CHECK(r.joint(1).faults & kFaultEncoder);
    CHECK(!moving(r, 1));   // held by the fault, not given the stop planned before it
    CHECK(moving(r, 0));    // decelerating on its planned stop
    r.step(2000);
    CHECK(!moving(r, 0));
    CHECK_EQ(r.joint(0).faults, 0);
}

int main() { return tiny::run_all("board_concurrency"); }
