// The integer homing machine against a float64 model of the same state machine (the machine
// it replaced: float ramps, an LSPB profile sampled at t = ticks * T, float timeouts), tick for
// tick, with the same scripted switch: both see the switch close where the integer reference
// crosses it. Then the edges: switch already closed at start, every state's timeout, direction
// -1, a speed that rounds below one LSB, the fastest speed at 1 and 10 kHz.
#include <math.h>
#include <string.h>

#include "homing.h"
#include "lspb.h"
#include "tiny_test.h"

using edarm::HomingMachine;
using edarm::HomingState;
using edarm::LspbProfile;
namespace gains = edarm::gains;

namespace {

// float64 model: what the machine did before it was integer (reference in counts).
struct Model {
    gains::HomingParams p;
    gains::MotionLimits m;
    double T;
    uint32_t timeout;
    HomingState state;
    uint32_t ticks, start;
    double ref, vel;
    LspbProfile prof;
    double prof_offset;

    void configure(const gains::HomingParams &hp, const gains::MotionLimits &ml, double period) {
        p = hp;
        m = ml;
        T = period;
        timeout = static_cast<uint32_t>(hp.timeout_ms * 0.001 / period + 0.5);
        state = HomingState::NotHomed;
    }
    void enter(HomingState s) {
        state = s;
        ticks = 0;
    }
    void backoff(double from, bool fresh) {
        prof.plan(0.0f, 0.0f, -p.direction * static_cast<float>(p.backoff_counts), p.seek_cps, m.max_accel_cps2);
        prof_offset = from;
        if (fresh) enter(HomingState::BackingOff);
        start = ticks;
    }
    void begin(double r, bool sw) {
        ref = r;
        vel = 0.0;
        if (sw) backoff(r, true);
        else enter(HomingState::Seeking);
    }
    void ramp(double speed) {
        const double goal = p.direction * speed, dv = m.max_accel_cps2 * T;
        if (vel < goal) vel = fmin(vel + dv, goal);
        else if (vel > goal) vel = fmax(vel - dv, goal);
        ref += vel * T;
    }
    bool active() const {
        return state == HomingState::Seeking || state == HomingState::BackingOff || state == HomingState::Approaching ||
               state == HomingState::Parking;
    }
    // Returns the re-zeroing delta (0 if none).
    int32_t step(int32_t position, bool sw) {
        if (!active()) return 0;
        if (++ticks > timeout) {
            enter(HomingState::Failed);
            vel = 0.0;
            return 0;
        }
        float fr, fv;
        switch (state) {
        case HomingState::Seeking:
            if (sw) {
                ref = position;
                vel = 0.0;
                backoff(position, true);
            } else {
                ramp(p.seek_cps);
            }
            break;
        case HomingState::BackingOff: {
            const float t = static_cast<float>(ticks - start) * static_cast<float>(T);
            prof.sample(t, fr, fv);
            ref = prof_offset + fr;
            vel = fv;
            if (prof.finished(t)) {
                vel = 0.0;
                if (sw) backoff(ref, false);
                else enter(HomingState::Approaching);
            }
            break;
        }
        case HomingState::Approaching:
            if (sw) {
                const int32_t d = p.switch_counts - position;
                ref = p.switch_counts;
                vel = 0.0;
                prof.plan(static_cast<float>(p.switch_counts), 0.0f, static_cast<float>(p.park_counts), m.max_speed_cps,
                          m.max_accel_cps2);
                prof_offset = 0.0;
                enter(HomingState::Parking);
                start = 0;
                return d;
            }
            ramp(p.slow_cps);
            break;
        case HomingState::Parking: {
            const float t = static_cast<float>(ticks - start) * static_cast<float>(T);
            prof.sample(t, fr, fv);
            ref = fr;
            vel = fv;
            if (prof.finished(t)) {
                vel = 0.0;
                enter(HomingState::Homed);
            }
            break;
        }
        default: break;
        }
        return 0;
    }
};

gains::HomingParams params(int8_t dir, float seek, float slow) {
    gains::HomingParams h;
    h.direction = dir;
    h.switch_counts = dir > 0 ? 15000 : 0;
    h.seek_cps = seek;
    h.slow_cps = slow;
    h.backoff_counts = 150;
    h.park_counts = dir > 0 ? 14000 : 800;
    h.timeout_ms = 30000;
    return h;
}
gains::MotionLimits limits(float vmax, float amax) {
    gains::MotionLimits m;
    m.max_speed_cps = vmax;
    m.max_accel_cps2 = amax;
    return m;
}

// A joint whose count follows the reference exactly (rounded) and whose switch is closed at
// or beyond `switch_at` in the homing direction, with `chatter` extra closed ticks after
// the backoff starts (the switch still closed: a second backoff). Runs the machine and the
// model side by side; returns the largest reference difference (counts), -1 on a mismatch of
// state, tick or re-zeroing.
struct Run {
    double worst;
    uint32_t ticks;
    int backoffs;
    HomingState final_state;
};
Run runBoth(const gains::HomingParams &hp, const gains::MotionLimits &ml, float T, int32_t rate, int32_t start,
            int32_t switch_at, uint32_t stuck_ticks, uint32_t max_ticks) {
    HomingMachine h;
    h.configure(hp, ml, T, rate);
    Model md;
    md.configure(hp, ml, T);
    int32_t offset = 0;   // encoder offset after re-zeroing (plant coordinates + offset = count)
    double plant = start;
    auto closed = [&](double pos) { return hp.direction > 0 ? pos >= switch_at : pos <= switch_at; };
    bool sw = closed(plant);
    h.start(edarm::fx::shl32(start, gains::kQPos), sw);
    md.begin(start, sw);
    Run r = {0.0, 0, 0, HomingState::NotHomed};
    uint32_t stuck = 0;
    HomingState prev = h.state();
    for (uint32_t k = 0; k < max_ticks && h.active(); ++k) {
        const int32_t position = static_cast<int32_t>(lround(plant)) + offset;
        const HomingMachine::Step s = h.step(position, sw);
        const int32_t d = md.step(position, sw);
        if (h.state() != md.state || s.rezero != (d != 0 || (md.state == HomingState::Parking && md.ticks == 0)) ||
            (s.rezero && s.rezero_delta != d)) {
            printf("  mismatch at tick %u: state %d vs %d, rezero %d (%d vs %d)\n", k, static_cast<int>(h.state()),
                   static_cast<int>(md.state), s.rezero, s.rezero_delta, d);
            r.worst = -1.0;
            return r;
        }
        if (s.rezero) {
            offset += s.rezero_delta;
            md.ref = hp.switch_counts;
        }
        if (h.state() == HomingState::BackingOff && prev != HomingState::BackingOff) ++r.backoffs;
        prev = h.state();
        const double ref = s.reference_q8 / 256.0;
        r.worst = fmax(r.worst, fabs(ref - md.ref));
        r.worst = fmax(r.worst, fabs(s.velocity_q8 / 256.0 - md.vel) * T);   // velocity error over one tick, counts
        // The joint follows the reference; the switch stays closed `stuck_ticks` into the backoff.
        plant = ref - offset;
        if (h.state() == HomingState::BackingOff && stuck < stuck_ticks) {
            ++stuck;
            sw = true;
        } else {
            sw = closed(plant);
        }
        r.ticks = k + 1;
    }
    r.final_state = h.state();
    return r;
}

}   // namespace

