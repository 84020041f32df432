/* Serial-chain kinematics shared by the compiled solvers (one C file per solver includes this).
 *
 * The same conventions and formulas as host/edarm/robots/chain.py, so a compiled solver gives
 * the numpy solver's answers (to rounding):
 *   standard DH  A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), joint i turns about z_{i-1};
 *   modified DH  A_i = Rx(alpha_{i-1}) Tx(a_{i-1}) Rz(theta_i) Tz(d_i), joint i about z_i;
 *   a revolute joint adds q to theta_offset, a prismatic one adds q to d.
 * 4x4 transforms are row-major double[16]; the Jacobian is row-major 6 x n with rows
 * (v_x, v_y, v_z, w_x, w_y, w_z) in the base frame, the linear part at the tool origin.
 * Metres and radians.  Everything is static inline: a solver file pays only for what it uses.
 */
#ifndef EDARM_KIN_CHAIN_H
#define EDARM_KIN_CHAIN_H

#include <math.h>
#include <string.h>

#define KIN_MAX_JOINTS 8
#define KIN_PI 3.141592653589793
#define KIN_SOLUTION_EXTRA 5 /* after q in a solution row: within, sigma_min, manip, ep, eo */

/* Mirror of edarm.robots.native.KinChain (field order and types must match). */
typedef struct {
    int n;
    int modified;
    int prismatic[KIN_MAX_JOINTS];
    double a[KIN_MAX_JOINTS], alpha[KIN_MAX_JOINTS], d[KIN_MAX_JOINTS], offset[KIN_MAX_JOINTS];
    double ca[KIN_MAX_JOINTS], sa[KIN_MAX_JOINTS]; /* cos/sin alpha, computed by the caller */
    double qlo[KIN_MAX_JOINTS], qhi[KIN_MAX_JOINTS];
    double base[16], tool[16];
    int base_is_identity, tool_is_identity;
} kin_chain;

/* ------------------------------------------------------------------ transforms */
static inline void kin_identity(double T[16]) {
    memset(T, 0, 16 * sizeof(double));
    T[0] = T[5] = T[10] = T[15] = 1.0;
}

/* C = A B for rigid transforms (last rows 0 0 0 1); C may not alias A or B. */
static inline void kin_mul(const double A[16], const double B[16], double C[16]) {
    for (int i = 0; i < 3; ++i) {
        const double a0 = A[4 * i], a1 = A[4 * i + 1], a2 = A[4 * i + 2], a3 = A[4 * i + 3];
        for (int j = 0; j < 4; ++j) C[4 * i + j] = a0 * B[j] + a1 * B[4 + j] + a2 * B[8 + j] + a3 * B[12 + j];
    }
    C[12] = C[13] = C[14] = 0.0;
    C[15] = 1.0;
}

/* A_i for joint i at joint value q. */
static inline void kin_link(const kin_chain *c, int i, double q, double T[16]) {
    const double theta = c->offset[i] + (c->prismatic[i] ? 0.0 : q);
    const double d = c->d[i] + (c->prismatic[i] ? q : 0.0);
    const double ct = cos(theta), st = sin(theta), ca = c->ca[i], sa = c->sa[i], a = c->a[i];
    if (!c->modified) {
        T[0] = ct;
        T[1] = -st * ca;
        T[2] = st * sa;
        T[3] = a * ct;
        T[4] = st;
        T[5] = ct * ca;
        T[6] = -ct * sa;
        T[7] = a * st;
        T[8] = 0.0;
        T[9] = sa;
        T[10] = ca;
        T[11] = d;
    } else {
        T[0] = ct;
        T[1] = -st;
        T[2] = 0.0;
        T[3] = a;
        T[4] = st * ca;
        T[5] = ct * ca;
        T[6] = -sa;
        T[7] = -sa * d;
        T[8] = st * sa;
        T[9] = ct * sa;
        T[10] = ca;
        T[11] = ca * d;
    }
    T[12] = T[13] = T[14] = 0.0;
    T[15] = 1.0;
}

/* Frames 0..n (base applied, tool not): frames[(n+1)*16]. */
static inline void kin_fk_all(const kin_chain *c, const double *q, double *frames) {
    double A[16];
    memcpy(frames, c->base, 16 * sizeof(double));
    for (int i = 0; i < c->n; ++i) {
        kin_link(c, i, q[i], A);
        kin_mul(frames + 16 * i, A, frames + 16 * (i + 1));
    }
}

