#include "controller.h"

namespace edarm {

JointController::JointController()
    : adrc_(0), pd_kp_(0.0f), pd_kd_(0.0f), kind_(ControllerKind::Off), e_prev_(0.0f),
      u_last_(0.0f), in_deadband_(false), saturated_(false) {
    for (int i = 0; i < 3; ++i) {
        x_[i] = 0.0f;
        z_[i] = 0.0f;
    }
}

void JointController::configure(const gains::AdrcGains &adrc, const gains::PdGains &pd) {
    adrc_ = &adrc;
    pd_kp_ = pd.kp;
    pd_kd_ = pd.kd_discrete;
}

void JointController::setPdGains(float kp, float td, float sample_period_s) {
    pd_kp_ = kp;
    pd_kd_ = kp * td / sample_period_s;
}

void JointController::select(ControllerKind kind, float r, float y) {
    kind_ = kind;
    switch (kind) {
    case ControllerKind::Adrc:
        resetObserver(y);
        break;
    case ControllerKind::Pd:
        e_prev_ = r - y;
        break;
    case ControllerKind::Off:
    default:
        break;
    }
}

void JointController::resetObserver(float y) {
    x_[0] = y;
    x_[1] = 0.0f;
    x_[2] = adrc_ ? -adrc_->b0 * u_last_ : 0.0f;
}

void JointController::shiftPosition(float delta) {
    x_[0] += delta;
    z_[0] += delta;
}

float JointController::clampDrive(float u0) {
    const float limit = adrc_->drive_limit;
    saturated_ = false;
    if (u0 > limit) {
        saturated_ = true;
        return limit;
    }
    if (u0 < -limit) {
        saturated_ = true;
        return -limit;
    }
    return u0;
}

float JointController::compute(float r, float y) {
    in_deadband_ = false;
    saturated_ = false;
    if (!adrc_) return 0.0f;
    switch (kind_) {
    case ControllerKind::Adrc: {
        const gains::EsoCoefficients &e = adrc_->eso;
        const float innovation = y - x_[0];
        for (int i = 0; i < 3; ++i) z_[i] = x_[i] + e.lc[i] * innovation;
        const float error = r - y;
        float u0;
        if ((error < 0.0f ? -error : error) < adrc_->deadband_counts) {
            // Paper ch. 5.4.2: dead band on the error against the MEASURED position.
            u0 = 0.0f;
            in_deadband_ = true;
        } else {
            u0 = (adrc_->kp * (r - z_[0]) - adrc_->kd * z_[1] - z_[2]) * adrc_->inv_b0;
        }
        return clampDrive(u0);
    }
    case ControllerKind::Pd: {
        const float e = r - y;
        const float u0 = pd_kp_ * e + pd_kd_ * (e - e_prev_);
        e_prev_ = e;
        return clampDrive(u0);
    }
    case ControllerKind::Off:
    default:
        return 0.0f;
    }
}

void JointController::commit(float u_applied, float y) {
    u_last_ = u_applied;
    if (kind_ != ControllerKind::Adrc || !adrc_) {
        for (int i = 0; i < 3; ++i) z_[i] = 0.0f;
        return;
    }
    const gains::EsoCoefficients &e = adrc_->eso;
    float next[3];
    for (int i = 0; i < 3; ++i) {
        next[i] = e.phi[i][0] * x_[0] + e.phi[i][1] * x_[1] + e.phi[i][2] * x_[2] +
                  e.gamma_u[i] * u_applied + e.gamma_y[i] * y;
    }
    for (int i = 0; i < 3; ++i) x_[i] = next[i];
}

} // namespace edarm