TEST(integer_machine_follows_the_float_model_both_directions_1_and_10_khz) {
    const float periods[2] = {0.001f, 0.0001f};
    const int32_t rates[2] = {1000, 10000};
    for (int pr = 0; pr < 2; ++pr) {
        for (int dir = -1; dir <= 1; dir += 2) {
            const gains::HomingParams hp = params(static_cast<int8_t>(dir), 400.0f, 40.0f);
            const gains::MotionLimits ml = limits(1200.0f, 20000.0f);
            const int32_t switch_at = dir > 0 ? 9000 : 300;
            const Run r = runBoth(hp, ml, periods[pr], rates[pr], 6000, switch_at, 0, 400000);
            CHECK(r.final_state == HomingState::Homed);
            CHECK(r.worst >= 0.0);
            CHECK(r.worst < 0.01);   // counts: the float model's own LSPB sampling is ~1e-3
            CHECK(r.backoffs == 1);
        }
    }
}

TEST(switch_already_closed_at_start_backs_off_first) {
    const gains::HomingParams hp = params(-1, 400.0f, 40.0f);
    const gains::MotionLimits ml = limits(1200.0f, 20000.0f);
    HomingMachine h;
    h.configure(hp, ml, 0.001f, 1000);
    h.start(edarm::fx::shl32(200, gains::kQPos), true);
    CHECK(h.state() == HomingState::BackingOff);
    // Away from the switch (+ for direction -1) by backoff_counts, from rest.
    HomingMachine::Step s = h.step(200, true);
    CHECK(s.reference_q8 >= 200 * 256);
    const Run r = runBoth(hp, ml, 0.001f, 1000, 200, 300, 0, 100000);
    CHECK(r.final_state == HomingState::Homed);
    CHECK(r.worst >= 0.0 && r.worst < 0.01);
}

