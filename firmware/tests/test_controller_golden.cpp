// Golden controller run: replays tests/golden/controller_run.csv (written by the Python
// reference, tools/codegen/edarm_codegen/golden.py) through the firmware's JointController
// with the exact coefficients of controller_run_gains.txt, open loop (y given), and checks
// every tick against the float32 tolerance of docs/design.md (golden run). Also unit checks of the law's edges.
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "controller.h"
#include "generated/edarm_gains.h"
#include "tiny_test.h"

using namespace edarm;

namespace {

const char *goldenDir() {
    const char *d = getenv("EDARM_GOLDEN_DIR");
    return d ? d : "tests/golden";
}

struct GoldenJoint {
    bool used;
    gains::AdrcGains adrc;
    gains::PdGains pd;
};

bool loadGains(GoldenJoint joints[kMaxJoints]) {
    char path[512];
    snprintf(path, sizeof path, "%s/controller_run_gains.txt", goldenDir());
    FILE *f = fopen(path, "r");
    if (!f) {
        printf("cannot open %s\n", path);
        return false;
    }
    char line[2048];
    int loaded = 0;
    while (fgets(line, sizeof line, f)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        double v[34];
        int n = 0;
        char *p = line;
        while (n < 34) {
            char *end;
            v[n] = strtod(p, &end);
            if (end == p) break;
            ++n;
            p = end;
        }
        if (n != 34) {
            printf("bad gains line (%d fields): %s\n", n, line);
            fclose(f);
            return false;
        }
        const int j = static_cast<int>(v[0]);
        if (j < 0 || j >= kMaxJoints) continue;
        GoldenJoint &g = joints[j];
        g.used = true;
        g.adrc.method = static_cast<uint8_t>(v[1]);
        g.adrc.kp = static_cast<float>(v[2]);
        g.adrc.kd = static_cast<float>(v[3]);
        g.adrc.b0 = static_cast<float>(v[4]);
        g.adrc.inv_b0 = static_cast<float>(v[5]);
        g.adrc.hold_band_counts = static_cast<float>(v[6]);
        g.adrc.hold_release_counts = static_cast<float>(v[7]);
        g.adrc.hold_settle_ticks = static_cast<uint16_t>(v[8]);
        g.adrc.hold_friction_drive = static_cast<float>(v[9]);
        g.adrc.td_accel = static_cast<float>(v[10]);
        if (fabs(v[11] - static_cast<double>(gains::kSamplePeriodS)) > 1e-9) {
            printf("golden run sampled at %g s, the firmware at %g s\n", v[11],
                   static_cast<double>(gains::kSamplePeriodS));
            fclose(f);
            return false;
        }
        g.adrc.drive_limit = static_cast<float>(v[12]);
        g.pd.kp = static_cast<float>(v[13]);
        g.pd.kd_discrete = static_cast<float>(v[14]);
        g.pd.td = 0.0f;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) g.adrc.eso.phi[r][c] = static_cast<float>(v[15 + 3 * r + c]);
        for (int i = 0; i < 3; ++i) {
            g.adrc.eso.gamma_u[i] = static_cast<float>(v[24 + i]);
            g.adrc.eso.gamma_y[i] = static_cast<float>(v[27 + i]);
            g.adrc.eso.lc[i] = static_cast<float>(v[30 + i]);
        }
        g.adrc.td_speed = static_cast<float>(v[33]);
        ++loaded;
    }
    fclose(f);
    return loaded > 0;
}

}   // namespace

