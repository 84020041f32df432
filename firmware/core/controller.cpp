#include "controller.h"

#include <math.h>

namespace edarm {

namespace {
// The shaped reference counts as arrived within this of the target, this slow.
const float kShapingDoneCounts = 0.05f;
const float kShapingDoneCps = 50.0f;
// The hold latch engages only when |u_applied + z3/b0| is below this (the observer has settled).
const float kHoldAgreementDrive = 0.05f;
// Load estimate (the drive that holds the joint, for the hold latch): filtered from the
// observer only while the joint moves slowly (the count changed within kLoadTicks ticks and
// |z2| < kLoadSpeedCps, so the back-EMF share of z3 is small), first order with this gain.
const uint16_t kLoadTicks = 2;
const float kLoadSpeedCps = 300.0f;
const float kLoadFilter = 0.03f;

float signf(float v) { return v > 0.0f ? 1.0f : (v < 0.0f ? -1.0f : 0.0f); }
float absf(float v) { return v < 0.0f ? -v : v; }

// Han's fhan(x1, x2, r, h): the time-optimal discrete acceleration (|a| <= r) that brings
// (x1, x2) = (position - target, velocity) to rest at 0 ("From PID to active disturbance
// rejection control", J. Han, IEEE Trans. Ind. Electron. 2009, eq. 17). The Python reference
// (edarm_codegen.reference.fhan) uses the same operations in the same order.
float fhan(float x1, float x2, float r, float h) {
    const float d = (r * h) * h;
    const float a0 = h * x2;
    const float y = x1 + a0;
    const float a1 = sqrtf(d * (d + 8.0f * absf(y)));
    const float a2 = a0 + signf(y) * (a1 - d) * 0.5f;
    const float sy = (signf(y + d) - signf(y - d)) * 0.5f;
    const float a = (a0 + y - a2) * sy + a2;
    const float sa = (signf(a + d) - signf(a - d)) * 0.5f;
    return -r * (a / d - signf(a)) * sa - r * signf(a);
}

// The shaping's acceleration a, cut so that the speed after this tick stays within +-vmax
// (0: no bound): fhan alone asks for more speed than the motor reaches on a large step, the
// shaped reference runs ahead and the joint arrives late and overshoots. Only speeding up is
// cut, so the move cruises at vmax and fhan still brakes onto the target.
// (edarm_codegen.reference.speed_bounded: the same operations.)
float speedBounded(float a, float x2, float vmax, float h) {
    if (vmax > 0.0f) {
        if (a > 0.0f && x2 + h * a > vmax) return x2 >= vmax ? 0.0f : (vmax - x2) / h;
        if (a < 0.0f && x2 + h * a < -vmax) return x2 <= -vmax ? 0.0f : (-vmax - x2) / h;
    }
    return a;
}
}   // namespace

JointController::JointController()
    : adrc_(0), pd_kp_(0.0f), pd_kd_(0.0f), kind_(ControllerKind::Off), e_prev_(0.0f), relay_amplitude_(0.0f),
      relay_hysteresis_(0.0f), relay_sign_(1.0f), u_last_(0.0f), y_base_(0.0f), y_prev_(0.0f), u_hold_(0.0f),
      load_(0.0f), inv_speed_(0.0f), r_hold_(0.0f), td_target_(0.0f), td_whole_(0.0f), td_frac_(0.0f), td_x2_(0.0f),
      motion_sign_(0.0f), td_done_(true), still_ticks_(0), holding_(false), saturated_(false) {
    for (int i = 0; i < 3; ++i) {
        x_[i] = 0.0f;
        z_[i] = 0.0f;
    }
}

void JointController::configure(const gains::AdrcGains &adrc, const gains::PdGains &pd) {
    adrc_ = &adrc;
    pd_kp_ = pd.kp;
    pd_kd_ = pd.kd_discrete;
    inv_speed_ = adrc.td_speed > 0.0f ? 1.0f / adrc.td_speed : 0.0f;
}

void JointController::setPdGains(float kp, float td, float sample_period_s) {
    pd_kp_ = kp;
    pd_kd_ = kp * td / sample_period_s;
}

void JointController::setRelay(float amplitude, float hysteresis_counts) {
    relay_amplitude_ = amplitude;
    relay_hysteresis_ = hysteresis_counts;
}

void JointController::select(ControllerKind kind, float r, float y) {
    kind_ = kind;
    holding_ = false;
    still_ticks_ = 0;
    y_prev_ = y;
    switch (kind) {
    case ControllerKind::Adrc:
        resetObserver(y);
        // The shaped reference starts at the measurement, at rest: a switch with an error
        // moves the joint there along the tracking differentiator, not as a jump.
        startShaping(r, y, 0.0f);
        break;
    case ControllerKind::Pd: e_prev_ = r - y; break;
    case ControllerKind::Relay: relay_sign_ = (r - y) < 0.0f ? -1.0f : 1.0f; break;
    case ControllerKind::Off:
    default: break;
    }
}

void JointController::resetObserver(float y) {
    y_base_ = y;
    x_[0] = 0.0f;   // relative to y_base_: the estimate starts at the measurement
    x_[1] = 0.0f;
    x_[2] = adrc_ ? -(adrc_->b0 * u_last_) : 0.0f;
    load_ = u_last_;   // the load the bumpless init assumes (z3 = -b0*u_last)
    holding_ = false;
    still_ticks_ = 0;
    y_prev_ = y;
}

void JointController::startShaping(float target, float position, float velocity) {
    td_target_ = target;
    td_whole_ = floorf(position);
    td_frac_ = position - td_whole_;
    td_x2_ = velocity;
    td_done_ = false;
}

void JointController::shiftPosition(float delta) {
    y_base_ += delta;   // x_[0] is relative, so the whole estimate moves with the count
    z_[0] += delta;
    y_prev_ += delta;
    r_hold_ += delta;
    td_target_ += delta;
    td_whole_ += delta;   // delta is a whole number of counts
}

float JointController::observerPosition() const { return y_base_ + x_[0]; }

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

float JointController::compute(float r, float y, float r_dot, float r_ddot) {
    saturated_ = false;
    if (!adrc_) return 0.0f;
    switch (kind_) {
    case ControllerKind::Adrc: {
        const gains::EsoCoefficients &e = adrc_->eso;
        // Offset form (see commit): x_[0] is relative to y_base_, the previous measurement.
        const float innovation = (y - y_base_) - x_[0];
        const float z0_rel = x_[0] + e.lc[0] * innovation;
        const float r_minus_z0 = (r - y_base_) - z0_rel;
        z_[0] = y_base_ + z0_rel;
        z_[1] = x_[1] + e.lc[1] * innovation;
        z_[2] = x_[2] + e.lc[2] * innovation;
        // Reference shaping. A profile or the queue gives (r, r_dot, r_ddot) directly; a resting
        // reference (a hold, a raw step) goes through the tracking differentiator: the joint is
        // asked for a move it can make (|acceleration| <= td_accel), with its velocity and
        // acceleration fed forward, instead of a jump the linear law answers with a saturated
        // drive (large steps) or a friction-bound crawl (small steps).
        const float error = r - y;
        const float abs_error = error < 0.0f ? -error : error;
        if (y == y_prev_) {
            if (still_ticks_ < 0xFFFFu) ++still_ticks_;
        } else {
            still_ticks_ = 0;
            motion_sign_ = y > y_prev_ ? 1.0f : -1.0f;
        }
        y_prev_ = y;
        // Load estimate: -z3/b0 is the drive for zero acceleration; less the kinetic friction
        // along the motion and the back-EMF (z2/td_speed: full drive's share at no-load speed)
        // it is the load the hold must carry (gravity). At rest under stiction z3 only mirrors
        // the drive applied, so it is learnt while the joint moves.
        if (still_ticks_ <= kLoadTicks && absf(z_[1]) < kLoadSpeedCps)
            load_ +=
                kLoadFilter *
                (((-z_[2] * adrc_->inv_b0 - motion_sign_ * adrc_->hold_friction_drive) - z_[1] * inv_speed_) - load_);
        float r_shift = 0.0f;   // shaped reference - r
        float rv = r_dot;
        float ra = r_ddot;
        if (r_dot == 0.0f && r_ddot == 0.0f && adrc_->td_accel > 0.0f) {
            if (r != td_target_) {
                td_target_ = r;   // a new target: shape from where the shaped reference is
                td_done_ = false;
            }
            // Stuck off the target (at rest outside the hold band, e.g. stopped a count or two
            // past it by friction): shape a fresh move from where the joint IS. Its acceleration
            // feed-forward breaks the joint away at once, where the linear law on a two-count
            // error would crawl until z3 had integrated the stiction.
            const bool stuck_off =
                still_ticks_ >= adrc_->hold_settle_ticks &&
                (holding_ ? abs_error > adrc_->hold_release_counts : abs_error >= adrc_->hold_band_counts);
            if (td_done_ && stuck_off) startShaping(r, y, 0.0f);
            if (!td_done_) {
                const float x1 = (td_whole_ - td_target_) + td_frac_;
                const float a = speedBounded(fhan(x1, td_x2_, adrc_->td_accel, gains::kSamplePeriodS), td_x2_,
                                             adrc_->td_speed, gains::kSamplePeriodS);
                r_shift = x1;
                rv = td_x2_;
                ra = a;
                td_frac_ += gains::kSamplePeriodS * td_x2_;
                td_x2_ += gains::kSamplePeriodS * a;
                const float whole = floorf(td_frac_);
                td_whole_ += whole;
                td_frac_ -= whole;
                // On the last ticks fhan lands on the target (its linear zone); end it there.
                const float left = (td_whole_ - td_target_) + td_frac_;
                if (absf(left) < kShapingDoneCounts && absf(td_x2_) < kShapingDoneCps) {
                    startShaping(td_target_, td_target_, 0.0f);   // exactly on the target, at rest
                    td_done_ = true;
                }
            }
        } else {
            startShaping(r, r, r_dot);                              // follow the profile; shape from it once it rests
            if (r_dot == 0.0f && r_ddot == 0.0f) td_done_ = true;   // no shaping configured
        }
        // The law: PD on the observer's state with velocity and acceleration feed-forward, and
        // the total disturbance z3 (gravity, friction, back-EMF, b0 error) cancelled.
        const float law =
            ((adrc_->kp * (r_minus_z0 + r_shift) + adrc_->kd * (rv - z_[1])) + (ra - z_[2])) * adrc_->inv_b0;
        // Hold latch. Whole-count feedback and stiction make the linear law hunt at rest: the
        // joint sticks within a count, z3 integrates the residual error until the drive breaks
        // it away, it slips past the target, and again. On a resting (and fully shaped)
        // reference the latch engages the tick the count arrives on the reference (or after
        // hold_settle_ticks at rest within the hold band) and replaces z3 by the load estimate:
        // u = load + (kp*(r - z1) - kd*z2)/b0, a PD that brakes the arrival and holds the load
        // (gravity compensation kept, unlike a dead band that sets u = 0) without the integral
        // action that hunts. A change of the reference, or an error beyond the release band,
        // resumes the law; the observer ran on the drive applied, so that is bumpless.
        const bool resting_input = r_dot == 0.0f && r_ddot == 0.0f;
        const bool resting_reference = resting_input && shapingDone();
        if (holding_ && (!resting_reference || r != r_hold_ || abs_error > adrc_->hold_release_counts))
            holding_ = false;
        // Engaging at rest off the reference waits for the observer to agree the joint is at
        // rest under the drive applied (z3 = -b0*u).
        const float disagreement = u_last_ + z_[2] * adrc_->inv_b0;
        // Arrived: the count is on a resting reference, even while the shaping still runs (a
        // joint that is ahead of it, e.g. on a one-count re-shape): the shaping ends there.
        const bool arrived = resting_input && r == td_target_ && abs_error < 0.5f;
        if (!holding_ && abs_error < adrc_->hold_band_counts &&
            (arrived || (resting_reference && still_ticks_ >= adrc_->hold_settle_ticks &&
                         absf(disagreement) < kHoldAgreementDrive))) {
            holding_ = true;
            r_hold_ = r;
            u_hold_ = clampDrive(load_);
            if (!td_done_) {
                startShaping(r, r, 0.0f);
                td_done_ = true;
            }
        }
        if (holding_) {
            // The D term only brakes: within a count the observer's speed rings against the
            // motion (it sees no edge and pulls z1 back), and -kd*z2 would then push the joint
            // on, one count past the target.
            const float v = z_[1] * motion_sign_ < 0.0f ? 0.0f : z_[1];
            return clampDrive(u_hold_ + (adrc_->kp * error - adrc_->kd * v) * adrc_->inv_b0);
        }
        return clampDrive(law);
    }
    case ControllerKind::Pd: {
        const float e = r - y;
        const float u0 = pd_kp_ * e + pd_kd_ * (e - e_prev_);
        e_prev_ = e;
        return clampDrive(u0);
    }
    case ControllerKind::Relay: {
        // Hysteresis relay: switch side only when the error leaves the +-h band, so
        // encoder quantization cannot chatter it.
        const float e = r - y;
        if (e > relay_hysteresis_) relay_sign_ = 1.0f;
        else if (e < -relay_hysteresis_) relay_sign_ = -1.0f;
        return clampDrive(relay_sign_ * relay_amplitude_);
    }
    case ControllerKind::Off:
    default: return 0.0f;
    }
}

void JointController::commit(float u_applied, float y) {
    u_last_ = u_applied;
    if (kind_ != ControllerKind::Adrc || !adrc_) {
        for (int i = 0; i < 3; ++i) z_[i] = 0.0f;
        return;
    }
    // Control law step 4 (docs/design.md#the-control-law-the-firmware-runs), x' = phi*x + gamma_u*u + gamma_y*y, written about the measurement:
    // phi*e1 + gamma_y = e1 for both discretizations (a constant position is tracked
    // exactly), so x' = y*e1 + phi*(x - y*e1) + gamma_u*u. In float32 this avoids
    // cancelling two ~1e7 products (phi20*x1 against gamma_y2*y) and keeps x1 small.
    // gamma_y is therefore implied by phi; the golden replay checks the equivalence.
    const gains::EsoCoefficients &e = adrc_->eso;
    const float d[3] = {x_[0] - (y - y_base_), x_[1], x_[2]};
    y_base_ = y;
    float next[3];
    for (int i = 0; i < 3; ++i) {
        float acc = e.phi[i][0] * d[0];
        acc += e.phi[i][1] * d[1];
        acc += e.phi[i][2] * d[2];
        acc += e.gamma_u[i] * u_applied;
        next[i] = acc;
    }
    // At rest without load the states decay geometrically towards 0 and would become denormal
    // floats, which cost a slow path in the soft-float library (and on x86): flush them.
    const float kTiny = 1e-30f;
    for (int i = 0; i < 3; ++i) x_[i] = (next[i] > -kTiny && next[i] < kTiny) ? 0.0f : next[i];
}

}   // namespace edarm
