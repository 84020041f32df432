/* Two-stage CLIK for the COMAU SMART-3 S on its track, regulation to a pose: the compiled
 * twin of ComauTrackClik.solve_batch in comau_track.py (same law, same stop test, same
 * restart samples; the Python module documents the method and tests compare the two).
 * The chain (DH FK, pose error, angle wrap, solution evaluation) is kin_chain.h's.
 *
 * Differences of implementation only:
 *   - the damped least-squares inverse is J^T (J J^T + lambda^2 I)^-1 (Cholesky) instead of
 *     the SVD form V S/(S^2+lambda^2) U^T; they are the same matrix whenever lambda > 0 or J
 *     has full row rank, which the damping rule guarantees (sigma_min < epsilon => lambda > 0);
 *   - sigma_min comes from the smallest eigenvalue of J J^T (cyclic Jacobi), and only inside
 *     the singular region (outside it there is no damping to compute).
 * No heap, no globals: thread-safe.
 */
#include "kin_chain.h"

#define NJ 7 /* joints: track + 6 revolute */
#define NP 5 /* stage-1 joints q1..q5 */
#define NT 4 /* stage-1 task: wrist point (3) + the a^T z5 constraint */
#define MAX_STALL 4096

/* Mirror of comau_track._Params. */
typedef struct {
    double d7; /* wrist point p' = p - d7 a */
    double Kp, ko, kc, epsilon, lambda_max, dt;
    double tol; /* stop test: position (m) and orientation (rad) error */
    int max_iter, restarts, stall_iter, centre_track;
} ComauClikParams;

typedef double Frame[16]; /* row-major 4x4, as kin_fk_all writes them */

static inline double col(const Frame f, int c, int r) { return f[4 * r + c]; }

static inline void cross(const double a[3], const double b[3], double out[3]) {
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static inline double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* Smallest eigenvalue of a symmetric n x n matrix (n <= 6), cyclic Jacobi; A is destroyed.
 * All eigenvalues are left on the diagonal; returns the smallest. */
static double jacobi_min_eig(double *A, int n) {
    for (int sweep = 0; sweep < 30; ++sweep) {
        double off = 0.0, diag = 0.0;
        for (int i = 0; i < n; ++i) {
            diag += A[i * n + i] * A[i * n + i];
            for (int j = i + 1; j < n; ++j) off += A[i * n + j] * A[i * n + j];
        }
        if (off <= 1e-32 * diag || off == 0.0) break;
        for (int p = 0; p < n; ++p) {
            for (int q = p + 1; q < n; ++q) {
                const double apq = A[p * n + q];
                if (apq == 0.0) continue;
                const double theta = (A[q * n + q] - A[p * n + p]) / (2.0 * apq);
                const double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                const double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < n; ++k) { /* rows/cols p and q */
                    const double akp = A[k * n + p], akq = A[k * n + q];
                    A[k * n + p] = c * akp - s * akq;
                    A[k * n + q] = s * akp + c * akq;
                }
                for (int k = 0; k < n; ++k) {
                    const double apk = A[p * n + k], aqk = A[q * n + k];
                    A[p * n + k] = c * apk - s * aqk;
                    A[q * n + k] = s * apk + c * aqk;
                }
            }
        }
    }
    double m = A[0];
    for (int i = 1; i < n; ++i) m = A[i * n + i] < m ? A[i * n + i] : m;
    return m;
}

/* Cholesky factor (lower, in place) of the SPD 4x4 matrix M. */
static void chol_factor4(double M[16]) {
    for (int j = 0; j < NT; ++j) {
        double s = M[j * 4 + j];
        for (int k = 0; k < j; ++k) s -= M[j * 4 + k] * M[j * 4 + k];
        const double l = sqrt(s > 1e-300 ? s : 1e-300);
        M[j * 4 + j] = l;
        for (int i = j + 1; i < NT; ++i) {
            double t = M[i * 4 + j];
            for (int k = 0; k < j; ++k) t -= M[i * 4 + k] * M[j * 4 + k];
            M[i * 4 + j] = t / l;
        }
    }
}

