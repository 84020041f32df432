/* The shared chain code of kin_chain.h behind a C ABI (edarm.robots.native.ChainLib): batch FK,
 * FK + Jacobian, singular values and solution evaluation for any SerialChain. */
#include "kin_chain.h"

void kin_export_fk(const kin_chain *c, const double *Q, int count, double *T) {
    for (int i = 0; i < count; ++i) kin_fk(c, Q + i * c->n, T + 16 * i);
}

void kin_export_fk_jacobian(const kin_chain *c, const double *Q, int count, double *T, double *J) {
    for (int i = 0; i < count; ++i) kin_fk_jacobian(c, Q + i * c->n, T + 16 * i, J + 6 * c->n * i);
}

void kin_export_singular_values(const double *J, int count, int m, int n, double *out) {
    const int k = m < n ? m : n;
    for (int i = 0; i < count; ++i) kin_svd(J + i * m * n, m, n, out + i * k, 0, 0);
}

/* Full thin SVD of one matrix (tests hold it to numpy.linalg.svd). */
void kin_export_svd(const double *A, int m, int n, double *s, double *U, double *V) { kin_svd(A, m, n, s, U, V); }

void kin_export_pinv_apply(const double *A, int m, int n, double rcond, const double *e, double *x) {
    kin_pinv_apply(A, m, n, rcond, e, x);
}

double kin_export_dls_apply(const double *A, int m, int n, double epsilon, double lambda_max, const double *e,
                            double *x, double *lambda) {
    return kin_dls_apply(A, m, n, epsilon, lambda_max, e, x, lambda);
}

int kin_export_evaluate(const kin_chain *c, const double *cands, int count, const double *Tt, double tol_p,
                        double tol_o, double dedupe_tol, double *out) {
    return kin_evaluate(c, cands, count, Tt, tol_p, tol_o, dedupe_tol, out);
}

void kin_export_wrap(const double *x, int count, double *out) {
    for (int i = 0; i < count; ++i) out[i] = kin_wrap(x[i]);
}

/* chain.newton_ik (no damping) + evaluate_solutions of its answer, one seed per target:
 * Ts (count x 16), seeds (count x n); out rows (count x (n + 5)); ok[k] 1 when target k was
 * reached and its solution row written; iterations[k]. */
void kin_export_newton(const kin_chain *c, const double *Ts, const double *seeds, int count, double tol, int max_iter,
                       double step_limit, double *out, int *ok, int *iterations) {
    const int n = c->n;
    for (int k = 0; k < count; ++k) {
        double q[KIN_MAX_JOINTS];
        memcpy(q, seeds + k * n, n * sizeof(double));
        const int done = kin_newton(c, q, Ts + 16 * k, tol, max_iter, step_limit, iterations + k);
        ok[k] = done ? kin_evaluate(c, q, 1, Ts + 16 * k, tol, tol, 1e-6, out + k * (n + KIN_SOLUTION_EXTRA)) : 0;
    }
}
