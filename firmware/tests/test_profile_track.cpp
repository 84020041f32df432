// ProfileTrack: advance(n) leaves exactly the state n step() calls leave (bit for bit, every
// segment boundary and the end of the plan included), and the fast-forward the board does
// after planning outside the interrupt-masked section stays within its stated bound:
// a plan made from the snapshot (ref, vel) at tick k and advanced by e ticks differs from the
// motion the tick kept playing meanwhile by at most max_accel * ((e + 1) * T)^2 counts at the
// first tick it plays (both left the same state with |accel| <= max_accel).
#include <math.h>

#include "lspb.h"
#include "profile_track.h"
#include "tiny_test.h"

using edarm::LspbProfile;
using edarm::ProfileTrack;

namespace {
const float T = 0.001f;
const int32_t kRate = 1000;

struct Out {
    int32_t ref, vel, acc;
    bool done;
};
Out stepOnce(ProfileTrack &t) {
    Out o;
    o.done = t.step(o.ref, o.vel, o.acc);
    return o;
}
bool same(const Out &a, const Out &b) { return a.ref == b.ref && a.vel == b.vel && a.acc == b.acc && a.done == b.done; }

// Plans of every shape: rest to rest (trapezoid, triangle), from motion (same direction,
// reversal), a stop, a zero-length move.
void makePlans(LspbProfile plans[6]) {
    plans[0].plan(1000.0f, 0.0f, 7000.0f, 1200.0f, 20000.0f);
    plans[1].plan(1000.0f, 0.0f, 1030.0f, 190.0f, 3000.0f);
    plans[2].plan(2000.0f, 150.0f, 2600.0f, 190.0f, 3000.0f);
    plans[3].plan(2000.0f, 150.0f, 1500.0f, 170.0f, 2800.0f);
    plans[4].planStop(5000.0f, -900.0f, 10000.0f);
    plans[5].plan(321.0f, 0.0f, 321.0f, 800.0f, 10000.0f);
}
}   // namespace

TEST(advance_equals_stepping_bit_for_bit) {
    LspbProfile plans[6];
    makePlans(plans);
    for (int p = 0; p < 6; ++p) {
        const int span = static_cast<int>(plans[p].duration() / T) + 4;
        for (int start = 0; start < span; start += 37) {
            for (int n = 0; n <= 25; n += (n < 5 ? 1 : 7)) {
                ProfileTrack stepped, advanced;
                stepped.load(plans[p], T, kRate);
                advanced.load(plans[p], T, kRate);
                for (int k = 0; k < start; ++k) {
                    stepOnce(stepped);
                    stepOnce(advanced);
                }
                for (int k = 0; k < n; ++k) stepOnce(stepped);
                advanced.advance(static_cast<uint32_t>(n));
                for (int k = 0; k < 40; ++k) CHECK(same(stepOnce(stepped), stepOnce(advanced)));
            }
        }
    }
}

TEST(fast_forward_after_a_replan_stays_within_max_accel_e_squared) {
    // The old motion: a long move (joint at cruise, accelerating or braking at tick k).
    struct Case {
        float p0, target, vmax, amax, new_target;
    };
    const Case cases[] = {
        {1000.0f, 7000.0f, 1200.0f, 20000.0f, 9000.0f},   // retarget further, same direction
        {1000.0f, 7000.0f, 1200.0f, 20000.0f, 1200.0f},   // reversal
        {2000.0f, 2600.0f, 190.0f, 3000.0f, 2100.0f},
        {2000.0f, 1500.0f, 170.0f, 2800.0f, 1490.0f},
    };
    int checked = 0;
    double worst_ratio = 0.0;
    for (const Case &c : cases) {
        LspbProfile old_plan;
        old_plan.plan(c.p0, 0.0f, c.target, c.vmax, c.amax);
        const int span = static_cast<int>(old_plan.duration() / T);
        for (int k = 1; k < span; k += 23) {
            ProfileTrack old_track;
            old_track.load(old_plan, T, kRate);
            Out at_k = {0, 0, 0, false};
            for (int i = 0; i < k; ++i) at_k = stepOnce(old_track);
            // What the board plans from: the snapshot's Q8 reference and velocity.
            LspbProfile new_plan;
            new_plan.plan(edarm::fx::toFloat(at_k.ref, 8), edarm::fx::toFloat(at_k.vel, 8), c.new_target, c.vmax,
                          c.amax);
            for (uint32_t e = 1; e <= 12; ++e) {
                ProfileTrack played = old_track, fresh;
                fresh.load(new_plan, T, kRate);
                for (uint32_t i = 0; i < e; ++i) stepOnce(played);   // the ticks that ran meanwhile
                fresh.advance(e);
                const Out a = stepOnce(played), b = stepOnce(fresh);
                const double ee = (e + 1) * static_cast<double>(T);
                const double bound = c.amax * ee * ee + 0.02;   // + Q8 and float-sampling rounding
                const double diff = fabs((a.ref - b.ref) / 256.0);
                CHECK(diff <= bound);
                const double dv = fabs((a.vel - b.vel) / 256.0);
                CHECK(dv <= 2.0 * c.amax * ee + 1.0);
                if (diff / bound > worst_ratio) worst_ratio = diff / bound;
                ++checked;
            }
        }
    }
    CHECK(checked > 500);
    CHECK(worst_ratio > 0.05);   // the bound is tight enough to mean something
}

TEST_MAIN("profile_track")