TEST(golden_run_matches_python_reference) {
    GoldenJoint joints[kMaxJoints];
    memset(joints, 0, sizeof joints);
    CHECK(loadGains(joints));
    JointController ctl[kMaxJoints];
    for (int j = 0; j < kMaxJoints; ++j)
        if (joints[j].used) ctl[j].configure(joints[j].adrc, joints[j].pd);

    char path[512];
    snprintf(path, sizeof path, "%s/controller_run.csv", goldenDir());
    FILE *f = fopen(path, "r");
    CHECK(f != 0);
    if (!f) return;
    char line[512];
    CHECK(fgets(line, sizeof line, f) != 0);
    CHECK(strncmp(line, "k,joint,event,r,y,u_applied,z1,z2,z3", 36) == 0);
    long rows = 0, bad = 0, adrc_rows = 0, saturated = 0, holding = 0, engages = 0, feed_forward = 0;
    bool was_holding[kMaxJoints] = {false};
    long per_joint[kMaxJoints] = {0};
    int methods_seen = 0;
    int events[5] = {0};   // adrc pd off reset none
    double worst_u = 0.0;
    while (fgets(line, sizeof line, f)) {
        long k;
        int j;
        char event[16];
        double r, y, u_ref, z1, z2, z3, r_dot, r_ddot;
        if (sscanf(line, "%ld,%d,%15[^,],%lf,%lf,%lf,%lf,%lf,%lf,%lf,%lf", &k, &j, event, &r, &y, &u_ref, &z1, &z2, &z3,
                   &r_dot, &r_ddot) != 11 ||
            j < 0 || j >= kMaxJoints || !joints[j].used) {
            ++bad;
            continue;
        }
        JointController &c = ctl[j];
        const float rf = static_cast<float>(r), yf = static_cast<float>(y);
        if (!strcmp(event, "adrc")) {
            c.select(ControllerKind::Adrc, rf, yf);
            ++events[0];
        } else if (!strcmp(event, "pd")) {
            c.select(ControllerKind::Pd, rf, yf);
            ++events[1];
        } else if (!strcmp(event, "off")) {
            c.select(ControllerKind::Off, rf, yf);
            ++events[2];
        } else if (!strcmp(event, "reset")) {
            c.resetObserver(yf);
            ++events[3];
        } else if (!strcmp(event, "none")) {
            ++events[4];
        } else {
            ++bad;
            continue;
        }
        const float u = c.compute(rf, yf, static_cast<float>(r_dot), static_cast<float>(r_ddot));
        if (r_ddot != 0.0) ++feed_forward;
        const double du = fabs(u - u_ref);
        if (du > worst_u) worst_u = du;
        if (!(du <= 1e-4 + 1e-4 * fabs(u_ref))) {
            if (bad < 10) printf("k=%ld joint %d: u %.9g vs reference %.9g\n", k, j, u, u_ref);
            ++bad;
        }
        if (c.kind() == ControllerKind::Adrc) {
            ++adrc_rows;
            methods_seen |= 1 << joints[j].adrc.method;
            const double ref[3] = {z1, z2, z3};
            const double scale[3] = {joints[j].adrc.kp, joints[j].adrc.kd, 1.0};
            for (int i = 0; i < 3; ++i) {
                const double tol = 1e-4 * fabs(ref[i]) + joints[j].adrc.b0 * 1e-4 / scale[i];
                if (!(fabs(c.estimate()[i] - ref[i]) <= tol)) {
                    if (bad < 10)
                        printf("k=%ld joint %d: z%d %.9g vs reference %.9g\n", k, j, i + 1, c.estimate()[i], ref[i]);
                    ++bad;
                }
            }
            if (c.saturated()) ++saturated;
            if (c.holding()) {
                ++holding;
                if (!was_holding[j]) ++engages;
            }
            was_holding[j] = c.holding();
        }
        c.commit(u, yf);
        ++rows;
        ++per_joint[j];
    }
    fclose(f);
    printf("golden: %ld rows, %ld ADRC, %ld saturated, %ld holding (%ld latches), %ld with r_ddot, worst |du| %.3g, "
           "events adrc=%d pd=%d off=%d reset=%d\n",
           rows, adrc_rows, saturated, holding, engages, feed_forward, worst_u, events[0], events[1], events[2],
           events[3]);
    CHECK_EQ(bad, 0);
    // The run must exercise every step of the control law (else this test proves little).
    CHECK(saturated > 0);
    CHECK(holding > 100 && engages >= 3);
    CHECK(feed_forward > 100);
    CHECK(events[0] >= 2 && events[1] >= 1 && events[2] >= 1 && events[3] >= 1);
    CHECK(methods_seen == 3);   // Tustin and ZOH-current
    for (int j = 0; j < kMaxJoints; ++j)
        if (joints[j].used) CHECK(per_joint[j] >= 5000);
}

