/* SCHUNK LWA algebraic inverse kinematics (theta2 as the free parameter): the C port of
 * edarm.robots.schunk_lwa.LWASolver, formula for formula, so both return the same solutions.
 * See schunk_lwa.py for the method and the paper's equations. */
#include "kin_chain.h"

#define LWA_SINGULAR_EPS 1e-9
#define LWA_SINGULAR_EPS_THETA4 1e-6
#define LWA_MAX_CANDIDATES 8
#define DEG (KIN_PI / 180.0)

/* status codes (info[0]); the Python wrapper turns them into info["reason"] */
enum { LWA_OK = 0, LWA_WRIST_OUT_OF_REACH = 1, LWA_NO_THETA2 = 2, LWA_THETA2_OUTSIDE_LIMITS = 3, LWA_NOT_FINITE = 4 };

/* info layout: [0] status, [1] searched, [2] number of singular entries, [3..10] their codes (2, 4, 6) */
typedef struct {
    int status, searched, nsing, sing[8];
} lwa_info;

static void note_singular(lwa_info *info, int code) {
    if (info->nsing < 8) info->sing[info->nsing++] = code;
}

static int has_singular(const lwa_info *info, int code) {
    for (int i = 0; i < info->nsing; ++i)
        if (info->sing[i] == code) return 1;
    return 0;
}

static void wrist_point(const double *L, const double T[16], double pA[3]) {
    pA[0] = T[3] - L[3] * T[2];
    pA[1] = T[7] - L[3] * T[6];
    pA[2] = T[11] - L[3] * T[10] - L[0];
}

/* theta2_interval: returns 0 when no theta2 is solvable. */
static int theta2_interval(const double *L, const double pA[3], double C4, double *lo, double *hi) {
    const double K = L[1] + L[2] * C4;
    const double m = L[2] * sqrt(fmax(0.0, 1 - C4 * C4));
    const double z = pA[2];
    const double r2 = K * K + m * m;
    const double disc = r2 - z * z;
    if (r2 < 1e-18 || disc < -1e-12) return 0;
    const double root = m * sqrt(fmax(disc, 0.0));
    const double c_hi = fmin(1.0, (K * z + root) / r2);
    const double c_lo = fmax(-1.0, (K * z - root) / r2);
    *lo = acos(c_hi);
    *hi = acos(c_lo);
    return 1;
}

/* choose_theta2: 0 when the solvable set misses the joint limits. */
static int choose_theta2(const kin_chain *c, double lo, double hi, double current, double *best) {
    int found = 0;
    for (int k = 0; k < 2; ++k) {
        const double sgn = k == 0 ? 1.0 : -1.0;
        double a = sgn * lo, b = sgn * hi;
        if (b < a) {
            const double t = a;
            a = b;
            b = t;
        }
        a = fmax(a, c->qlo[1]);
        b = fmin(b, c->qhi[1]);
        if (a > b) continue;
        const double cand = fmin(fmax(current, a), b);
        if (!found || fabs(cand - current) < fabs(*best - current)) *best = cand;
        found = 1;
    }
    return found;
}

/* wrist: theta5..7 for the arm joints q4 (both theta6 signs, one when theta6 = 0); appends
 * full candidates (wrapped) to cands. */
