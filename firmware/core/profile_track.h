// The control interrupt's side of an LSPB profile: the float plan (lspb.h, made in the main
// loop when a command arrives) turned once into integer segments, which the tick then plays
// with additions only. Tick units: position in Q32 counts (int64), velocity in Q32 counts per
// tick, acceleration in Q32 counts per tick^2; a segment starts at the first tick at or after
// its start time, from the plan's own sample there, and integrates exactly for a constant
// acceleration (p += v + a/2, v += a). The tick the plan ends (its float test t >= duration)
// gives the final position exactly. Outputs: reference Q8, velocity Q8 counts/s, acceleration
// Q4 counts/s^2 (the controller's formats, gains::kQPos / kQAcc).
#ifndef EDARM_PROFILE_TRACK_H
#define EDARM_PROFILE_TRACK_H

#include <stdint.h>

#include "fixed_point.h"
#include "lspb.h"

namespace edarm {

class ProfileTrack {
public:
    ProfileTrack() : count_(0), index_(0), ticks_(0), end_tick_(1), p_(0), v_(0), final_q8_(0), rate_(1) {}

    // From a plan (float work: main loop, or a stop planned on a fault). rate = ticks per s.
    void load(const LspbProfile &plan, float period_s, int32_t rate) {
        rate_ = rate;
        count_ = plan.segmentCount();
        end_tick_ = firstTickAtOrAfter(plan.duration(), period_s);
        final_q8_ = fx::fromFloat(plan.finalPosition(), 8);
        for (uint8_t s = 0; s < count_; ++s) {
            Segment &g = seg_[s];
            g.start_tick = s == 0 ? 0 : firstTickAtOrAfter(plan.segmentStart(s), period_s);
            float p, v, a;
            plan.sample(static_cast<float>(g.start_tick) * period_s, p, v, a);
            g.p = toQ32(p);
            g.v = toQ32(v * period_s);
            g.a_half = fx::fromFloat(a * period_s * period_s * 2147483648.0f, 0);
            g.a_q4 = fx::fromFloat(a, 4);
        }
        rewind();
    }

    // Back to the plan's start (integer: a plan made once, replayed; the homing moves).
    void rewind() {
        index_ = 0;
        ticks_ = 0;
        if (count_) {
            p_ = seg_[0].p;
            v_ = seg_[0].v;
        } else {
            p_ = fx::shl64(final_q8_, 24);
            v_ = 0;
        }
    }

    // One tick. Returns true on the tick the plan ends (the reference is the final position).
    inline __attribute__((always_inline)) bool step(int32_t &ref_q8, int32_t &vel_q8, int32_t &acc_q4) {
        ++ticks_;
        if (ticks_ >= end_tick_ || count_ == 0) {
            ref_q8 = final_q8_;
            vel_q8 = 0;
            acc_q4 = 0;
            return true;
        }
        bool entered = false;
        while (index_ + 1 < count_ && ticks_ >= seg_[index_ + 1].start_tick) {
            ++index_;
            entered = true;
        }
        const Segment &g = seg_[index_];
        if (entered) {
            p_ = g.p;
            v_ = g.v;
        } else {
            p_ += v_ + g.a_half;
            v_ += 2 * static_cast<int64_t>(g.a_half);
        }
        ref_q8 = fx::narrow(p_, 24);
        vel_q8 = fx::narrow(v_ * rate_, 24);
        acc_q4 = g.a_q4;
        return false;
    }

    // Exactly what n calls of step() would leave behind (their outputs dropped), in constant
    // time: within a segment entered at tick S with sample (p, v) and half-acceleration h, step()
    // integrates p += v + h, v += 2h, so at tick S + m it holds p + m*v + m^2*h and v + 2*m*h.
    // The board uses it to fast-forward a plan made outside the interrupt-masked section by the
    // ticks that ran while it was planned. A plan ending within those ticks ends on the next
    // step(), which then returns true with the final position.
    void advance(uint32_t n) {
        ticks_ += n;
        if (n == 0 || count_ == 0 || ticks_ >= end_tick_) return;
        while (index_ + 1 < count_ && ticks_ >= seg_[index_ + 1].start_tick) ++index_;
        const Segment &g = seg_[index_];
        const int64_t m = static_cast<int64_t>(ticks_ - g.start_tick);
        p_ = g.p + m * g.v + m * m * g.a_half;
        v_ = g.v + 2 * m * static_cast<int64_t>(g.a_half);
    }

private:
    struct Segment {
        uint32_t start_tick;
        int64_t p;        // Q32 counts at start_tick
        int64_t v;        // Q32 counts per tick at start_tick
        int32_t a_half;   // Q32 counts per tick^2, halved
        int32_t a_q4;     // counts/s^2 in Q4 (feed-forward)
    };
    // v in Q32 as whole counts and a fraction (float -> int64 would pull in libgcc's
    // double-based helper); |v| < 2^31.
    static int64_t toQ32(float v) {
        int32_t whole = static_cast<int32_t>(v);
        if (static_cast<float>(whole) > v) --whole;         // floor
        const float frac = v - static_cast<float>(whole);   // exact, in [0, 1)
        return static_cast<int64_t>(whole) * 4294967296LL + static_cast<uint32_t>(frac * 4294967296.0f);
    }
    // The first tick k >= 1 with k*T >= t in float32, exactly the plan's own test.
    static uint32_t firstTickAtOrAfter(float t, float period_s) {
        if (!(t > 0.0f)) return 1;
        uint32_t k = static_cast<uint32_t>(t / period_s);
        if (k < 1) k = 1;
        while (k > 1 && static_cast<float>(k - 1) * period_s >= t) --k;
        while (static_cast<float>(k) * period_s < t) ++k;
        return k;
    }

    Segment seg_[4];
    uint8_t count_;
    uint8_t index_;
    uint32_t ticks_;
    uint32_t end_tick_;
    int64_t p_;
    int64_t v_;
    int32_t final_q8_;
    int32_t rate_;
};

}   // namespace edarm
#endif
