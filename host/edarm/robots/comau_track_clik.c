/* Two-stage CLIK for the COMAU SMART-3 S on its track, regulation to a pose: the compiled
 * twin of ComauTrackClik.solve_batch in comau_track.py (same law, same stop test, same
 * restarts; the Python module documents the method and tests compare the two).
 *
 * Differences of implementation only:
 *   - the damped least-squares inverse is J^T (J J^T + lambda^2 I)^-1 (Cholesky) instead of
 *     the SVD form V S/(S^2+lambda^2) U^T; they are the same matrix whenever lambda > 0 or J
 *     has full row rank, which the damping rule guarantees (sigma_min < epsilon => lambda > 0);
 *   - sigma_min comes from the smallest eigenvalue of J J^T (cyclic Jacobi).
 * Frames are 3x4 (rotation | origin), row-major.  No heap, no globals: thread-safe.
 */
#include <math.h>
#include <stddef.h>

#define NJ 7      /* joints: track + 6 revolute */
#define NP 5      /* stage-1 joints q1..q5 */
#define NT 4      /* stage-1 task: wrist point (3) + the a^T z5 constraint */
#define MAX_STALL 4096
#define PI 3.14159265358979323846

typedef struct {
    double a[NJ], cos_alpha[NJ], sin_alpha[NJ], d[NJ], offset[NJ];
    double track_lo, track_hi;   /* prismatic joint 1 range (m) */
    double d7;                   /* wrist point p' = p - d7 a */
    double Kp, ko, kc, epsilon, lambda_max, dt;
    double tol;                  /* stop test: position (m) and orientation (rad) error */
    int max_iter, restarts, stall_iter, centre_track;
} ComauClikParams;

typedef double Frame[12];

static void dh_frames(const ComauClikParams *p, const double *q, Frame F[NJ + 1])
{
    for (int k = 0; k < 12; ++k) F[0][k] = (k % 5 == 0) ? 1.0 : 0.0;   /* identity 3x4 */
    for (int i = 0; i < NJ; ++i) {
        const double th = p->offset[i] + (i == 0 ? 0.0 : q[i]);
        const double d = p->d[i] + (i == 0 ? q[0] : 0.0);
        const double ct = cos(th), st = sin(th), ca = p->cos_alpha[i], sa = p->sin_alpha[i];
        const double A[12] = {ct, -st * ca, st * sa, p->a[i] * ct,
                              st, ct * ca, -ct * sa, p->a[i] * st,
                              0.0, sa, ca, d};
        const double *R = F[i];
        double *o = F[i + 1];
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 4; ++c) {
                double s = R[4 * r] * A[c] + R[4 * r + 1] * A[4 + c] + R[4 * r + 2] * A[8 + c];
                o[4 * r + c] = (c == 3) ? s + R[4 * r + 3] : s;
            }
        }
    }
}

static inline double col(const Frame f, int c, int r) { return f[4 * r + c]; }

static inline void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static inline double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/* Position error (m) and rotation angle (rad) between frame f and a 4x4 row-major target. */
static void pose_error(const Frame f, const double *T, double *ep, double *eo)
{
    double dp[3], dR[9];
    for (int r = 0; r < 3; ++r) dp[r] = f[4 * r + 3] - T[4 * r + 3];
    *ep = sqrt(dot3(dp, dp));
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            dR[3 * r + c] = f[r] * T[c] + f[4 + r] * T[4 + c] + f[8 + r] * T[8 + c];   /* R^T Rt */
    const double sx = dR[7] - dR[5], sy = dR[2] - dR[6], sz = dR[3] - dR[1];
    const double s = 0.5 * sqrt(sx * sx + sy * sy + sz * sz);
    const double c = 0.5 * (dR[0] + dR[4] + dR[8] - 1.0);
    *eo = atan2(s, c);
}

/* Smallest eigenvalue of a symmetric n x n matrix (n <= 6), cyclic Jacobi; A is destroyed.
 * All eigenvalues are left on the diagonal; returns the smallest. */