// The offset form of the observer update relies on phi*e1 + gamma_y = e1 (constant
// positions tracked exactly); check it for every joint of the generated header.
TEST(generated_coefficients_satisfy_offset_form) {
    for (int j = 0; j < gains::kJointCount; ++j) {
        const gains::EsoCoefficients &e = gains::kJoints[j].adrc.eso;
        for (int i = 0; i < 3; ++i) {
            const double lhs = static_cast<double>(e.phi[i][0]) + e.gamma_y[i];
            const double want = i == 0 ? 1.0 : 0.0;
            CHECK_NEAR(lhs, want, 1e-6 * (1.0 + fabs(e.gamma_y[i])));
        }
    }
}

namespace {
gains::AdrcGains testGains() { return gains::kJoints[0].adrc; }
}   // namespace

TEST(bumpless_enable_starts_from_measurement_and_last_drive) {
    static const gains::AdrcGains g = testGains();
    static const gains::PdGains pd = gains::kJoints[0].pd;
    JointController c;
    c.configure(g, pd);
    c.select(ControllerKind::Pd, 1000.0f, 960.0f);
    const float u_pd = c.compute(1000.0f, 960.0f);
    CHECK_NEAR(u_pd, pd.kp * 40.0f, 1e-6);   // no derivative kick on entry
    c.commit(u_pd, 960.0f);
    c.select(ControllerKind::Adrc, 1000.0f, 998.0f);
    const float u = c.compute(1000.0f, 998.0f);
    CHECK_NEAR(c.estimate()[0], 998.0, 1e-3);
    CHECK_NEAR(c.estimate()[1], 0.0, 1e-6);
    CHECK_NEAR(c.estimate()[2], -g.b0 * u_pd, 1e-3);
    // The shaped reference starts at the measurement, at rest, accelerating at td_accel
    // towards r: u = (kp*0 + kd*0 + td_accel + b0*u_pd)/b0, unsaturated here
    CHECK(u < g.drive_limit);
    CHECK_NEAR(u, g.td_accel * g.inv_b0 + u_pd, 1e-5);
}

// The hold latch keeps the load compensation: it holds with the load estimate (here 0.3 drive,
// what the joint was held with), never 0 like a dead band, plus PD on the error and speed.
TEST(hold_latch_holds_the_load_estimate_and_releases_on_change) {
    static const gains::AdrcGains g = testGains();
    static const gains::PdGains pd = gains::kJoints[0].pd;
    JointController c;
    c.configure(g, pd);
    // A load the joint is held against with 0.3 drive (bumpless entry: z3 = -b0*0.3, L = 0.3).
    c.select(ControllerKind::Pd, 100.0f, 100.0f);
    c.commit(0.3f, 100.0f);
    c.select(ControllerKind::Adrc, 100.0f, 100.0f);
    const float u0 = c.compute(100.0f, 100.0f);
    CHECK(c.holding());   // the count is on the reference: latched at once
    CHECK_NEAR(c.holdDrive(), 0.3, 1e-6);
    CHECK_NEAR(u0, 0.3, 1e-6);   // no error, no speed
    c.commit(u0, 100.0f);
    // Resting on the reference: stays latched, u = hold + (kp*(r - y) - kd*z2)/b0.
    for (int k = 0; k < 50; ++k) {
        const float u = c.compute(100.0f, 100.0f);
        CHECK(c.holding());
        CHECK_NEAR(u, c.holdDrive() - g.kd * c.estimate()[1] * g.inv_b0, 1e-6);
        c.commit(u, 100.0f);
    }
    CHECK_NEAR(c.loadEstimate(), 0.3, 0.01);   // nothing to learn at rest
    // A new target (even one count) releases it: the law acts again, bumplessly, on a shaped
    // reference that starts accelerating at td_accel.
    const float u = c.compute(101.0f, 100.0f);
    CHECK(!c.holding());
    CHECK_NEAR(u, c.holdDrive() + g.td_accel * g.inv_b0, 0.05);
    c.commit(u, 100.0f);
    // A moving reference never latches.
    for (int k = 0; k < 100; ++k) {
        const float v = c.compute(101.0f, 101.0f, 10.0f);
        CHECK(!c.holding());
        c.commit(v, 101.0f);
    }
}