static int wrist(const kin_chain *c, const double q4[4], const double T[16], double theta5_current, double *cands,
                 int count) {
    double A[16], P[16], Q[16];
    kin_link(c, 0, q4[0], P);
    for (int i = 1; i < 4; ++i) {
        kin_link(c, i, q4[i], A);
        kin_mul(P, A, Q);
        memcpy(P, Q, sizeof Q);
    }
    double M[9]; /* R04^T R */
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) M[3 * i + j] = P[i] * T[j] + P[4 + i] * T[4 + j] + P[8 + i] * T[8 + j];
    const double sb = hypot(M[2], M[5]);
    double w[2][3];
    int nw = 0;
    if (sb < LWA_SINGULAR_EPS) {
        const double b = M[8] > 0 ? 0.0 : KIN_PI;
        const double total = b == 0.0 ? atan2(M[3], M[0]) : atan2(-M[3], -M[0]);
        const double t5 = theta5_current;
        const double t7p = b == 0.0 ? total - t5 : t5 - total;
        w[0][0] = t5;
        w[0][1] = -b;
        w[0][2] = t7p + 90 * DEG;
        nw = 1;
    } else {
        for (int k = 0; k < 2; ++k) {
            const double sgn = k == 0 ? 1.0 : -1.0;
            const double b = atan2(sgn * sb, M[8]);
            const double sbs = sin(b);
            w[k][0] = atan2(M[5] / sbs, M[2] / sbs);
            w[k][1] = -b;
            w[k][2] = atan2(M[7] / sbs, -M[6] / sbs) + 90 * DEG;
        }
        nw = 2;
    }
    for (int k = 0; k < nw && count < LWA_MAX_CANDIDATES; ++k) {
        double *q = cands + 7 * count++;
        q[0] = kin_wrap(q4[0]);
        q[1] = kin_wrap(q4[1]);
        q[2] = kin_wrap(q4[2]);
        q[3] = kin_wrap(q4[3]);
        q[4] = kin_wrap(w[k][0]);
        q[5] = kin_wrap(w[k][1]);
        q[6] = kin_wrap(w[k][2]);
    }
    return count;
}

static int arm(const kin_chain *c, const double *L, const double pA[3], double t2, double t4, const double *qc,
               const double T[16], lwa_info *info, double *cands, int count) {
    const double C2 = cos(t2), S2 = sin(t2), C4 = cos(t4), S4 = sin(t4);
    double qs[2][3];
    int nq = 0;
    if (fabs(S2) < LWA_SINGULAR_EPS) {
        note_singular(info, 2);
        const double ang = atan2(pA[0] / (L[2] * S4), -pA[1] / (L[2] * S4));
        const double t1 = qc[0];
        qs[0][0] = t1;
        qs[0][1] = t2;
        qs[0][2] = ang - t1;
        nq = 1;
    } else {
        double C3 = (C2 * (L[2] * C4 + L[1]) - pA[2]) / (L[2] * S2 * S4);
        if (fabs(C3) > 1 + 1e-9) return count;
        C3 = fmax(-1.0, fmin(1.0, C3));
        const double s3 = sqrt(1 - C3 * C3);
        const double S3s[2] = {s3, -s3};
        for (int k = 0; k < (s3 == 0.0 ? 1 : 2); ++k) {
            const double S3 = S3s[k];
            const double u = L[2] * (C2 * C3 * S4 + C4 * S2) + L[1] * S2;
            const double w = L[2] * S3 * S4;
            const double S1 = u * pA[0] + w * pA[1];
            const double C1 = w * pA[0] - u * pA[1];
            qs[nq][0] = atan2(S1, C1);
            qs[nq][1] = t2;
            qs[nq][2] = atan2(S3, C3);
            ++nq;
        }
    }
    for (int k = 0; k < nq; ++k) {
        const double q4[4] = {qs[k][0], qs[k][1], qs[k][2], t4};
        count = wrist(c, q4, T, qc[4], cands, count);
    }
    return count;
}

static int theta4_singular(const kin_chain *c, const double *L, const double pA[3], double C4, const double *qc,
                           const double T[16], double *cands, int count) {
    const double t4 = C4 > 0 ? 0.0 : KIN_PI;
    const double reach = L[1] + L[2] * C4;
    if (fabs(reach) < 1e-12) return count;
    const double v[3] = {pA[0] / reach, pA[1] / reach, pA[2] / reach};
    const double rho = hypot(v[0], v[1]);
    for (int k = 0; k < 2; ++k) {
        const double sgn = k == 0 ? 1.0 : -1.0;
        const double t2 = atan2(sgn * rho, v[2]);
        const double S2 = sin(t2);
        const double t1 = fabs(S2) < LWA_SINGULAR_EPS ? qc[0] : atan2(v[0] / S2, -v[1] / S2);
        const double q4[4] = {t1, t2, qc[2], t4};
        count = wrist(c, q4, T, qc[4], cands, count);
    }
    return count;
}