static double jacobi_min_eig(double *A, int n)
{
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
                for (int k = 0; k < n; ++k) {            /* rows/cols p and q */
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
static void chol_factor4(double M[16])
{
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
static int chol_positive4(double M[16])
{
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
static void chol_solve4(const double L[16], const double b[4], double y[4])
{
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
    double L[16];        /* Cholesky factor of J J^T + lambda^2 I */
    double sigma_min, lambda;
} Dls;

static void dls_factor(const ComauClikParams *p, Dls *s)
{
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
        s->sigma_min = p->epsilon;   /* a lower bound: sigma_min >= epsilon */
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
static void dls_apply(const Dls *s, const double b[NT], double x[NP])
{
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
static void clik_step(const ComauClikParams *p, const Frame F[NJ + 1], const double *T, int use_centring,
                      double e_c, int track_locked, double qdot[NJ], double *sigma_min)
{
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
    if (use_centring) {                      /* + kc (I - J# J) Jc^T e_c with Jc = (1, 0, 0, 0, 0) */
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
static void clik_step_in_range(const ComauClikParams *p, const double *q, const Frame F[NJ + 1], const double *T,
                               int use_centring, double e_c, double qdot[NJ], double *sigma_min)
{
    clik_step(p, F, T, use_centring, e_c, 0, qdot, sigma_min);
    const int locked = (q[0] <= p->track_lo + 1e-12 && qdot[0] < 0.0) || (q[0] >= p->track_hi - 1e-12 && qdot[0] > 0.0);
    if (locked) clik_step(p, F, T, use_centring, e_c, 1, qdot, sigma_min);
}

/* Restart sample j of pose k, attempt a (>= 1): uniform in [lo, hi) from a counter-based
 * generator (SplitMix64 finaliser), so a pose's restarts do not depend on the others. */
static unsigned long long mix64(unsigned long long z)
{
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}

static double restart_value(unsigned long long key, long k, int a, int j, double lo, double hi)
{
    const unsigned long long counter = (((unsigned long long)k * 256ULL + (unsigned long long)a) * 8ULL) + (unsigned long long)j;
    const double u = (double)(mix64(key + counter * 0x9E3779B97F4A7C15ULL) >> 11) * (1.0 / 9007199254740992.0);
    return lo + u * (hi - lo);
}

static double wrap_angle(double x)
{
    const double two_pi = 2.0 * PI;
    double m = fmod(PI - x, two_pi);
    if (m != 0.0) {
        if (m < 0.0) m += two_pi;
    } else {
        m = 0.0;
    }
    return PI - m;
}

/* One CLIK step for tests: joint velocities at q toward T (centring error e_c if use_centring). */
unsigned long long comau_clik_mix64(unsigned long long z) { return mix64(z); }

int comau_clik_step(const ComauClikParams *p, const double *q, const double *T, int use_centring, double e_c,
                    double *qdot, double *sigma_min)
{
    Frame F[NJ + 1];
    dh_frames(p, q, F);
    clik_step_in_range(p, q, F, T, use_centring, e_c, qdot, sigma_min);
    return 0;
}

/* Regulate every seed to its target.  targets: n 4x4 row-major; seeds: n x 7; qlim: 7 x 2
 * (restart samples); seed_key: mix64 of the user's seed.  Out: q (n x 7), done (n), iters (n,
 * total over attempts).  Returns 0, or -1 on bad parameters (nothing written). */
int comau_clik_solve(const ComauClikParams *p, long n, const double *targets, const double *seeds,
                     const double *qlim, unsigned long long seed_key, double *q_out, unsigned char *done,
                     long *iters)
{
    if (p->stall_iter < 1 || p->stall_iter > MAX_STALL || p->max_iter < 0 || p->restarts < 0 || p->restarts > 255 ||
        n < 0)
        return -1;
    const double centre = 0.5 * (p->track_lo + p->track_hi);
    double hist[MAX_STALL];
    for (long k = 0; k < n; ++k) {
        const double *T = targets + 16 * k;
        double q[NJ];
        long total = 0;
        int ok = 0;
        for (int j = 0; j < NJ; ++j) q[j] = seeds[NJ * k + j];
        for (int attempt = 0; attempt <= p->restarts && !ok; ++attempt) {
            if (attempt)
                for (int j = 0; j < NJ; ++j) q[j] = restart_value(seed_key, k, attempt, j, qlim[2 * j], qlim[2 * j + 1]);
            int centring = p->centre_track, since = 0;
            for (int it = 0; it <= p->max_iter; ++it) {
                Frame F[NJ + 1];
                double ep, eo;
                dh_frames(p, q, F);
                pose_error(F[NJ], T, &ep, &eo);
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
                    centring = 0;      /* the centring keeps the error from falling: drop it */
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
                clik_step_in_range(p, q, (const Frame *)F, T, centring, e_c, qdot, &smin);
                for (int j = 0; j < NJ; ++j) q[j] += p->dt * qdot[j];
                for (int j = 1; j < NJ; ++j) q[j] = wrap_angle(q[j]);
                q[0] = q[0] < p->track_lo ? p->track_lo : (q[0] > p->track_hi ? p->track_hi : q[0]);
            }
        }
        for (int j = 0; j < NJ; ++j) q_out[NJ * k + j] = q[j];
        done[k] = (unsigned char)ok;
        iters[k] = total;
    }
    return 0;
}

/* What a planner needs about solutions q (n x 7): pose error to the targets, whether q is
 * inside the limits (qlim: 7 x 2), and sigma_min / manipulability of the 6 x 7 geometric
 * Jacobian at the tool.  out: n x 5 (ep, eo, sigma_min, manipulability, within_limits). */
int comau_clik_evaluate(const ComauClikParams *p, long n, const double *q_all, const double *targets,
                        const double *qlim, double *out)
{
    for (long k = 0; k < n; ++k) {
        const double *q = q_all + NJ * k;
        Frame F[NJ + 1];
        dh_frames(p, q, F);
        double ep, eo;
        pose_error(F[NJ], targets + 16 * k, &ep, &eo);
        double J[6][NJ];
        const double pt[3] = {F[NJ][3], F[NJ][7], F[NJ][11]};
        for (int i = 0; i < NJ; ++i) {
            const double zi[3] = {col(F[i], 2, 0), col(F[i], 2, 1), col(F[i], 2, 2)};
            if (i == 0) {
                for (int r = 0; r < 3; ++r) {
                    J[r][0] = zi[r];
                    J[3 + r][0] = 0.0;
                }
                continue;
            }
            const double arm[3] = {pt[0] - F[i][3], pt[1] - F[i][7], pt[2] - F[i][11]};
            double c[3];
            cross(zi, arm, c);
            for (int r = 0; r < 3; ++r) {
                J[r][i] = c[r];
                J[3 + r][i] = zi[r];
            }
        }
        double M[36];
        for (int i = 0; i < 6; ++i)
            for (int j = 0; j < 6; ++j) {
                double t = 0.0;
                for (int c = 0; c < NJ; ++c) t += J[i][c] * J[j][c];
                M[6 * i + j] = t;
            }
        const double emin = jacobi_min_eig(M, 6);
        double prod = 1.0;
        for (int i = 0; i < 6; ++i) prod *= sqrt(M[6 * i + i] > 0.0 ? M[6 * i + i] : 0.0);
        int inside = 1;
        for (int j = 0; j < NJ; ++j)
            if (q[j] < qlim[2 * j] - 1e-9 || q[j] > qlim[2 * j + 1] + 1e-9) inside = 0;
        double *o = out + 5 * k;
        o[0] = ep;
        o[1] = eo;
        o[2] = sqrt(emin > 0.0 ? emin : 0.0);
        o[3] = prod;
        o[4] = inside;
    }
    return 0;
}