static inline void kin_fk(const kin_chain *c, const double *q, double T[16]) {
    double frames[(KIN_MAX_JOINTS + 1) * 16];
    kin_fk_all(c, q, frames);
    if (c->tool_is_identity) memcpy(T, frames + 16 * c->n, 16 * sizeof(double));
    else kin_mul(frames + 16 * c->n, c->tool, T);
}

/* Tool pose T and geometric Jacobian J (6 x n, row-major). */
static inline void kin_fk_jacobian(const kin_chain *c, const double *q, double T[16], double *J) {
    double frames[(KIN_MAX_JOINTS + 1) * 16];
    const int n = c->n;
    kin_fk_all(c, q, frames);
    if (c->tool_is_identity) memcpy(T, frames + 16 * n, 16 * sizeof(double));
    else kin_mul(frames + 16 * n, c->tool, T);
    for (int i = 0; i < n; ++i) {
        const double *F = frames + 16 * (c->modified ? i + 1 : i);
        const double zx = F[2], zy = F[6], zz = F[10];
        if (c->prismatic[i]) {
            J[i] = zx;
            J[n + i] = zy;
            J[2 * n + i] = zz;
            J[3 * n + i] = J[4 * n + i] = J[5 * n + i] = 0.0;
        } else {
            const double rx = T[3] - F[3], ry = T[7] - F[7], rz = T[11] - F[11];
            J[i] = zy * rz - zz * ry;
            J[n + i] = zz * rx - zx * rz;
            J[2 * n + i] = zx * ry - zy * rx;
            J[3 * n + i] = zx;
            J[4 * n + i] = zy;
            J[5 * n + i] = zz;
        }
    }
}

/* ------------------------------------------------------------------ pose errors, angles */
/* (position error, orientation error) as chain.pose_error / rotation_angle. */
static inline void kin_pose_error(const double Ta[16], const double Tt[16], double *ep, double *eo) {
    const double dx = Ta[3] - Tt[3], dy = Ta[7] - Tt[7], dz = Ta[11] - Tt[11];
    double R[9]; /* Ra^T Rt */
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) R[3 * i + j] = Ta[i] * Tt[j] + Ta[4 + i] * Tt[4 + j] + Ta[8 + i] * Tt[8 + j];
    const double sx = R[7] - R[5], sy = R[2] - R[6], sz = R[3] - R[1];
    const double s = 0.5 * sqrt(sx * sx + sy * sy + sz * sz);
    const double cc = 0.5 * (R[0] + R[4] + R[8] - 1.0);
    *ep = sqrt(dx * dx + dy * dy + dz * dz);
    *eo = atan2(s, cc);
}

/* 6-vector (dp, dphi) as chain.pose_error_vector (Siciliano's orientation error). */
static inline void kin_pose_error_vector(const double Ta[16], const double Tt[16], double e[6]) {
    e[0] = Tt[3] - Ta[3];
    e[1] = Tt[7] - Ta[7];
    e[2] = Tt[11] - Ta[11];
    double wx = 0.0, wy = 0.0, wz = 0.0;
    for (int k = 0; k < 3; ++k) {
        const double ax = Ta[k], ay = Ta[4 + k], az = Ta[8 + k];
        const double tx = Tt[k], ty = Tt[4 + k], tz = Tt[8 + k];
        wx += ay * tz - az * ty;
        wy += az * tx - ax * tz;
        wz += ax * ty - ay * tx;
    }
    e[3] = 0.5 * wx;
    e[4] = 0.5 * wy;
    e[5] = 0.5 * wz;
}

/* Wrap to (-pi, pi] exactly as chain.wrap_angle: pi - mod(pi - x, 2 pi), numpy's floor mod. */
static inline double kin_wrap(double x) {
    const double b = 2.0 * KIN_PI;
    double m = fmod(KIN_PI - x, b);
    if (m != 0.0) {
        if (m < 0.0) m += b;
    } else {
        m = 0.0;
    }
    return KIN_PI - m;
}