/* Whether the symmetric 4x4 M is positive definite (Cholesky succeeds); M is destroyed. */
static int chol_positive4(double M[16]) {
    for (int j = 0; j < NT; ++j) {
        double s = M[j * 4 + j];
        for (int k = 0; k < j; ++k) s -= M[j * 4 + k] * M[j * 4 + k];
        if (!(s > 0.0)) return 0;
        const double l = sqrt(s);
        M[j * 4 + j] = l;
        for (int i = j + 1; i < NT; ++i) {
            double t = M[i * 4 + j];
            for (int k = 0; k < j; ++k) t -= M[i * 4 + k] * M[j * 4 + k];
            M[i * 4 + j] = t / l;
        }
    }
    return 1;
}

/* Solve L L^T y = b with the factor of chol_factor4. */
static void chol_solve4(const double L[16], const double b[4], double y[4]) {
    double z[4];
    for (int i = 0; i < NT; ++i) {
        double t = b[i];
        for (int k = 0; k < i; ++k) t -= L[i * 4 + k] * z[k];
        z[i] = t / L[i * 4 + i];
    }
    for (int i = NT - 1; i >= 0; --i) {
        double t = z[i];
        for (int k = i + 1; k < NT; ++k) t -= L[k * 4 + i] * y[k];
        y[i] = t / L[i * 4 + i];
    }
}

/* The factored damped system of one stage-1 Jacobian. */
typedef struct {
    double J[NT][NP];
    double L[16]; /* Cholesky factor of J J^T + lambda^2 I */
    double sigma_min, lambda;
} Dls;

static void dls_factor(const ComauClikParams *p, Dls *s) {
    double E[16];
    for (int i = 0; i < NT; ++i)
        for (int j = 0; j < NT; ++j) {
            double t = 0.0;
            for (int k = 0; k < NP; ++k) t += s->J[i][k] * s->J[j][k];
            s->L[i * 4 + j] = E[i * 4 + j] = t;
        }
    /* Outside the singular region (J J^T - eps^2 I positive definite) there is no damping
     * and sigma_min only matters as a figure: skip the eigenvalue iteration there. */
    double S[16];
    for (int k = 0; k < 16; ++k) S[k] = s->L[k];
    for (int i = 0; i < NT; ++i) S[i * 4 + i] -= p->epsilon * p->epsilon;
    if (chol_positive4(S)) {
        s->sigma_min = p->epsilon; /* a lower bound: sigma_min >= epsilon */
        s->lambda = 0.0;
        chol_factor4(s->L);
        return;
    }
    const double e = jacobi_min_eig(E, NT);
    s->sigma_min = sqrt(e > 0.0 ? e : 0.0);
    double lam2 = 0.0;
    if (p->lambda_max > 0.0 && s->sigma_min < p->epsilon) {
        const double r = s->sigma_min / p->epsilon;
        lam2 = (1.0 - r * r) * p->lambda_max * p->lambda_max;
    }
    s->lambda = sqrt(lam2);
    for (int i = 0; i < NT; ++i) s->L[i * 4 + i] += lam2;
    chol_factor4(s->L);
}

/* x = J# b  (J# = J^T (J J^T + lambda^2 I)^-1). */
static void dls_apply(const Dls *s, const double b[NT], double x[NP]) {
    double y[4];
    chol_solve4(s->L, b, y);
    for (int k = 0; k < NP; ++k) {
        double t = 0.0;
        for (int i = 0; i < NT; ++i) t += s->J[i][k] * y[i];
        x[k] = t;
    }
}

/* Joint velocities toward the 4x4 target T; centring: e_c for the track-centring task
 * (0: none).  track_locked: column 1 taken out of the stage-1 Jacobian. */