/* LWASolver.solve without the singular values (kin_fill_singular); theta2 NaN: chosen near qc[1].  Returns the number of solution rows in out
 * (stride 7 + KIN_SOLUTION_EXTRA); *chosen_t2 NaN when none was chosen. */
static int solve(const kin_chain *c, const double *L, const double T[16], const double *qc, double theta2, double *out,
                 lwa_info *info, double *chosen_t2) {
    double pA[3], cands[7 * LWA_MAX_CANDIDATES];
    int count = 0;
    memset(info, 0, sizeof *info);
    *chosen_t2 = NAN;
    int finite = 1;
    for (int i = 0; i < 16; ++i) finite &= isfinite(T[i]) != 0;
    for (int i = 0; i < 7; ++i) finite &= isfinite(qc[i]) != 0;
    if (!finite) {
        info->status = LWA_NOT_FINITE;
        return 0;
    }
    wrist_point(L, T, pA);
    const double r2 = pA[0] * pA[0] + pA[1] * pA[1] + pA[2] * pA[2];
    double C4 = (r2 - L[1] * L[1] - L[2] * L[2]) / (2 * L[1] * L[2]);
    if (fabs(C4) > 1 + 1e-12) {
        info->status = LWA_WRIST_OUT_OF_REACH;
        return 0;
    }
    C4 = fmax(-1.0, fmin(1.0, C4));
    const double S4abs = sqrt(1 - C4 * C4);
    if (S4abs < LWA_SINGULAR_EPS_THETA4) {
        note_singular(info, 4);
        count = theta4_singular(c, L, pA, C4, qc, T, cands, count);
        if (count) *chosen_t2 = cands[1];
    } else {
        double lo, hi, t2 = 0.0;
        if (!theta2_interval(L, pA, C4, &lo, &hi)) {
            info->status = LWA_NO_THETA2;
            return 0;
        }
        if (isnan(theta2)) {
            if (!choose_theta2(c, lo, hi, qc[1], &t2)) {
                info->status = LWA_THETA2_OUTSIDE_LIMITS;
                return 0;
            }
        } else {
            t2 = theta2;
        }
        *chosen_t2 = t2;
        for (int k = 0; k < 2; ++k) {
            const double t4 = atan2(k == 0 ? S4abs : -S4abs, C4);
            count = arm(c, L, pA, t2, t4, qc, T, info, cands, count);
        }
    }
    static const int joints[2] = {1, 5}, codes[2] = {2, 6};
    for (int j = 0; j < 2; ++j) {
        int any = 0;
        for (int k = 0; k < count; ++k) any |= fabs(sin(cands[7 * k + joints[j]])) < LWA_SINGULAR_EPS;
        if (any && !has_singular(info, codes[j])) note_singular(info, codes[j]);
    }
    return kin_evaluate_nosvd(c, cands, count, T, 1e-8, 1e-8, 1e-6, out);
}

static int any_within(const double *out, int count) {
    for (int k = 0; k < count; ++k)
        if (out[k * (7 + KIN_SOLUTION_EXTRA) + 7] != 0.0) return 1;
    return 0;
}

/* LWASolver.solve_within_limits: if the theta2 near qc[1] gives no in-limit solution, try
 * `samples` theta2 values across each sign of the solvable interval, nearest first. */