/* chain.wrap_into_limits: shift revolute joints by +-2 pi where that brings them inside. */
static inline void kin_wrap_into_limits(const kin_chain *c, double *q) {
    static const double shifts[3] = {0.0, 2.0 * KIN_PI, -2.0 * KIN_PI};
    for (int i = 0; i < c->n; ++i) {
        if (c->prismatic[i]) continue;
        const double lo = c->qlo[i] - 1e-12, hi = c->qhi[i] + 1e-12;
        for (int k = 0; k < 3; ++k) {
            const double cand = q[i] + shifts[k];
            const int ok = cand >= lo && cand <= hi;
            const int inside = q[i] >= lo && q[i] <= hi;
            if (ok && !inside) q[i] = cand;
        }
    }
}

static inline int kin_within_limits(const kin_chain *c, const double *q, double tol) {
    for (int i = 0; i < c->n; ++i)
        if (!(q[i] >= c->qlo[i] - tol && q[i] <= c->qhi[i] + tol)) return 0;
    return 1;
}

/* norm(wrap_angle(a - b)) over n joints. */
static inline double kin_wrapped_distance(const double *a, const double *b, int n) {
    double s = 0.0;
    for (int i = 0; i < n; ++i) {
        const double w = kin_wrap(a[i] - b[i]);
        s += w * w;
    }
    return sqrt(s);
}

/* ------------------------------------------------------------------ SVD (one-sided Jacobi) */
/* Thin SVD of A (m x n, row-major, m, n <= KIN_MAX_JOINTS), k = min(m, n):
 * s[k] descending, U (m x k) and V (n x k) row-major (either may be NULL), A = U diag(s) V^T.
 * Hestenes' one-sided Jacobi on the k columns of A (or of A^T when n > m): small singular
 * values come out with high relative accuracy, as LAPACK's do. */
static inline void kin_svd(const double *A, int m, int n, double *s, double *U, double *V) {
    const int tr = n > m, L = tr ? n : m, k = tr ? m : n;
    double W[KIN_MAX_JOINTS * KIN_MAX_JOINTS]; /* column c at W + c*L */
    double R[KIN_MAX_JOINTS * KIN_MAX_JOINTS]; /* k x k accumulated rotations, column c at R + c*k */
    for (int c = 0; c < k; ++c)
        for (int r = 0; r < L; ++r) W[c * L + r] = tr ? A[c * n + r] : A[r * n + c];
    for (int c = 0; c < k; ++c)
        for (int r = 0; r < k; ++r) R[c * k + r] = (r == c) ? 1.0 : 0.0;
    const int want_rot = tr ? U != 0 : V != 0;
    double nrm[KIN_MAX_JOINTS]; /* squared column norms, updated by each rotation */
    for (int sweep = 0; sweep < 80; ++sweep) {
        int rotated = 0;
        for (int c = 0; c < k; ++c) { /* exact at the start of every sweep */
            double acc = 0.0;
            for (int r = 0; r < L; ++r) acc += W[c * L + r] * W[c * L + r];
            nrm[c] = acc;
        }
        for (int p = 0; p < k - 1; ++p) {
            for (int q = p + 1; q < k; ++q) {
                double *wp = W + p * L, *wq = W + q * L;
                double ga = 0.0;
                for (int r = 0; r < L; ++r) ga += wp[r] * wq[r];
                const double al = nrm[p], be = nrm[q];
                if (ga == 0.0 || fabs(ga) <= 1e-15 * sqrt(al * be)) continue;
                rotated = 1;
                const double zeta = (be - al) / (2.0 * ga);
                const double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                const double cs = 1.0 / sqrt(1.0 + t * t), sn = cs * t;
                for (int r = 0; r < L; ++r) {
                    const double x = wp[r], y = wq[r];
                    wp[r] = cs * x - sn * y;
                    wq[r] = sn * x + cs * y;
                }
                /* rotated norms: al - t ga and be + t ga; where that cancels (a column
                 * shrinking towards a zero singular value) take the exact sum instead */
                double np_ = al - t * ga, nq_ = be + t * ga;
                if (!(np_ > 1e-6 * al)) {
                    np_ = 0.0;
                    for (int r = 0; r < L; ++r) np_ += wp[r] * wp[r];
                }
                if (!(nq_ > 1e-6 * be)) {
                    nq_ = 0.0;
                    for (int r = 0; r < L; ++r) nq_ += wq[r] * wq[r];
                }
                nrm[p] = np_;
                nrm[q] = nq_;
                if (want_rot) {
                    double *rp = R + p * k, *rq = R + q * k;
                    for (int r = 0; r < k; ++r) {
                        const double x = rp[r], y = rq[r];
                        rp[r] = cs * x - sn * y;
                        rq[r] = sn * x + cs * y;
                    }
                }
            }
        }
        if (!rotated) break;
    }
    double sig[KIN_MAX_JOINTS];
    int order[KIN_MAX_JOINTS];
    for (int c = 0; c < k; ++c) {
        double acc = 0.0;
        for (int r = 0; r < L; ++r) acc += W[c * L + r] * W[c * L + r];
        sig[c] = sqrt(acc);
        order[c] = c;
    }
    for (int i = 0; i < k; ++i) /* selection sort, descending */
        for (int j = i + 1; j < k; ++j)
            if (sig[order[j]] > sig[order[i]]) {
                const int t = order[i];
                order[i] = order[j];
                order[j] = t;
            }
    for (int i = 0; i < k; ++i) {
        const int c = order[i];
        s[i] = sig[c];
        const double inv = sig[c] > 0.0 ? 1.0 / sig[c] : 0.0;
        /* normalised W column: left vectors of A (or right vectors when transposed) */
        double *Wn = tr ? V : U;
        double *Rv = tr ? U : V;
        if (Wn)
            for (int r = 0; r < L; ++r) Wn[r * k + i] = W[c * L + r] * inv;
        if (Rv)
            for (int r = 0; r < k; ++r) Rv[r * k + i] = R[c * k + r];
    }
}