TEST(switch_that_stays_closed_repeats_the_backoff) {
    const gains::HomingParams hp = params(-1, 400.0f, 40.0f);
    const gains::MotionLimits ml = limits(1200.0f, 20000.0f);
    // Closed for 1.5 backoffs' worth of ticks: a second backoff from where the first ended.
    const Run once = runBoth(hp, ml, 0.001f, 1000, 6000, 300, 0, 400000);
    const Run r = runBoth(hp, ml, 0.001f, 1000, 6000, 300, 900, 400000);
    CHECK(r.final_state == HomingState::Homed);
    CHECK(r.worst >= 0.0 && r.worst < 0.01);
    CHECK(r.backoffs == 1);   // one BackingOff state, entered once; the repeats stay in it
    // Three backoffs of ~395 ticks instead of one, and a longer approach from 450 counts away.
    CHECK(r.ticks > once.ticks + 2 * 390);
}

TEST(every_state_times_out_after_exactly_timeout_ms) {
    gains::HomingParams hp = params(-1, 400.0f, 40.0f);
    hp.timeout_ms = 250;
    hp.backoff_counts = 20;   // a backoff shorter than the timeout
    const gains::MotionLimits ml = limits(1200.0f, 20000.0f);
    for (int pr = 0; pr < 2; ++pr) {
        const float T = pr ? 0.0001f : 0.001f;
        const int32_t rate = pr ? 10000 : 1000;
        const uint32_t timeout_ticks = static_cast<uint32_t>(250 * rate / 1000);
        // Seeking: the switch never closes.
        HomingMachine h;
        h.configure(hp, ml, T, rate);
        h.start(0, false);
        for (uint32_t k = 0; k < timeout_ticks; ++k) h.step(-static_cast<int32_t>(k), false);
        CHECK(h.state() == HomingState::Seeking);
        HomingMachine::Step s = h.step(-1, false);
        CHECK(h.state() == HomingState::Failed);
        CHECK(s.velocity_q8 == 0);
        const int32_t held = s.reference_q8;
        s = h.step(-1, false);   // Failed: the reference stays where it stopped
        CHECK(s.reference_q8 == held && s.velocity_q8 == 0 && !s.rezero);
        // BackingOff: the switch never opens (the backoff repeats until the timeout).
        h.start(0, true);
        for (uint32_t k = 0; k < timeout_ticks; ++k) h.step(0, true);
        CHECK(h.state() == HomingState::BackingOff);
        h.step(0, true);
        CHECK(h.state() == HomingState::Failed);
        // Approaching: the switch opened and never closes again.
        h.start(0, true);
        while (h.state() == HomingState::BackingOff) h.step(0, false);
        CHECK(h.state() == HomingState::Approaching);
        for (uint32_t k = 0; k < timeout_ticks; ++k) h.step(0, false);
        CHECK(h.state() == HomingState::Approaching);
        h.step(0, false);
        CHECK(h.state() == HomingState::Failed);
    }
    // Parking: a park move longer than the timeout.
    gains::HomingParams far = params(-1, 400.0f, 40.0f);
    far.timeout_ms = 100;
    far.backoff_counts = 10;
    far.park_counts = 14000;
    HomingMachine h;
    h.configure(far, limits(1200.0f, 20000.0f), 0.001f, 1000);
    h.start(0, true);
    while (h.state() == HomingState::BackingOff) h.step(0, false);
    h.step(0, true);
    CHECK(h.state() == HomingState::Parking);
    for (int k = 0; k < 100; ++k) h.step(0, false);
    CHECK(h.state() == HomingState::Parking);
    h.step(0, false);
    CHECK(h.state() == HomingState::Failed);
}

