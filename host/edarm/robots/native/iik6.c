/* 6-DOF modular arm, iterative inverse kinematics by sign change + bisection: the C port of
 * edarm.robots.iik6.IIK6Solver.solve_batch, step for step (scan, extremum split, bisection,
 * secant, slow-bracket bisection, degenerate roots, completion, Gauss-Newton polish, limits,
 * dedupe), so both return the same solutions.  See iik6.py for the method.
 *
 * The arithmetic is numpy's too (same operations in the same order, libm's atan2/sin/cos as
 * numpy calls them), so the root scan sees the same signs even where the error function only
 * touches zero (double roots). */
#include <stdlib.h>

#include "kin_chain.h"

#define DEG (KIN_PI / 180.0)
#define IIK_STRIDE (6 + KIN_SOLUTION_EXTRA)

typedef struct {
    double l1, l2, l3, l4, l5;
} iik_params;

/* ||E||(theta1) on theta2 branch b (0 or 1) given cos/sin theta1; theta2 out when asked. */
static double err_cs(const iik_params *p, double c1, double s1, const double D[3], const double E[3], int b,
                     double *theta2) {
    const double ux = D[0] - p->l2 * c1, uy = D[1] - p->l2 * s1, uz = D[2] - p->l1;
    const double vx = E[0] - D[0], vy = E[1] - D[1], vz = E[2] - D[2];
    const double wx = uy * vz - uz * vy, wy = uz * vx - ux * vz, wz = ux * vy - uy * vx;
    const double num = c1 * wx + s1 * wy;
    const double sgn = b ? -1.0 : 1.0;
    const double t2 = atan2(sgn * num, sgn * wz);
    const double c2 = cos(t2), s2 = sin(t2);
    if (theta2) *theta2 = t2;
    const double ex = ux - p->l3 * c1 * c2, ey = uy - p->l3 * s1 * c2, ez = uz + p->l3 * s2;
    return ex * ex + ey * ey + ez * ez - p->l4 * p->l4;
}

static double err(const iik_params *p, double t1, const double D[3], const double E[3], int b, double *theta2) {
    return err_cs(p, cos(t1), sin(t1), D, E, b, theta2);
}

static double sign_of(double x) { /* numpy.sign: -1, 0, 1, NaN */
    return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x));
}

typedef struct {
    double lo, hi, flo;
    int b;
} bracket;

static void bisect(const iik_params *p, bracket *br, const double D[3], const double E[3], int iters) {
    for (int it = 0; it < iters; ++it) {
        const double mid = 0.5 * (br->lo + br->hi);
        const double fm = err(p, mid, D, E, br->b, 0);
        if (sign_of(fm) == sign_of(br->flo)) {
            br->lo = mid;
            br->flo = fm;
        } else {
            br->hi = mid;
        }
    }
}

static double secant(const iik_params *p, const bracket *br, const double D[3], const double E[3]) {
    double x0 = br->lo, f0 = br->flo, x1 = br->hi, f1 = err(p, br->hi, D, E, br->b, 0);
    for (int s = 0; s < 3; ++s) {
        double x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
        if (!isfinite(x2)) x2 = x1; /* converged: f equal */
        x0 = x1;
        f0 = f1;
        x1 = x2;
        f1 = err(p, x1, D, E, br->b, 0);
    }
    return x1;
}

static double golden_extremum(const iik_params *p, double a, double b, const double D[3], const double E[3], int br,
                              double sg) {
    const double g = (sqrt(5.0) - 1) / 2;
    for (int it = 0; it < 24; ++it) {
        const double c = b - g * (b - a), d = a + g * (b - a);
        const double fc = err(p, c, D, E, br, 0), fd = err(p, d, D, E, br, 0);
        if (sg * fc < sg * fd) b = d;
        else a = c;
    }
    return 0.5 * (a + b);
}

typedef struct {
    double t1, t2;
} root;