static int solve_within_limits(const kin_chain *c, const double *L, const double T[16], const double *qc, int samples,
                               double *out, lwa_info *info, double *chosen_t2) {
    int count = solve(c, L, T, qc, NAN, out, info, chosen_t2);
    if (any_within(out, count) || info->status != LWA_OK) return count;
    const int first = count;
    double pA[3], lo, hi;
    wrist_point(L, T, pA);
    const double r2 = pA[0] * pA[0] + pA[1] * pA[1] + pA[2] * pA[2];
    const double C4 = fmax(-1.0, fmin(1.0, (r2 - L[1] * L[1] - L[2] * L[2]) / (2 * L[1] * L[2])));
    if (!theta2_interval(L, pA, C4, &lo, &hi)) return count;
    if (samples < 1) samples = 1;
    if (samples > 64) samples = 64;
    double grid[128], dist[128];
    int order[128], n = 0;
    const double step = samples > 1 ? (hi - lo) / (samples - 1) : 0.0;
    for (int s = 0; s < 2; ++s)
        for (int i = 0; i < samples; ++i) {
            /* numpy.linspace: i * step + lo, the last point exactly hi */
            double g = (i == samples - 1 && samples > 1) ? hi : (step == 0.0 ? lo : i * step + lo);
            if (s) g = -g;
            if (g >= c->qlo[1] && g <= c->qhi[1]) {
                grid[n] = g;
                dist[n] = fabs(g - qc[1]);
                order[n] = n;
                ++n;
            }
        }
    for (int i = 1; i < n; ++i) { /* stable insertion sort by distance */
        const int o = order[i];
        int j = i - 1;
        while (j >= 0 && dist[order[j]] > dist[o]) {
            order[j + 1] = order[j];
            --j;
        }
        order[j + 1] = o;
    }
    double trial[LWA_MAX_CANDIDATES * (7 + KIN_SOLUTION_EXTRA)], trial_t2;
    lwa_info trial_info;
    for (int i = 0; i < n; ++i) {
        const int got = solve(c, L, T, qc, grid[order[i]], trial, &trial_info, &trial_t2);
        if (any_within(trial, got)) {
            memcpy(out, trial, (size_t)got * (7 + KIN_SOLUTION_EXTRA) * sizeof(double));
            *info = trial_info;
            info->searched = 1;
            *chosen_t2 = trial_t2;
            return got;
        }
    }
    return first;
}

/* Exported.  L = (L1, L2, L3, L4); out: LWA_MAX_CANDIDATES rows of 7 + 5; info: 11 ints;
 * theta2: NaN for "near qc[1]"; within_limits != 0: solve_within_limits with `samples`. */
int lwa_solve(const kin_chain *c, const double *L, const double *T, const double *qc, double theta2, int within_limits,
              int samples, double *out, int *info, double *chosen_t2) {
    lwa_info li;
    const int n = within_limits ? solve_within_limits(c, L, T, qc, samples, out, &li, chosen_t2)
                                : solve(c, L, T, qc, theta2, out, &li, chosen_t2);
    kin_fill_singular(c, out, n);
    info[0] = li.status;
    info[1] = li.searched;
    info[2] = li.nsing;
    for (int i = 0; i < 8; ++i) info[3 + i] = li.sing[i];
    return n;
}

/* Many poses in one call (solve_within_limits each): counts[k] solutions of pose k at
 * out + k * LWA_MAX_CANDIDATES rows; info 11 ints and chosen_t2 one double per pose. */
void lwa_solve_batch(const kin_chain *c, const double *L, const double *Ts, const double *qcs, int count, int samples,
                     double *out, int *counts, int *info, double *chosen_t2) {
    for (int k = 0; k < count; ++k)
        counts[k] =
            lwa_solve(c, L, Ts + 16 * k, qcs + 7 * k, NAN, 1, samples,
                      out + (size_t)k * LWA_MAX_CANDIDATES * (7 + KIN_SOLUTION_EXTRA), info + 11 * k, chosen_t2 + k);
}
