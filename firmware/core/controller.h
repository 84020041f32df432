// Per-joint discrete controller, exactly the control law of docs/design.md#the-control-law-the-firmware-runs:
// ESO + ADRC with acceleration feed-forward and a hold latch (Tustin or ZOH-current observer
// from the generated coefficients), the PD baseline of paper eq. 4.12, or off. float only.
// The readable float form of the law (the golden run replays it); the board runs the same law
// in fixed point (controller_q.h) with the same calls: compute() for the drive the law
// requests, its supervisor, then commit() with the drive REALLY applied, which is what the
// observer is fed (windup protection).
#ifndef EDARM_CONTROLLER_H
#define EDARM_CONTROLLER_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"

namespace edarm {

class JointController {
public:
    JointController();

    void configure(const gains::AdrcGains &adrc, const gains::PdGains &pd);
    // PD gains at run time (Ziegler-Nichols experiments); kd_discrete = kp*td/T.
    void setPdGains(float kp, float td, float sample_period_s);
    // Relay experiment parameters (used while kind() == Relay).
    void setRelay(float amplitude, float hysteresis_counts);

    ControllerKind kind() const { return kind_; }
    // Switch controller. r, y: this tick's reference and measurement. Into ADRC: bumpless
    // observer init; into PD: e_prev = r - y (no derivative kick); off: drive 0.
    void select(ControllerKind kind, float r, float y);
    // Herbst bumpless init: x = [y, 0, -b0*u_last].
    void resetObserver(float y);
    // Forget the last applied drive and restart the observer at y with no load assumed.
    void forgetDrive(float y) {
        u_last_ = 0.0f;
        resetObserver(y);
    }
    // Shift the position state by delta (homing re-zeroes the count; the law sees no jump).
    void shiftPosition(float delta);

    // Steps 1-3 of the control law: returns the drive the law requests, clamped to +-drive_limit.
    // r_dot, r_ddot: the reference's velocity (counts/s) and acceleration (counts/s^2) from
    // the profile or queue, 0 for a hold or a raw step. ADRC:
    //   u = (kp*(r - z1) + kd*(r_dot - z2) + r_ddot - z3) / b0
    // A resting reference (r_dot = r_ddot = 0: a hold or a raw step) is first shaped by Han's
    // tracking differentiator (time-optimal for |r_ddot| <= td_accel); at rest on it, the
    // hold latch (see compute()).
    float compute(float r, float y, float r_dot = 0.0f, float r_ddot = 0.0f);
    // Step 4: advance the observer with the drive actually applied this tick.
    void commit(float u_applied, float y);

    const float *estimate() const { return z_; }   // z of step 1 (0 when not ADRC)
    // Observer position estimate x1 in absolute counts (the state is kept relative).
    float observerPosition() const;
    // Tracking differentiator at rest on its target (raw steps are shaped by it).
    bool shapingDone() const { return td_done_; }
    // Hold latch engaged: the count is on (or rests within the hold band of) a resting
    // reference; the drive is the frozen load estimate plus PD on the error and the observer's
    // speed (gravity compensation included, no integral action).
    bool holding() const { return holding_; }
    float holdDrive() const { return u_hold_; }
    // Load estimate: the drive that holds the joint, learnt while it moves slowly.
    float loadEstimate() const { return load_; }
    bool saturated() const { return saturated_; }
    float lastApplied() const { return u_last_; }
    float driveLimit() const { return adrc_ ? adrc_->drive_limit : 0.0f; }
    float pdKp() const { return pd_kp_; }
    float pdKdDiscrete() const { return pd_kd_; }

private:
    float clampDrive(float u0);
    void startShaping(float target, float position, float velocity);

    const gains::AdrcGains *adrc_;
    float pd_kp_;
    float pd_kd_;
    ControllerKind kind_;
    float x_[3];     // observer state; x_[0] relative to y_base_ (offset form, see commit())
    float z_[3];     // estimate used by the law this tick
    float e_prev_;   // PD
    float relay_amplitude_;
    float relay_hysteresis_;
    float relay_sign_;       // +1 / -1: the relay's current side
    float u_last_;           // last applied drive
    float y_base_;           // measurement the position state is relative to
    float y_prev_;           // last tick's measurement (hold latch: is the joint at rest?)
    float u_hold_;           // drive frozen by the hold latch
    float load_;             // load estimate: the drive that holds the joint (learnt while it moves slowly)
    float inv_speed_;        // 1 / no-load speed (td_speed; 0 without a bound): z2 * this = back-EMF drive
    float r_hold_;           // reference the latch engaged on
    float td_target_;        // tracking differentiator: the resting reference it converges to ...
    float td_whole_;         // ... its position, as a whole number of counts (exact in float32) ...
    float td_frac_;          // ... plus a fraction in [0, 1) (so the integration keeps its precision)
    float td_x2_;            // ... and its velocity
    float motion_sign_;      // direction of the last change of the count (+1 / -1; 0 before any)
    bool td_done_;           // at rest on the target
    uint16_t still_ticks_;   // consecutive ticks with an unchanged measurement
    bool holding_;
    bool saturated_;
};

}   // namespace edarm
#endif