/* IIK6Solver._roots for one pose: returns the number of (theta1, theta2) roots in out. */
static int find_roots(const iik_params *p, int n, int bisect_iters, const double *grid, const double D[3],
                      const double E[3], double *f, bracket *brs, root *out, int max_out) {
    const double scale = p->l4 * p->l4;
    const double *g = grid, *gc = grid + (n + 1), *gs = grid + 2 * (n + 1);
    for (int b = 0; b < 2; ++b)
        for (int i = 0; i <= n; ++i) f[b * (n + 1) + i] = err_cs(p, gc[i], gs[i], D, E, b, 0);
    int nb = 0;
    for (int b = 0; b < 2; ++b) { /* sign changes (numpy.nonzero order: branch, then index) */
        const double *fb = f + b * (n + 1);
        for (int i = 0; i < n; ++i)
            if (sign_of(fb[i]) * sign_of(fb[i + 1]) <= 0) {
                brs[nb].lo = g[i];
                brs[nb].hi = g[i + 1];
                brs[nb].b = b;
                ++nb;
            }
    }
    /* local minima of |f| without a sign change: split at the extremum (left halves, then right) */
    int ns = 0, nt = 0;
    double *split_t = f + 2 * (n + 1), *split_lo = split_t + 2 * n, *split_hi = split_lo + 2 * n;
    int *split_b = (int *)(split_hi + 2 * n);
    root tangent[64];
    for (int b = 0; b < 2; ++b) {
        const double *fb = f + b * (n + 1);
        for (int k = 1; k < n; ++k) {
            const double sk = sign_of(fb[k]);
            if (!(sign_of(fb[k - 1]) == sk && sk == sign_of(fb[k + 1]) && fabs(fb[k]) <= fabs(fb[k - 1]) &&
                  fabs(fb[k]) <= fabs(fb[k + 1])))
                continue;
            const double t = golden_extremum(p, g[k - 1], g[k + 1], D, E, b, sk);
            double t2;
            const double fe = err(p, t, D, E, b, &t2);
            const int split = sign_of(fe) != sk;
            if (split) {
                split_t[ns] = t;
                split_lo[ns] = g[k - 1];
                split_hi[ns] = g[k + 1];
                split_b[ns] = b;
                ++ns;
            } else if (fabs(fe) < 1e-10 * scale && nt < 64) { /* a tangent (double) root */
                tangent[nt].t1 = t;
                tangent[nt].t2 = t2;
                ++nt;
            }
        }
    }
    for (int s = 0; s < ns; ++s) {
        brs[nb].lo = split_lo[s];
        brs[nb].hi = split_t[s];
        brs[nb].b = split_b[s];
        ++nb;
    }
    for (int s = 0; s < ns; ++s) {
        brs[nb].lo = split_t[s];
        brs[nb].hi = split_hi[s];
        brs[nb].b = split_b[s];
        ++nb;
    }
    int count = 0;
    for (int i = 0; i < nb; ++i) {
        bracket *br = brs + i;
        br->flo = err(p, br->lo, D, E, br->b, 0);
        bisect(p, br, D, E, bisect_iters);
        double t1 = secant(p, br, D, E), t2;
        double fr = err(p, t1, D, E, br->b, &t2);
        if (!(fabs(fr) < 1e-9 * scale)) { /* theta2(theta1) turns steeply: finish by bisection */
            bracket slow = *br;
            bisect(p, &slow, D, E, 36);
            t1 = 0.5 * (slow.lo + slow.hi);
            fr = err(p, t1, D, E, br->b, &t2);
        }
        if (fabs(fr) < 1e-9 * scale && count < max_out) { /* else: a branch discontinuity, not a root */
            out[count].t1 = t1;
            out[count].t2 = t2;
            ++count;
        }
    }
    for (int i = 0; i < nt && count < max_out; ++i) out[count++] = tangent[i];
    return count;
}

/* IIK6Solver._degenerate_roots for one pose (appends to out). */
static int degenerate_roots(const iik_params *p, const double D[3], const double E[3], root *out, int count,
                            int max_out) {
    const double near = 1e-6;
    const double v[3] = {E[0] - D[0], E[1] - D[1], E[2] - D[2]};
    const double rhs = (D[0] * v[1] - D[1] * v[0]) / p->l2;
    const double R = hypot(v[0], v[1]);
    if (R < 1e-12 || fabs(rhs) > R) return count;
    const double phi = atan2(v[0], v[1]);
    const double ac = acos(rhs / R);
    const double t1s[2] = {-phi + ac, -phi - ac};
    for (int i = 0; i < 2; ++i) {
        const double t1 = t1s[i], c1 = cos(t1), s1 = sin(t1);
        const double u[3] = {D[0] - p->l2 * c1, D[1] - p->l2 * s1, D[2] - p->l1};
        const double w[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
        const double wn = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        if (fabs(c1 * w[0] + s1 * w[1]) > near * fmax(1.0, wn)) continue;
        const double k = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + p->l3 * p->l3 - p->l4 * p->l4) / (2 * p->l3);
        const double alpha = c1 * u[0] + s1 * u[1], beta = -u[2];
        const double Rz = hypot(alpha, beta);
        if (Rz < 1e-12 || fabs(k) > Rz * (1 + 1e-9)) continue;
        const double psi = atan2(beta, alpha), delta = acos(fmax(-1.0, fmin(1.0, k / Rz)));
        const double t2s[2] = {psi + delta, psi - delta};
        for (int j = 0; j < 2 && count < max_out; ++j) {
            out[count].t1 = t1;
            out[count].t2 = t2s[j];
            ++count;
        }
    }
    return count;
}