// Off the reference but inside the band, the latch waits hold_settle_ticks at rest.
TEST(hold_latch_off_the_reference_waits_for_rest) {
    static gains::AdrcGains g = testGains();
    g.hold_band_counts = 1.5f;   // a band wider than the count
    g.hold_release_counts = 1.5f;
    static const gains::PdGains pd = gains::kJoints[0].pd;
    JointController c;
    c.configure(g, pd);
    c.select(ControllerKind::Adrc, 100.0f, 100.0f);
    c.commit(c.compute(100.0f, 100.0f), 100.0f);
    const float r = 101.0f;   // a count off, inside the band
    int ticks = 0;
    for (; ticks < 2000; ++ticks) {
        const float u = c.compute(r, 100.0f);
        if (c.holding()) break;
        c.commit(u, 100.0f);
    }
    CHECK(c.holding());
    CHECK_EQ(ticks + 2, g.hold_settle_ticks);   // the count unchanged on hold_settle_ticks computes
}

TEST(hold_latch_releases_beyond_the_band_and_saturation_clamps) {
    static const gains::AdrcGains g = testGains();
    static const gains::PdGains pd = gains::kJoints[0].pd;
    JointController c;
    c.configure(g, pd);
    c.select(ControllerKind::Adrc, 100.0f, 100.0f);
    for (int k = 0; k <= g.hold_settle_ticks; ++k) {
        const float u = c.compute(100.0f, 100.0f);
        c.commit(u, 100.0f);
    }
    CHECK(c.holding());
    const float pushed = 100.0f + g.hold_release_counts + 1.0f;   // pushed out of the band
    c.compute(100.0f, pushed);
    CHECK(!c.holding());
    c.commit(0.0f, pushed);
    const float u = c.compute(100000.0f, 100.0f, 1.0f);   // a (profile) reference far away
    CHECK_EQ(u, g.drive_limit);
    CHECK(c.saturated());
    c.commit(u, 100.0f);
    c.select(ControllerKind::Off, 0.0f, 100.0f);
    CHECK_EQ(c.compute(5000.0f, 100.0f), 0.0);
}

// Acceleration feed-forward: r_ddot/b0 adds to the drive one for one.
TEST(acceleration_feed_forward_adds_r_ddot_over_b0) {
    static const gains::AdrcGains g = testGains();
    static const gains::PdGains pd = gains::kJoints[0].pd;
    JointController a, b;
    a.configure(g, pd);
    b.configure(g, pd);
    a.select(ControllerKind::Adrc, 0.0f, 0.0f);
    b.select(ControllerKind::Adrc, 0.0f, 0.0f);
    const float ua = a.compute(0.0f, 0.0f, 100.0f, 0.0f);
    const float ub = b.compute(0.0f, 0.0f, 100.0f, 5000.0f);
    CHECK_NEAR(ub - ua, 5000.0 * g.inv_b0, 1e-5);
}

TEST_MAIN("controller_golden")
