// LSPB profile: limits respected sample by sample, exact arrival, time-optimal duration
// for rest-to-rest, retargeting while moving (same direction, reversal), stop.
#include "lspb.h"
#include "tiny_test.h"

using edarm::LspbProfile;

namespace {
const float T = 0.001f;

struct Trace {
    double max_v, max_a, final_p, duration;
    bool monotonic;   // position consistent with the velocity (and no backing up while v points ahead)
};

// Samples the profile every tick (float time k*T: ~0.05 % jitter in the sampled
// acceleration after 6 s, hence the 0.1 % tolerance). Acceleration from the sampled velocity (the second
// difference of float positions near 7000 counts is dominated by float resolution,
// ~5e-4 counts); positions must integrate that velocity (trapezoid rule, 2 counts/s slack).
Trace run(const LspbProfile &p, float v0) {
    Trace tr = {0, 0, 0, p.duration(), true};
    float prev_p, prev_v;
    p.sample(0.0f, prev_p, prev_v);
    (void)v0;
    const int ticks = static_cast<int>(p.duration() / T) + 3;
    const double dir = p.finalPosition() >= prev_p ? 1.0 : -1.0;
    for (int k = 1; k <= ticks; ++k) {
        float pos, vel;
        p.sample(k * T, pos, vel);
        if (fabs(vel) > tr.max_v) tr.max_v = fabs(vel);
        const double acc = fabs(vel - prev_v) / T;
        if (acc > tr.max_a) tr.max_a = acc;
        const bool last = k * T >= p.duration();
        if (!last && fabs((pos - prev_p) / T - 0.5 * (vel + prev_v)) > 2.0 + 0.5 * acc * T) tr.monotonic = false;
        if ((pos - prev_p) * dir < -1e-3 && !last) tr.monotonic = tr.monotonic && (vel * dir < 0.0);
        prev_p = pos;
        prev_v = vel;
    }
    tr.final_p = prev_p;
    return tr;
}
}   // namespace

TEST(rest_to_rest_trapezoid) {
    LspbProfile p;
    p.plan(100.0f, 0.0f, 7100.0f, 1200.0f, 20000.0f);
    const Trace tr = run(p, 0.0f);
    CHECK_EQ(tr.final_p, 7100.0);
    CHECK(tr.max_v <= 1200.0 * 1.0001);
    CHECK(tr.max_a <= 20000.0 * 1.001);   // finite differences of float samples
    CHECK(tr.monotonic);
    // Time-optimal with a speed cap: d/vmax + vmax/amax.
    CHECK_NEAR(p.duration(), 7000.0 / 1200.0 + 1200.0 / 20000.0, 1e-3);
    CHECK_EQ(p.segmentCount(), 3);
}

TEST(rest_to_rest_triangle) {
    LspbProfile p;
    p.plan(0.0f, 0.0f, -50.0f, 1200.0f, 20000.0f);
    const Trace tr = run(p, 0.0f);
    CHECK_EQ(tr.final_p, -50.0);
    CHECK(tr.max_v < 1200.0);
    CHECK_NEAR(p.duration(), 2.0 * sqrt(50.0 / 20000.0), 1e-4);   // bang-bang 2*sqrt(d/a)
}

TEST(zero_length_move_is_immediate) {
    LspbProfile p;
    p.plan(42.0f, 0.0f, 42.0f, 1200.0f, 20000.0f);
    CHECK_EQ(p.duration(), 0.0);
    float pos, vel;
    p.sample(0.0f, pos, vel);
    CHECK_EQ(pos, 42.0);
    CHECK_EQ(vel, 0.0);
}

TEST(retarget_while_moving_same_direction) {
    LspbProfile a;
    a.plan(0.0f, 0.0f, 5000.0f, 1200.0f, 20000.0f);
    float p0, v0;
    a.sample(1.0f, p0, v0);   // cruising at 1200
    CHECK_NEAR(v0, 1200.0, 1e-3);
    LspbProfile b;
    b.plan(p0, v0, 3000.0f, 1200.0f, 20000.0f);
    float p1, v1;
    b.sample(0.0f, p1, v1);
    CHECK_NEAR(p1, p0, 1e-3);   // continuous position ...
    CHECK_NEAR(v1, v0, 1e-3);   // ... and velocity
    const Trace tr = run(b, v0);
    CHECK_EQ(tr.final_p, 3000.0);
    CHECK(tr.max_v <= 1200.0 * 1.0001);
    CHECK(tr.max_a <= 20000.0 * 1.001);
}

TEST(retarget_behind_reverses_smoothly) {
    LspbProfile a;
    a.plan(0.0f, 0.0f, 5000.0f, 1200.0f, 20000.0f);
    float p0, v0;
    a.sample(1.0f, p0, v0);
    LspbProfile b;
    b.plan(p0, v0, p0 + 10.0f, 1200.0f, 20000.0f);   // closer than the braking distance (36)
    CHECK_EQ(b.segmentCount() >= 2, true);
    const Trace tr = run(b, v0);
    CHECK_NEAR(tr.final_p, p0 + 10.0f, 1e-3);
    CHECK(tr.max_a <= 20000.0 * 1.001);
    LspbProfile c;
    c.plan(p0, v0, 0.0f, 1200.0f, 20000.0f);   // behind: stop, then come back
    const Trace tc = run(c, v0);
    CHECK_EQ(tc.final_p, 0.0);
    CHECK(tc.max_a <= 20000.0 * 1.001);
    CHECK(tc.max_v <= 1200.0 * 1.0001);
}

TEST(stop_decelerates_at_max_accel) {
    LspbProfile p;
    p.planStop(1000.0f, -1200.0f, 20000.0f);
    CHECK_NEAR(p.duration(), 0.06, 1e-6);
    CHECK_NEAR(p.finalPosition(), 1000.0 - 1200.0 * 1200.0 / 40000.0, 1e-3);
    const Trace tr = run(p, -1200.0f);
    CHECK(tr.max_a <= 20000.0 * 1.001);
}

TEST(speed_above_limit_is_brought_down) {
    LspbProfile p;
    p.plan(0.0f, 2000.0f, 4000.0f, 1200.0f, 20000.0f);
    const Trace tr = run(p, 2000.0f);
    CHECK_EQ(tr.final_p, 4000.0);
    float pos, vel;
    p.sample(0.5f, pos, vel);
    CHECK_NEAR(vel, 1200.0, 1e-2);
}

TEST_MAIN("lspb")