static void clik_step(const ComauClikParams *p, const Frame F[NJ + 1], const double *T, int use_centring, double e_c,
                      int track_locked, double qdot[NJ], double *sigma_min) {
    const double a_d[3] = {T[2], T[6], T[10]};
    const double s_d[3] = {T[1], T[5], T[9]};
    const double pw[3] = {F[6][3], F[6][7], F[6][11]};
    double z[NJ][3], o[NJ][3];
    for (int i = 0; i < NJ; ++i)
        for (int r = 0; r < 3; ++r) {
            z[i][r] = col(F[i], 2, r);
            o[i][r] = col(F[i], 3, r);
        }
    Dls s;
    double v[NT];
    for (int r = 0; r < 3; ++r) {
        s.J[r][0] = track_locked ? 0.0 : z[0][r];
        v[r] = p->Kp * ((T[4 * r + 3] - p->d7 * a_d[r]) - pw[r]);
    }
    s.J[3][0] = 0.0;
    v[3] = p->Kp * (0.0 - dot3(a_d, z[5]));
    for (int i = 1; i < NP; ++i) {
        double arm[3], c[3], cz[3];
        for (int r = 0; r < 3; ++r) arm[r] = pw[r] - o[i][r];
        cross(z[i], arm, c);
        cross(z[i], z[5], cz);
        for (int r = 0; r < 3; ++r) s.J[r][i] = c[r];
        s.J[3][i] = dot3(a_d, cz);
    }
    dls_factor(p, &s);
    dls_apply(&s, v, qdot);
    if (use_centring) { /* + kc (I - J# J) Jc^T e_c with Jc = (1, 0, 0, 0, 0) */
        double w[NP] = {e_c, 0.0, 0.0, 0.0, 0.0}, Jw[NT], back[NP];
        for (int i = 0; i < NT; ++i) Jw[i] = s.J[i][0] * e_c;
        dls_apply(&s, Jw, back);
        for (int k = 0; k < NP; ++k) qdot[k] += p->kc * (w[k] - back[k]);
    }
    *sigma_min = s.sigma_min;
    const double sv[3] = {col(F[NJ], 1, 0), col(F[NJ], 1, 1), col(F[NJ], 1, 2)};
    const double av[3] = {col(F[NJ], 2, 0), col(F[NJ], 2, 1), col(F[NJ], 2, 2)};
    for (int k = 5; k < NJ; ++k) {
        double cs[3], ca[3];
        cross(z[k], sv, cs);
        cross(z[k], av, ca);
        qdot[k] = p->ko * (dot3(cs, s_d) + dot3(ca, a_d));
    }
}

/* clik_step with the track's end stops: redone without the track when it would push on one. */
static void clik_step_in_range(const kin_chain *c, const ComauClikParams *p, const double *q, const Frame F[NJ + 1],
                               const double *T, int use_centring, double e_c, double qdot[NJ], double *sigma_min) {
    clik_step(p, F, T, use_centring, e_c, 0, qdot, sigma_min);
    const int locked = (q[0] <= c->qlo[0] + 1e-12 && qdot[0] < 0.0) || (q[0] >= c->qhi[0] - 1e-12 && qdot[0] > 0.0);
    if (locked) clik_step(p, F, T, use_centring, e_c, 1, qdot, sigma_min);
}

/* Restart sample j of pose k, attempt a (>= 1): uniform in [lo, hi) from a counter-based
 * generator (SplitMix64 finaliser), so a pose's restarts do not depend on the others. */
