// The bodies of JointControllerQ::computeWith / commitWith (controller_q.h), inline: the board
// instantiates them per joint with that joint's generated gains (gains::kJointsQ[J], a
// compile-time constant), so the compiler folds the shifts, the coefficients and the
// method / shaping branches into the code; compute() / commit() run the same bodies on
// run-time gains (the replay tests, which check them bit for bit against the Python model).
// Included by controller_q.h only.
#ifndef EDARM_CONTROLLER_Q_INL_H
#define EDARM_CONTROLLER_Q_INL_H

#include "fixed_point.h"

namespace edarm {
namespace detail {
// Positions the formats hold (design check: the encoder range is inside); a count beyond
// (a broken encoder) is clamped, so y*2^8 cannot overflow.
EDARM_FX_INLINE int32_t clampPosition(int32_t y) { return fx::clampSym(y, gains::kQMaxPosition); }
// Both inside +-kQMaxPosition: the difference is exact in int32; then clamp to kQMaxDy.
EDARM_FX_INLINE int32_t countStep(int32_t y, int32_t y_base) { return fx::clampSym(y - y_base, gains::kQMaxDy); }

// Han's fhan in tick units (docs/design.md; the float form is controller.cpp's fhan): x1 =
// position - target (Q32 counts), v = velocity * T (Q32 counts per tick), d = td_accel * T^2
// (Q32 counts). Returns the acceleration * T^2 (Q32 counts per tick^2), |result| <= d. With
// a0 = h*x2 = v and r*h^2 = d the float form's output times h^2 is -a inside the linear zone
// (|a| < d) and -d*sign(a) outside; at |y| = d and |a| = d both of its branches agree, so the
// strict compares here are the same law. sqrt(d*(d + 8|y|)): d*m can exceed 2^64, so m is
// first shifted right by an even 2j until it has <= 33 bits (keeps >= 31 of them) and the root
// shifted back by j (fixed_point.fhan_q is this, operation for operation).
inline int32_t fhanQ(int64_t x1, int64_t v, int32_t d) {
    const int64_t y = x1 + v;
    int64_t a;
    if (fx::abs64(y) < d) {
        a = v + y;
    } else {
        const uint64_t m = static_cast<uint64_t>(d) + 8u * static_cast<uint64_t>(fx::abs64(y));
        const uint32_t hi = static_cast<uint32_t>(m >> 32);
        const uint32_t bits = hi ? 64u - static_cast<uint32_t>(__builtin_clz(hi)) : 32u;
        const uint32_t j = bits > 33u ? (bits - 32u) >> 1 : 0u;
        const int64_t a1 = static_cast<int64_t>(fx::isqrt64(static_cast<uint64_t>(d) * (m >> (2u * j)))) << j;
        const int64_t half = (a1 - d) >> 1;   // a1 >= 3d here: positive
        a = y > 0 ? v + half : v - half;
    }
    if (fx::abs64(a) < d) return static_cast<int32_t>(-a);
    return a > 0 ? -d : d;
}

// fhan's acceleration acc cut so that the speed after this tick, v + acc, stays within +-vmax
// (Q32 counts per tick; 0: no bound); only speeding up is cut (controller.cpp's speedBounded).
// When it is cut, |vmax - v| < |acc|: the result fits an int32 (fixed_point.speed_bounded_q).
EDARM_FX_INLINE int32_t speedBoundedQ(int32_t acc, int64_t v, int64_t vmax) {
    if (vmax > 0) {
        if (acc > 0 && v + acc > vmax) return v >= vmax ? 0 : static_cast<int32_t>(vmax - v);
        if (acc < 0 && v + acc < -vmax) return v <= -vmax ? 0 : static_cast<int32_t>(-vmax - v);
    }
    return acc;
}
}   // namespace detail

EDARM_FX_INLINE int32_t JointControllerQ::clampDrive(int32_t lim, int32_t u0) {
    if (static_cast<uint32_t>(u0) + static_cast<uint32_t>(lim) > 2u * static_cast<uint32_t>(lim)) {   // |u0| > lim
        saturated_ = true;
        return u0 < 0 ? -lim : lim;
    }
    return u0;
}

EDARM_FX_INLINE int32_t JointControllerQ::computeWith(const gains::QJointGains &g, int32_t r_q8, int32_t y,
                                                      int32_t r_dot_q8, int32_t r_ddot_q4) {
    saturated_ = false;
    if (kind_ == ControllerKind::Adrc) {
        const gains::QAdrc &a = g.adrc;
        y = detail::clampPosition(y);
        r_q8 = fx::clampSym(r_q8, gains::kQMaxPosition << gains::kQPos);
        // |dy| <= kQMaxDy: dy*2^16 fits an int32. Kept for commitAfterCompute() (same y, same base).
        dy_q16_ = fx::shl32(detail::countStep(y, y_base_), gains::kQX0);
        if (a.method == gains::kZohCurrent) {
            const int32_t innov = fx::subSat(dy_q16_, x_[0]);
            const gains::QEso &e = a.eso;
            z_[0] = fx::addSat(x_[0], fx::narrow(fx::mul(e.lc[0], innov), e.lc_shift[0]));
            z_[1] = fx::addSat(x_[1], fx::narrow(fx::mul(e.lc[1], innov), e.lc_shift[1]));
            z_[2] = fx::addSat(x_[2], fx::narrow(fx::mul(e.lc[2], innov), e.lc_shift[2]));
        } else {
            z_[0] = x_[0];
            z_[1] = x_[1];
            z_[2] = x_[2];
        }
        z_base_ = y_base_;
        // Hold latch bookkeeping (controller.cpp): ticks at rest, direction of the last motion.
        const int32_t abs_err = fx::abs32(r_q8 - fx::shl32(y, gains::kQPos));
        if (y == y_prev_) {
            if (still_ticks_ < 0xFFFFu) ++still_ticks_;
        } else {
            still_ticks_ = 0;
            motion_sign_ = y > y_prev_ ? 1 : -1;
        }
        y_prev_ = y;
        // Load estimate (controller.cpp): -z3/b0 less the kinetic friction along the motion and
        // the back-EMF, learnt while the joint moves slowly; Q24, first order with gain
        // kQLoadFilter (Q16). z1 (Q8) * inv_speed_ is the back-EMF drive in Q28, rounded half up
        // to Q24; |z1| < kQLoadSpeed and the no-load speed fixed_point.quantize accepts keep the
        // product inside an int32.
        if (still_ticks_ <= gains::kQLoadTicks && fx::abs32(z_[1]) < gains::kQLoadSpeed) {
            const int32_t bemf_q28 = z_[1] * inv_speed_;
            const int32_t sample = fx::subSat(fx::subSat(fx::narrow(-fx::mul(a.inv_b0_u, z_[2]), a.law_shift - 8),
                                                         motion_sign_ * fx::shl32(a.hold_friction, 8)),
                                              (bemf_q28 >> 4) + ((bemf_q28 >> 3) & 1));
            load_q24_ =
                fx::addSat(load_q24_, fx::narrow(fx::mul(gains::kQLoadFilter, fx::subSat(sample, load_q24_)), 16));
        }
        // Reference shaping: a resting reference (a hold, a raw step) goes through the tracking
        // differentiator; a profile or the queue is used as given.
        int32_t shift_q8 = 0, rv = r_dot_q8, ra = r_ddot_q4;
        if (r_dot_q8 == 0 && r_ddot_q4 == 0 && a.td_d > 0) {
            if (r_q8 != td_target_) {   // a new target: shape from where the shaped reference is
                td_x1_ += fx::shl64(td_target_ - r_q8, 24);
                td_target_ = r_q8;
                td_done_ = false;
            }
            const bool stuck_off =
                still_ticks_ >= a.hold_settle_ticks && (holding_ ? abs_err > a.hold_release : abs_err >= a.hold_band);
            if (td_done_ && stuck_off) startShaping(r_q8, fx::shl64(y, 32) - fx::shl64(r_q8, 24), 0);
            if (!td_done_) shapeStep(a, shift_q8, rv, ra);
        } else {
            startShaping(r_q8, 0, fx::roundShift(fx::mul(r_dot_q8, a.inv_rate), 16));
            if (r_dot_q8 == 0 && r_ddot_q4 == 0) td_done_ = true;   // no shaping configured
        }
        // |r|, |y_base| < 2^21 counts: r - y_base*2^8 - z0/2^8 fits an int32 (fixed_point.py).
        const int32_t ep = fx::addSat(r_q8 - fx::shl32(y_base_, gains::kQPos) - fx::roundShift8(z_[0]), shift_q8);
        const int32_t ev = fx::subSat(rv, z_[1]);
        const int32_t ea = fx::subSat(ra, z_[2]);
        // Hold latch (controller.cpp): engage within the band when the count arrives on a
        // resting reference (even while the shaping runs: it ends there), or at rest on a
        // resting, shaped reference once the observer agrees (|u_last + z3/b0| small); release
        // on any reference change or an error beyond the release band. While it holds:
        // u = load + (kp*(r - y) - kd*z2)/b0, PD on the frozen load estimate.
        const bool resting_input = r_dot_q8 == 0 && r_ddot_q4 == 0;
        const bool resting = resting_input && td_done_;
        if (holding_ && (!resting || r_q8 != r_hold_ || abs_err > a.hold_release)) holding_ = false;
        if (!holding_ && abs_err < a.hold_band) {
            bool engage = resting_input && r_q8 == td_target_ && abs_err < gains::kQArrivedBand;
            if (!engage && resting && still_ticks_ >= a.hold_settle_ticks) {
                const int32_t load = fx::narrow(-fx::mul(a.inv_b0_u, z_[2]), a.law_shift);   // -z3/b0, Q16
                engage = fx::abs64(static_cast<int64_t>(u_last_) - load) < gains::kQHoldAgreement;
            }
            if (engage) {
                holding_ = true;
                r_hold_ = r_q8;
                u_hold_ = fx::clamp(fx::roundShift8(load_q24_), -a.drive_limit, a.drive_limit);
                if (!td_done_) {
                    startShaping(r_q8, 0, 0);
                    td_done_ = true;
                }
            }
        }
        if (holding_) {
            // The D term only brakes (controller.cpp): z2 against the last motion counts as 0.
            int32_t v = z_[1];
            if ((v > 0 && motion_sign_ < 0) || (v < 0 && motion_sign_ > 0)) v = 0;
            return clampDrive(
                a.drive_limit,
                fx::addSat(u_hold_, fx::narrow(fx::mul(a.kp_u, r_q8 - fx::shl32(y, gains::kQPos)) - fx::mul(a.kd_u, v),
                                               a.law_shift)));
        }
        return clampDrive(a.drive_limit,
                          fx::narrow(fx::mul(a.kp_u, ep) + fx::mul(a.kd_u, ev) + fx::mul(a.inv_b0_u, ea), a.law_shift));
    }
    return computeOther(g.adrc.drive_limit, r_q8, y);   // PD, relay, off: not specialised per joint
}

EDARM_FX_INLINE void JointControllerQ::commitWith(const gains::QJointGains &g, int32_t u_q16, int32_t y) {
    if (kind_ != ControllerKind::Adrc) {
        u_last_ = u_q16;
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        return;
    }
    y = detail::clampPosition(y);
    advance(g, u_q16, y, fx::shl32(detail::countStep(y, y_base_), gains::kQX0));
}

EDARM_FX_INLINE void JointControllerQ::commitAfterCompute(const gains::QJointGains &g, int32_t u_q16) {
    if (kind_ != ControllerKind::Adrc) {
        u_last_ = u_q16;
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        return;
    }
    advance(g, u_q16, y_prev_, dy_q16_);   // compute() left the clamped y and its count step there
}

EDARM_FX_INLINE void JointControllerQ::advance(const gains::QJointGains &g, int32_t u_q16, int32_t y, int32_t dy_q16) {
    u_last_ = u_q16;
    // Offset form (as the float controller): x0 is kept relative to the last measurement.
    const gains::QEso &e = g.adrc.eso;
    y_base_ = y;
    if (g.adrc.method == gains::kZohCurrent) {
        // Predictor form x' = A*z + B*u: the generator's phi is A - A*L*e1' (checked when the
        // coefficients are quantized), so advancing this tick's estimate z (compute() made
        // it from this y) through the integrator chain A is the same observer, with five
        // products instead of twelve. z0 is relative to the old y_base: re-base it first.
        const gains::QPredict &p = e.predict;
        const int32_t w0 = fx::subSat(z_[0], dy_q16);
        x_[0] = fx::addSat(w0, fx::narrow(fx::mul(p.a01, z_[1]) + fx::mul(p.a02, z_[2]) + fx::mul(p.g0, u_q16), p.s0));
        x_[1] = fx::addSat(z_[1], fx::narrow(fx::mul(p.a12, z_[2]) + fx::mul(p.g1, u_q16), p.s1));
        x_[2] = z_[2];
        return;
    }
    const int32_t d0 = fx::subSat(x_[0], dy_q16);
    const int32_t d1 = x_[1], d2 = x_[2];
    for (int i = 0; i < 3; ++i) {
        const int64_t acc = fx::mul(e.phi[i][0], d0) + fx::mul(e.phi[i][1], d1) + fx::mul(e.phi[i][2], d2) +
                            fx::mul(e.gamma_u[i], u_q16);
        x_[i] = fx::narrow(acc, e.shift[i]);
    }
}

}   // namespace edarm
#endif
