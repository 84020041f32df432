// Per-joint controller in fixed point: the control law of controller.h (ESO, Tustin or
// ZOH-current; ADRC with velocity and acceleration feed-forward, Han's tracking differentiator
// for resting references, the hold latch; PD; the relay) in integer arithmetic, with the
// coefficients and shifts the design tool emits (gains::kJointsQ). This is what the board runs
// in the control interrupt. Formats, rounding and saturation: fixed_point.h and
// tools/codegen/edarm_codegen/fixed_point.py, whose Python model this matches bit for bit.
// No float in compute()/commit(); setPdGains() converts run-time gains (not in the tick).
#ifndef EDARM_CONTROLLER_Q_H
#define EDARM_CONTROLLER_Q_H

#include <stdint.h>

#include "board_control.h"
#include "generated/edarm_gains.h"

namespace edarm {

class JointControllerQ {
public:
    JointControllerQ();

    void configure(const gains::QJointGains &g);
    // PD gains at run time (kd_discrete = kp*td/T, in float32); false (nothing changed) when a
    // gain is not finite or outside 0..2 drive per count, the range the Q28 format holds.
    bool setPdGains(float kp, float td, float sample_period_s);
    // setPdGains in two halves: the float conversion (false: out of range), then the integer
    // store (the board converts outside its interrupt-masked section, stores inside).
    static bool pdGainsQ(float kp, float td, float sample_period_s, int32_t &kp_q, int32_t &kd_q);
    void setPdGainsQ(int32_t kp_q, int32_t kd_q) {
        pd_kp_ = kp_q;
        pd_kd_ = kd_q;
    }
    void setRelay(int32_t amplitude_q16, int32_t hysteresis_q8);

    ControllerKind kind() const { return kind_; }
    // r in Q8 counts, y in counts. Into ADRC: bumpless observer init; PD: e_prev = r - y.
    void select(ControllerKind kind, int32_t r_q8, int32_t y);
    // Herbst bumpless init: x = [y, 0, -b0*u_last]; releases the hold latch.
    void resetObserver(int32_t y);
    // Forget the last applied drive and restart the observer at y with no load assumed.
    void forgetDrive(int32_t y) {
        u_last_ = 0;
        resetObserver(y);
    }
    void shiftPosition(int32_t delta);

    // The drive (Q16) the law requests, clamped to +-drive_limit. r, r_dot in Q8, r_ddot in Q4.
    // ADRC: u = (kp*(r - z1) + kd*(r_dot - z2) + r_ddot - z3) / b0; a resting reference is
    // shaped by the tracking differentiator first; the hold latch (engaged on arrival, or at
    // rest within the band) replaces z3 by the load estimate learnt while moving slowly:
    // u = load + (kp*(r - y) - kd*z2) / b0, exactly as controller.h describes.
    // commit() advances from the estimate this compute() made (call it first, same y).
    int32_t compute(int32_t r_q8, int32_t y, int32_t r_dot_q8, int32_t r_ddot_q4);
    // Advance the observer with the drive (Q16) actually applied this tick.
    void commit(int32_t u_q16, int32_t y);
    // compute() / commit() on the gains `g` (those configure() gave), inlined into the caller
    // (controller_q_inl.h): the board passes gains::kJointsQ[J] with J a compile-time joint
    // index, so the generated shifts and coefficients become constants in its code.
    inline __attribute__((always_inline)) int32_t computeWith(const gains::QJointGains &g, int32_t r_q8, int32_t y,
                                                              int32_t r_dot_q8, int32_t r_ddot_q4);
    inline __attribute__((always_inline)) void commitWith(const gains::QJointGains &g, int32_t u_q16, int32_t y);
    // commitWith() for the y the last computeWith() had (the board's tick): reuses its clamped
    // count and count step.
    inline __attribute__((always_inline)) void commitAfterCompute(const gains::QJointGains &g, int32_t u_q16);

    // The estimate of compute(): z0 in Q16 relative to estimateBase() (counts), z1 Q8, z2 Q4.
    const int32_t *estimateQ() const { return z_; }
    int32_t estimateBase() const { return z_base_; }
    // The estimate in counts, counts/s, counts/s^2 (absolute position), for status and the SIL
    // probe; computed on call, not in the tick.
    const float *estimate() const;
    const int32_t *stateQ() const { return x_; }   // x0 relative to the last measurement
    bool holding() const { return holding_; }
    bool shapingDone() const { return td_done_; }
    int32_t holdDrive() const { return u_hold_; }
    int32_t loadEstimateQ24() const { return load_q24_; }
    bool saturated() const { return saturated_; }
    int32_t lastApplied() const { return u_last_; }
    int32_t driveLimit() const { return g_ ? g_->adrc.drive_limit : 0; }
    int32_t pdKp() const { return pd_kp_; }
    int32_t pdKd() const { return pd_kd_; }

private:
    inline __attribute__((always_inline)) int32_t clampDrive(int32_t limit, int32_t u0);
    // One tracking-differentiator step while a resting reference is shaped: the shaped offset
    // (Q8), velocity (Q8) and acceleration (Q4) to track. Out of line (one copy, not per joint):
    // it runs only after a raw step.
    void shapeStep(const gains::QAdrc &a, int32_t &shift_q8, int32_t &rv, int32_t &ra);
    // compute() for PD, the relay and off (one copy, not per joint: the board's hot path is ADRC).
    int32_t computeOther(int32_t drive_limit, int32_t r_q8, int32_t y);
    // The observer step of commit(): y clamped, dy_q16 = its count step from y_base_ in Q16.
    inline __attribute__((always_inline)) void advance(const gains::QJointGains &g, int32_t u_q16, int32_t y,
                                                       int32_t dy_q16);
    // Tracking differentiator restart: target r (Q8), position - target x1 (Q32 counts),
    // velocity v (Q32 counts per tick).
    void startShaping(int32_t target_q8, int64_t x1, int64_t v) {
        td_target_ = target_q8;
        td_x1_ = x1;
        td_v_ = v;
        td_done_ = false;
    }

    const gains::QJointGains *g_;
    int32_t x_[3];
    int32_t z_[3];
    mutable float z_float_[3];
    int32_t y_base_;
    int32_t dy_q16_;   // compute(): count step from y_base_ (Q16), for commitAfterCompute()
    int32_t z_base_;
    int32_t e_prev_;
    int32_t u_last_;
    int32_t pd_kp_, pd_kd_;
    int32_t relay_amplitude_, relay_hysteresis_;
    int32_t y_prev_;         // hold latch: last measurement,
    int32_t r_hold_;         //   the reference it engaged on (Q8),
    int32_t u_hold_;         //   the frozen load estimate (Q16),
    int32_t load_q24_;       // load estimate: the drive that holds the joint (Q24)
    int64_t td_x1_;          // tracking differentiator: position - target (Q32 counts),
    int64_t td_v_;           //   velocity (Q32 counts per tick),
    int32_t td_target_;      //   the resting reference it converges to (Q8)
    uint16_t still_ticks_;   // ticks with an unchanged measurement
    int8_t motion_sign_;     // direction of the last change of the count (+1 / -1; 0 before any)
    bool td_done_;           // tracking differentiator at rest on its target
    int8_t relay_sign_;
    ControllerKind kind_;
    bool holding_;
    bool saturated_;
    // round(2^20 / no-load speed in counts/s): z1 (Q8) * this = the back-EMF drive (Q28).
    // Last: it fills the tail padding (the object does not grow).
    int32_t inv_speed_;
};

}   // namespace edarm

#include "controller_q_inl.h"
#endif