static unsigned long long mix64(unsigned long long z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double restart_value(unsigned long long key, long k, int a, int j, double lo, double hi) {
    const unsigned long long counter =
        (((unsigned long long)k * 256ULL + (unsigned long long)a) * 8ULL) + (unsigned long long)j;
    const double u = (double)(mix64(key + counter * 0x9E3779B97F4A7C15ULL) >> 11) * (1.0 / 9007199254740992.0);
    return lo + u * (hi - lo);
}

static int chain_ok(const kin_chain *c) {
    return c->n == NJ && !c->modified && c->prismatic[0] && c->base_is_identity && c->tool_is_identity;
}

unsigned long long comau_clik_mix64(unsigned long long z) { return mix64(z); }

/* One CLIK step (for the tests): joint velocities at q toward T, centring error e_c if
 * use_centring.  Returns -1 for a chain this solver is not written for. */
int comau_clik_step(const kin_chain *c, const ComauClikParams *p, const double *q, const double *T, int use_centring,
                    double e_c, double *qdot, double *sigma_min) {
    if (!chain_ok(c)) return -1;
    Frame F[NJ + 1];
    kin_fk_all(c, q, &F[0][0]);
    clik_step_in_range(c, p, q, (const Frame *)F, T, use_centring, e_c, qdot, sigma_min);
    return 0;
}

/* Regulate every seed to its target.  targets: n 4x4 row-major; seeds: n x 7; seed_key:
 * mix64 of the user's seed (restart samples uniform in the chain's limits).  Out: q (n x 7),
 * done (n), iters (n, total over attempts).  Returns 0, or -1 on bad parameters or a chain
 * this solver is not written for (nothing written). */
int comau_clik_solve(const kin_chain *c, const ComauClikParams *p, long n, const double *targets, const double *seeds,
                     unsigned long long seed_key, double *q_out, unsigned char *done, long *iters) {
    if (!chain_ok(c) || p->stall_iter < 1 || p->stall_iter > MAX_STALL || p->max_iter < 0 || p->restarts < 0 ||
        p->restarts > 255 || n < 0)
        return -1;
    const double centre = 0.5 * (c->qlo[0] + c->qhi[0]);
    double hist[MAX_STALL];
    for (long k = 0; k < n; ++k) {
        const double *T = targets + 16 * k;
        double q[NJ];
        long total = 0;
        int ok = 0;
        for (int j = 0; j < NJ; ++j) q[j] = seeds[NJ * k + j];
        for (int attempt = 0; attempt <= p->restarts && !ok; ++attempt) {
            if (attempt)
                for (int j = 0; j < NJ; ++j) q[j] = restart_value(seed_key, k, attempt, j, c->qlo[j], c->qhi[j]);
            int centring = p->centre_track, since = 0;
            for (int it = 0; it <= p->max_iter; ++it) {
                Frame F[NJ + 1];
                double ep, eo;
                kin_fk_all(c, q, &F[0][0]);
                kin_pose_error(F[NJ], T, &ep, &eo);
                if (ep <= p->tol && eo <= p->tol) {
                    ok = 1;
                    total += it;
                    break;
                }
                const double err = ep > eo ? ep : eo;
                const int slot = it % p->stall_iter;
                if (it - since >= p->stall_iter && err > 0.5 * hist[slot]) {
                    if (!centring) {
                        total += it;
                        break;
                    }
                    centring = 0; /* the centring keeps the error from falling: drop it */
                    since = it;
                }
                if (it == p->max_iter) {
                    total += p->max_iter;
                    break;
                }
                hist[slot] = err;
                double e_c = 0.0;
                if (centring) {
                    /* the damped projector is not exact: the centring fades out below 1e-3 of error */
                    double fade = err / 1e-3;
                    fade = fade < 0.0 ? 0.0 : (fade > 1.0 ? 1.0 : fade);
                    e_c = fade * (centre - q[0]);
                }
                double qdot[NJ], smin;
                clik_step_in_range(c, p, q, (const Frame *)F, T, centring, e_c, qdot, &smin);
                for (int j = 0; j < NJ; ++j) q[j] += p->dt * qdot[j];
                for (int j = 1; j < NJ; ++j) q[j] = kin_wrap(q[j]);
                q[0] = q[0] < c->qlo[0] ? c->qlo[0] : (q[0] > c->qhi[0] ? c->qhi[0] : q[0]);
            }
        }
        for (int j = 0; j < NJ; ++j) q_out[NJ * k + j] = q[j];
        done[k] = (unsigned char)ok;
        iters[k] = total;
    }
    return 0;
}

/* chain.evaluate_solutions of one solution q (kin_evaluate): a row q, within_limits,
 * sigma_min, manipulability, position error, orientation error; returns 1, or 0 when q
 * misses the target by more than the tolerances. */
int comau_clik_evaluate(const kin_chain *c, const double *q, const double *T, double tol, double *row) {
    return kin_evaluate(c, q, 1, T, tol, tol, 1e-6, row);
}