static void mul3(const double A[9], const double B[9], double C[9]) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) C[3 * i + j] = A[3 * i] * B[j] + A[3 * i + 1] * B[3 + j] + A[3 * i + 2] * B[6 + j];
}

/* IIK6Solver._complete for one root: the two arm configurations (one when theta3 is free). */
static int complete(const kin_chain *c, const iik_params *p, const root *r, const double T[16], double theta3_free,
                    double q_out[2][6]) {
    double A0[16], A1[16], A[16], F[16], P4[16], tmp[16];
    kin_link(c, 0, r->t1, A0);
    kin_link(c, 1, r->t2, A1);
    kin_mul(A0, A1, F);
    /* RF = F[:3,:3] Rx(-90deg): columns F0, -F2, F1 */
    double RF[9];
    for (int i = 0; i < 3; ++i) {
        RF[3 * i] = F[4 * i];
        RF[3 * i + 1] = -F[4 * i + 2];
        RF[3 * i + 2] = F[4 * i + 1];
    }
    const double D[3] = {T[3] + p->l5 * T[2], T[7] + p->l5 * T[6], T[11] + p->l5 * T[10]};
    const double dv[3] = {D[0] - F[3], D[1] - F[7], D[2] - F[11]};
    double P[3];
    for (int i = 0; i < 3; ++i) P[i] = RF[i] * dv[0] + RF[3 + i] * dv[1] + RF[6 + i] * dv[2];
    const double c4 = fmax(-1.0, fmin(1.0, (P[2] - p->l3) / p->l4));
    const double rho = hypot(P[0], P[1]);
    const int free3 = rho < 1e-12;
    for (int k = 0; k < 2; ++k) {
        const double sgn = k == 0 ? 1.0 : -1.0;
        double *q = q_out[k];
        q[0] = r->t1;
        q[1] = r->t2;
        q[2] = free3 ? theta3_free : atan2(sgn * P[1], sgn * P[0]);
        q[3] = atan2(sgn * rho / p->l4, c4);
        memcpy(P4, F, sizeof F);
        for (int i = 2; i < 4; ++i) {
            kin_link(c, i, q[i], A);
            kin_mul(P4, A, tmp);
            memcpy(P4, tmp, sizeof tmp);
        }
        double R04t[9], Rt[9], Mr[9];
        for (int i = 0; i < 3; ++i)
            for (int j = 0; j < 3; ++j) {
                R04t[3 * i + j] = P4[4 * j + i];
                Rt[3 * i + j] = T[4 * i + j];
            }
        mul3(R04t, Rt, Mr);
        const double psi = atan2(-Mr[2], Mr[5]); /* psi = theta5 + 90 deg */
        const double cz = cos(psi), sz = sin(psi);
        /* N = Rx(-90)^T Rz(psi)^T Mr: N[1][0] = -Mr[2][0], N[0][0] = cz Mr00 + sz Mr10 */
        const double n10 = 0.0 * Mr[0] + 0.0 * Mr[3] + -1.0 * Mr[6];
        const double n00 = cz * Mr[0] + sz * Mr[3] + 0.0 * Mr[6];
        q[4] = psi - 90 * DEG;
        q[5] = atan2(n10, n00);
        for (int j = 0; j < 6; ++j) q[j] = kin_wrap(q[j]);
    }
    return free3 ? 1 : 2;
}

/* IIK6Solver._polish for one candidate. */
static void polish(const kin_chain *c, double q[6], const double Tt[16]) {
    for (int step = 0; step < 10; ++step) {
        double T[16], J[36], e[6], dq[6], ep, eo;
        kin_fk_jacobian(c, q, T, J);
        kin_pose_error(T, Tt, &ep, &eo);
        const double m = fmax(ep, eo);
        if (!(m > 1e-13 && m < 1e-3)) return;
        kin_pose_error_vector(T, Tt, e);
        kin_pinv_apply(J, 6, 6, 1e-10, e, dq);
        for (int j = 0; j < 6; ++j) q[j] += dq[j];
    }
}

