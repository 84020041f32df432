#include "controller_q.h"

#include "fixed_point.h"

namespace edarm {

using fx::mul;
using fx::narrow;
using fx::roundShift;
using fx::sat32;

JointControllerQ::JointControllerQ()
    : g_(0), y_base_(0), dy_q16_(0), z_base_(0), e_prev_(0), u_last_(0), pd_kp_(0), pd_kd_(0), relay_amplitude_(0),
      relay_hysteresis_(0), y_prev_(0), r_hold_(0), u_hold_(0), load_q24_(0), td_x1_(0), td_v_(0), td_target_(0),
      still_ticks_(0), motion_sign_(0), td_done_(true), relay_sign_(1), kind_(ControllerKind::Off), holding_(false),
      saturated_(false), inv_speed_(0) {
    for (int i = 0; i < 3; ++i) {
        x_[i] = z_[i] = 0;
        z_float_[i] = 0.0f;
    }
}

void JointControllerQ::configure(const gains::QJointGains &g) {
    g_ = &g;
    pd_kp_ = g.pd.kp;
    pd_kd_ = g.pd.kd;
    // td_speed * rate = the no-load speed * 2^32: inv_speed_ = round(2^20 / no-load speed)
    // (fixed_point.inv_speed_q: the same division).
    const int64_t speed_q32 = g.adrc.td_speed * g.adrc.rate;
    inv_speed_ =
        speed_q32 > 0 ? static_cast<int32_t>(((static_cast<int64_t>(1) << 52) + speed_q32 / 2) / speed_q32) : 0;
}

bool JointControllerQ::pdGainsQ(float kp, float td, float sample_period_s, int32_t &kp_q, int32_t &kd_q) {
    const float kd = kp * td / sample_period_s;
    const float scale = static_cast<float>(1ul << (gains::kQDrive - gains::kQPos + gains::kQPdShift));
    // !(0 <= g < 2) is also true for NaN.
    if (!(kp >= 0.0f && kp < 2.0f) || !(kd >= 0.0f && kd < 2.0f)) return false;
    kp_q = static_cast<int32_t>(kp * scale + 0.5f);
    kd_q = static_cast<int32_t>(kd * scale + 0.5f);
    return true;
}

bool JointControllerQ::setPdGains(float kp, float td, float sample_period_s) {
    int32_t kp_q, kd_q;
    if (!pdGainsQ(kp, td, sample_period_s, kp_q, kd_q)) return false;
    setPdGainsQ(kp_q, kd_q);
    return true;
}

void JointControllerQ::setRelay(int32_t amplitude_q16, int32_t hysteresis_q8) {
    relay_amplitude_ = amplitude_q16;
    relay_hysteresis_ = hysteresis_q8;
}

void JointControllerQ::select(ControllerKind kind, int32_t r_q8, int32_t y) {
    kind_ = kind;
    holding_ = false;
    still_ticks_ = 0;
    y_prev_ = detail::clampPosition(y);
    switch (kind) {
    case ControllerKind::Adrc: {
        resetObserver(y);
        // The shaped reference starts at the measurement, at rest (controller.cpp).
        const int32_t r =
            fx::clamp(r_q8, -(gains::kQMaxPosition << gains::kQPos), gains::kQMaxPosition << gains::kQPos);
        startShaping(r, fx::shl64(y_base_, 32) - fx::shl64(r, 24), 0);
        break;
    }
    case ControllerKind::Pd: e_prev_ = sat32(static_cast<int64_t>(r_q8) - fx::shl64(y, gains::kQPos)); break;
    case ControllerKind::Relay:
        relay_sign_ = (static_cast<int64_t>(r_q8) - fx::shl64(y, gains::kQPos)) < 0 ? -1 : 1;
        break;
    case ControllerKind::Off:
    default: break;
    }
}

void JointControllerQ::resetObserver(int32_t y) {
    y_base_ = detail::clampPosition(y);
    holding_ = false;
    still_ticks_ = 0;
    y_prev_ = y_base_;
    x_[0] = 0;
    x_[1] = 0;
    x_[2] = g_ ? sat32(-roundShift(mul(g_->adrc.b0, u_last_), gains::kQDrive - gains::kQX2)) : 0;
    load_q24_ = fx::shl32(u_last_, 8);   // the load the bumpless init assumes (z3 = -b0*u_last)
}

const float *JointControllerQ::estimate() const {
    z_float_[0] = static_cast<float>(z_base_) + fx::toFloat(z_[0], gains::kQX0);
    z_float_[1] = fx::toFloat(z_[1], gains::kQX1);
    z_float_[2] = fx::toFloat(z_[2], gains::kQX2);
    if (z_[0] == 0 && z_[1] == 0 && z_[2] == 0 && kind_ != ControllerKind::Adrc) z_float_[0] = 0.0f;
    return z_float_;
}

void JointControllerQ::shiftPosition(int32_t delta) {
    y_base_ = detail::clampPosition(y_base_ + delta);
    z_base_ = detail::clampPosition(z_base_ + delta);
    y_prev_ = detail::clampPosition(y_prev_ + delta);
    r_hold_ = sat32(static_cast<int64_t>(r_hold_) + fx::shl64(delta, gains::kQPos));
    td_target_ = sat32(static_cast<int64_t>(td_target_) + fx::shl64(delta, gains::kQPos));
}

void JointControllerQ::shapeStep(const gains::QAdrc &a, int32_t &shift_q8, int32_t &rv, int32_t &ra) {
    const int32_t acc = detail::speedBoundedQ(detail::fhanQ(td_x1_, td_v_, a.td_d), td_v_, a.td_speed);
    shift_q8 = fx::narrow(td_x1_, 24);
    rv = fx::narrow(td_v_ * a.rate, 24);
    ra = fx::narrow(fx::mul(acc, a.rate2), 28);
    td_x1_ += td_v_;
    td_v_ += acc;
    if (fx::abs64(td_x1_) < gains::kQTdDonePosition && fx::abs64(td_v_) < a.td_done_velocity) {
        startShaping(td_target_, 0, 0);   // exactly on the target, at rest
        td_done_ = true;
    }
}

int32_t JointControllerQ::computeOther(int32_t drive_limit, int32_t r_q8, int32_t y) {
    switch (kind_) {
    case ControllerKind::Pd: {
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        const int32_t e = fx::sat32(static_cast<int64_t>(r_q8) - fx::shl64(y, gains::kQPos));
        const int32_t u0 = fx::narrow(fx::mul(pd_kp_, e) + fx::mul(pd_kd_, fx::subSat(e, e_prev_)), gains::kQPdShift);
        e_prev_ = e;
        return clampDrive(drive_limit, u0);
    }
    case ControllerKind::Relay: {
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        const int64_t e = static_cast<int64_t>(r_q8) - fx::shl64(y, gains::kQPos);
        if (e > relay_hysteresis_) relay_sign_ = 1;
        else if (e < -relay_hysteresis_) relay_sign_ = -1;
        return clampDrive(drive_limit, relay_sign_ < 0 ? -relay_amplitude_ : relay_amplitude_);
    }
    case ControllerKind::Off:
    default:
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        return 0;
    }
}

int32_t JointControllerQ::compute(int32_t r_q8, int32_t y, int32_t r_dot_q8, int32_t r_ddot_q4) {
    if (!g_) {
        saturated_ = false;
        return 0;
    }
    return computeWith(*g_, r_q8, y, r_dot_q8, r_ddot_q4);
}

void JointControllerQ::commit(int32_t u_q16, int32_t y) {
    if (!g_) {
        u_last_ = u_q16;
        for (int i = 0; i < 3; ++i) z_[i] = 0;
        return;
    }
    commitWith(*g_, u_q16, y);
}

}   // namespace edarm