/* x = pinv(A, rcond) e as numpy.linalg.pinv: singular values <= rcond * s_max dropped. */
static inline void kin_pinv_apply(const double *A, int m, int n, double rcond, const double *e, double *x) {
    double s[KIN_MAX_JOINTS], U[KIN_MAX_JOINTS * KIN_MAX_JOINTS], V[KIN_MAX_JOINTS * KIN_MAX_JOINTS];
    const int k = m < n ? m : n;
    kin_svd(A, m, n, s, U, V);
    const double cutoff = rcond * s[0];
    for (int j = 0; j < n; ++j) x[j] = 0.0;
    for (int i = 0; i < k; ++i) {
        if (!(s[i] > cutoff)) continue;
        double ue = 0.0;
        for (int r = 0; r < m; ++r) ue += U[r * k + i] * e[r];
        ue /= s[i];
        for (int j = 0; j < n; ++j) x[j] += V[j * k + i] * ue;
    }
}

/* x = J# e with the damped pseudo-inverse of chain.dls_pinv: lambda^2 = (1 - (smin/eps)^2)
 * lambda_max^2 inside smin < eps, gain s/(s^2 + lambda^2).  Returns smin; *lambda out. */
static inline double kin_dls_apply(const double *A, int m, int n, double epsilon, double lambda_max, const double *e,
                                   double *x, double *lambda) {
    double s[KIN_MAX_JOINTS], U[KIN_MAX_JOINTS * KIN_MAX_JOINTS], V[KIN_MAX_JOINTS * KIN_MAX_JOINTS];
    const int k = m < n ? m : n;
    kin_svd(A, m, n, s, U, V);
    const double smin = s[k - 1];
    const double lam2 = smin < epsilon ? (1.0 - (smin / epsilon) * (smin / epsilon)) * lambda_max * lambda_max : 0.0;
    for (int j = 0; j < n; ++j) x[j] = 0.0;
    for (int i = 0; i < k; ++i) {
        const double denom = s[i] * s[i] + lam2;
        if (!(denom > 1e-300)) continue;
        double ue = 0.0;
        for (int r = 0; r < m; ++r) ue += U[r * k + i] * e[r];
        ue *= s[i] / denom;
        for (int j = 0; j < n; ++j) x[j] += V[j * k + i] * ue;
    }
    if (lambda) *lambda = sqrt(lam2);
    return smin;
}

/* ------------------------------------------------------------------ solution evaluation */
/* chain.evaluate_solutions without the singular values: wrap each candidate into the limits,
 * keep those that reach the target within the tolerances (finite only), drop duplicates
 * (wrapped distance < dedupe_tol to one kept before), and write rows q[n], within_limits,
 * (sigma_min, manipulability left 0), position error, orientation error (stride
 * n + KIN_SOLUTION_EXTRA).  Returns the count.  kin_fill_singular adds the two figures; a
 * solver that may discard the set (a search) calls it only on the set it returns. */