#define IIK_MAX_ROOTS 64

/* One pose: rows of 6 + 5 into out (at most max_out); *nroots the root count.  Returns the
 * solution count, or -1 when more than max_out distinct solutions exist (the caller falls
 * back to the numpy solver for that pose), or -2 when out of memory. */
static int solve_one(const kin_chain *c, const iik_params *p, int n, int bisect_iters, const double *grid,
                     const double T[16], const double *q_prev, double tol, double *out, int max_out, int *nroots,
                     double *work) {
    const double E[3] = {T[3], T[7], T[11]};
    const double D[3] = {E[0] + p->l5 * T[2], E[1] + p->l5 * T[6], E[2] + p->l5 * T[10]};
    root roots[IIK_MAX_ROOTS];
    bracket *brs = (bracket *)(work + 2 * (n + 1) + 7 * n);
    int nr = find_roots(p, n, bisect_iters, grid, D, E, work, brs, roots, IIK_MAX_ROOTS);
    nr = degenerate_roots(p, D, E, roots, nr, IIK_MAX_ROOTS);
    *nroots = nr;
    if (nr >= IIK_MAX_ROOTS) return -1; /* more than this solver keeps: numpy takes the pose */
    const double free3 = q_prev ? q_prev[2] : 0.0;
    double cand[2 * IIK_MAX_ROOTS][6];
    int branch_count[IIK_MAX_ROOTS];
    for (int i = 0; i < nr; ++i) {
        double qq[2][6];
        branch_count[i] = complete(c, p, roots + i, T, free3, qq);
        memcpy(cand[i], qq[0], sizeof qq[0]);
        memcpy(cand[IIK_MAX_ROOTS + i], qq[1], sizeof qq[1]);
    }
    int kept = 0;
    for (int pass = 0; pass < 2; ++pass) /* the + branch of every root, then the - branch */
        for (int i = 0; i < nr; ++i) {
            if (pass == 1 && branch_count[i] < 2) continue;
            double q[6], Tq[16], ep, eo;
            memcpy(q, cand[pass * IIK_MAX_ROOTS + i], sizeof q);
            polish(c, q, T);
            kin_wrap_into_limits(c, q);
            kin_fk(c, q, Tq);
            kin_pose_error(Tq, T, &ep, &eo);
            if (!(ep <= tol && eo <= tol)) continue;
            int dup = 0;
            for (int j = 0; j < kept && !dup; ++j) dup = kin_wrapped_distance(q, out + j * IIK_STRIDE, 6) < 1e-6;
            if (dup) continue;
            if (kept == max_out) return -1;
            double *row = out + kept * IIK_STRIDE;
            memcpy(row, q, sizeof q);
            row[6] = kin_within_limits(c, q, 1e-9) ? 1.0 : 0.0;
            row[9] = ep;
            row[10] = eo;
            ++kept;
        }
    kin_fill_singular(c, out, kept);
    return kept;
}

/* Workspace doubles for scan_points n: f (2(n+1)), split arrays (7n), brackets (6n of 4). */
static size_t work_size(int n) {
    return (size_t)(2 * (n + 1) + 7 * n) + (size_t)6 * n * (sizeof(bracket) / sizeof(double) + 1);
}

/* Exported.  params = (l1, l2, l3, l4, l5); n scan points, bisect_iters; grid = (n+1) theta1 values, then their cos, then
 * their sin; Ts (count x 16); q_prev (count x 6) or NULL; out (count x max_out rows of 11);
 * counts and nroots per pose.  Returns 0, or -2 when out of memory. */
int iik6_solve_batch(const kin_chain *c, const double *params, int n, int bisect_iters, const double *grid,
                     const double *Ts, const double *q_prev, int count, double tol, double *out, int max_out,
                     int *counts, int *nroots) {
    const iik_params p = {params[0], params[1], params[2], params[3], params[4]};
    double *work = (double *)malloc(work_size(n) * sizeof(double));
    if (!work) return -2;
    for (int k = 0; k < count; ++k)
        counts[k] = solve_one(c, &p, n, bisect_iters, grid, Ts + 16 * k, q_prev ? q_prev + 6 * k : 0, tol,
                              out + (size_t)k * max_out * IIK_STRIDE, max_out, nroots + k, work);
    free(work);
    return 0;
}