TEST(direction_minus_one_seeks_down_and_parks_up) {
    const gains::HomingParams hp = params(-1, 400.0f, 40.0f);
    HomingMachine h;
    h.configure(hp, limits(1200.0f, 20000.0f), 0.001f, 1000);
    h.start(5000 * 256, false);
    int32_t last = 5000 * 256;
    for (int k = 0; k < 200; ++k) {
        const HomingMachine::Step s = h.step(last / 256, false);
        CHECK(s.reference_q8 <= last);
        CHECK(s.velocity_q8 <= 0);
        last = s.reference_q8;
    }
    CHECK(last < 5000 * 256);
    CHECK(h.step(last / 256, false).velocity_q8 == -400 * 256);   // at seek speed after 20 ms of ramp
}

TEST(a_speed_below_one_lsb_still_moves_and_timeouts_catch_it) {
    // 1e-7 counts/s at 10 kHz is 1e-11 counts per tick, 0.04 of a Q32 LSB: it rounds up to one
    // LSB (the approach never stops dead on rounding); 0.001 counts/s keeps its exact value.
    gains::HomingParams hp = params(-1, 400.0f, 1.0e-7f);
    HomingMachine h;
    h.configure(hp, limits(1200.0f, 20000.0f), 0.0001f, 10000);
    CHECK(h.slowSpeedQ32() == 1);
    CHECK(h.accelQ32() > 0);
    hp = params(-1, 400.0f, 0.001f);
    h.configure(hp, limits(1200.0f, 1.0e-6f), 0.0001f, 10000);
    CHECK_NEAR(static_cast<double>(h.slowSpeedQ32()), 0.001 * 1e-4 * 4294967296.0, 1.0);
    CHECK(h.accelQ32() == 1);   // 1e-6 counts/s^2 at 10 kHz rounds below one LSB too
    // 1 count/s at 1 kHz: the approach reference gains one count per second of approach.
    hp = params(-1, 400.0f, 1.0f);
    h.configure(hp, limits(1200.0f, 20000.0f), 0.001f, 1000);
    h.start(0, true);
    while (h.state() == HomingState::BackingOff) h.step(0, false);
    const int32_t from = h.step(0, false).reference_q8;
    int32_t ref = from;
    for (int k = 0; k < 1000; ++k) ref = h.step(0, false).reference_q8;
    CHECK(h.state() == HomingState::Approaching);
    CHECK_NEAR(from - ref, 256, 1);
}

TEST(fastest_speed_has_no_overflow_at_1_and_10_khz) {
    // Far above the arm's joints (1,200 counts/s, 20,000 counts/s^2): 60,000 counts/s, and an
    // acceleration of 5e5 counts/s^2 (ProfileTrack holds a*T^2/2 below 2^31 Q32, 0.5 count).
    for (int pr = 0; pr < 2; ++pr) {
        const float T = pr ? 0.0001f : 0.001f;
        const int32_t rate = pr ? 10000 : 1000;
        const gains::HomingParams hp = params(1, 60000.0f, 60000.0f);
        const gains::MotionLimits ml = limits(60000.0f, 5.0e5f);
        HomingMachine h;
        h.configure(hp, ml, T, rate);
        h.start(-1000000 * 256, false);
        HomingMachine::Step s;
        for (int k = 0; k < 2000; ++k) s = h.step(0, false);
        CHECK_NEAR(s.velocity_q8, 60000 * 256, 1);
        const Run r = runBoth(hp, ml, T, rate, -100000, 50000, 0, 2000000);
        CHECK(r.final_state == HomingState::Homed);
        printf("  %d Hz: worst %.4g counts over %u ticks\n", rate, r.worst, r.ticks);
        CHECK(r.worst >= 0.0 && r.worst < 0.05);
    }
}

int main() { return tiny::run_all("homing"); }