static inline int kin_evaluate_nosvd(const kin_chain *c, const double *cands, int count, const double Tt[16],
                                     double tol_p, double tol_o, double dedupe_tol, double *out) {
    const int n = c->n, stride = n + KIN_SOLUTION_EXTRA;
    int kept = 0;
    for (int i = 0; i < count; ++i) {
        double q[KIN_MAX_JOINTS], T[16], ep, eo;
        int finite = 1;
        memcpy(q, cands + i * n, n * sizeof(double));
        kin_wrap_into_limits(c, q);
        for (int j = 0; j < n; ++j) finite &= isfinite(q[j]) != 0;
        if (!finite) continue;
        kin_fk(c, q, T);
        kin_pose_error(T, Tt, &ep, &eo);
        if (!(ep <= tol_p && eo <= tol_o)) continue;
        int dup = 0;
        for (int j = 0; j < kept && !dup; ++j) dup = kin_wrapped_distance(q, out + j * stride, n) < dedupe_tol;
        if (dup) continue;
        double *row = out + kept * stride;
        memcpy(row, q, n * sizeof(double));
        row[n] = kin_within_limits(c, q, 1e-9) ? 1.0 : 0.0;
        row[n + 1] = row[n + 2] = 0.0;
        row[n + 3] = ep;
        row[n + 4] = eo;
        ++kept;
    }
    return kept;
}

/* sigma_min and manipulability (product of the singular values of the 6 x n Jacobian) of
 * `count` solution rows. */
static inline void kin_fill_singular(const kin_chain *c, double *rows, int count) {
    const int n = c->n, stride = n + KIN_SOLUTION_EXTRA, k = n < 6 ? n : 6;
    for (int i = 0; i < count; ++i) {
        double *row = rows + i * stride, T[16], J[6 * KIN_MAX_JOINTS], sv[KIN_MAX_JOINTS], manip = 1.0;
        kin_fk_jacobian(c, row, T, J);
        kin_svd(J, 6, n, sv, NULL, NULL);
        for (int j = 0; j < k; ++j) manip *= sv[j];
        row[n + 1] = sv[k - 1];
        row[n + 2] = manip;
    }
}

/* chain.evaluate_solutions: kin_evaluate_nosvd + kin_fill_singular. */
static inline int kin_evaluate(const kin_chain *c, const double *cands, int count, const double Tt[16], double tol_p,
                               double tol_o, double dedupe_tol, double *out) {
    const int kept = kin_evaluate_nosvd(c, cands, count, Tt, tol_p, tol_o, dedupe_tol, out);
    kin_fill_singular(c, out, kept);
    return kept;
}

/* chain.newton_ik without damping: pseudo-inverse Newton-Raphson on the full pose (the step
 * is numpy.linalg.lstsq's minimum-norm solution: singular values below eps * max(6, n) of the
 * largest dropped), steps longer than step_limit scaled down.  q (n) in/out; returns 1 when
 * both errors are <= tol; *iterations as newton_ik reports them. */
static inline int kin_newton(const kin_chain *c, double *q, const double Tt[16], double tol, int max_iter,
                             double step_limit, int *iterations) {
    const int n = c->n;
    const double rcond = 2.220446049250313e-16 * (n > 6 ? n : 6);
    double T[16], J[6 * KIN_MAX_JOINTS], e[6], dq[KIN_MAX_JOINTS], ep, eo;
    for (int it = 0; it < max_iter; ++it) {
        kin_fk_jacobian(c, q, T, J);
        kin_pose_error_vector(T, Tt, e);
        kin_pose_error(T, Tt, &ep, &eo);
        if (ep <= tol && eo <= tol) {
            *iterations = it;
            return 1;
        }
        kin_pinv_apply(J, 6, n, rcond, e, dq);
        double norm = 0.0;
        for (int j = 0; j < n; ++j) norm += dq[j] * dq[j];
        norm = sqrt(norm);
        const double scale = norm > step_limit ? step_limit / norm : 1.0;
        for (int j = 0; j < n; ++j) q[j] += norm > step_limit ? dq[j] * scale : dq[j];
    }
    kin_fk(c, q, T);
    kin_pose_error(T, Tt, &ep, &eo);
    *iterations = max_iter;
    return ep <= tol && eo <= tol;
}

#endif /* EDARM_KIN_CHAIN_H */
