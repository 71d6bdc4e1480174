/* softwrist's QP contract: a strictly convex QP with fixed H and A, warm-started.
 *
 *     minimise x'Hx/2 + f'x  s.t.  bl <= [x[0..ms-1]; A x] <= bu
 *
 * Fixed C shipped with softwrist (not generated). Semantics mirror DAQP's as used by
 * softwrist.control.qp.DaqpSolver: a solve gives the same (unique) minimiser. */
#ifndef SW_QP_H
#define SW_QP_H

#ifndef SW_REAL_DEFINED
#define SW_REAL_DEFINED
#ifdef SW_SINGLE
typedef float sw_real;
#else
typedef double sw_real;
#endif
#endif

#ifndef SW_QP_NMAX
#define SW_QP_NMAX 8 /* most variables of a problem */
#endif
#ifndef SW_QP_MMAX
#define SW_QP_MMAX 16 /* most constraints of a problem */
#endif
#ifndef SW_QP_PRIMAL_TOL
#define SW_QP_PRIMAL_TOL 1e-9 /* primal feasibility tolerance (DaqpSolver's primal_tol) */
#endif

#define SW_QP_INF 1e30 /* a bound with |b| >= SW_QP_INF is absent (the Python side's DAQP_INF) */

typedef enum {
    SW_QP_OPTIMAL = 1,      /* solved */
    SW_QP_ITER_LIMIT = -1,  /* iteration bound reached: x is the last primal iterate, flagged */
    SW_QP_INFEASIBLE = -2,  /* the constraints admit no point */
    SW_QP_NONFINITE = -3,   /* f or a bound is NaN or +-Inf where it must be finite */
    SW_QP_BAD_SETUP = -4    /* sizes beyond SW_QP_NMAX/MMAX, or H not positive definite */
} sw_qp_status_t;

/* Words of the solver's state: the DAQP workspace, problem and the arena it allocates from. */
#define SW_QP_WORDS                                                                            \
    (256 + 2 * (SW_QP_NMAX + 2) * (SW_QP_NMAX + 2) + 2 * SW_QP_NMAX * SW_QP_MMAX +            \
     10 * SW_QP_MMAX + 10 * SW_QP_NMAX + 64)

/* Fixed-size storage only (no heap): the factor of H, working set and iterates live in mem. */
typedef struct {
    double mem[SW_QP_WORDS];
} sw_qp_t;

/* n variables, m constraints of which the first ms are simple bounds on x[0..ms-1], the rest the
 * rows of A ((m - ms) x n, row-major); H n x n row-major, symmetric positive definite, factored
 * here once. H and A must outlive q. iter_limit bounds every solve. */
sw_qp_status_t sw_qp_setup(sw_qp_t *q, int n, int m, int ms, const sw_real *H, const sw_real *A,
                           int iter_limit);
/* minimise x'Hx/2 + f'x  s.t.  bl <= [x[0..ms-1]; A x] <= bu. Warm-starts from the last working
 * set. Writes x (n) and lam (m, DAQP's sign convention: lam > 0 upper bound active, < 0 lower
 * active) and *iterations on every return. */
sw_qp_status_t sw_qp_solve(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                           sw_real *x, sw_real *lam, int *iterations);
/* Forget the working set (the next solve starts from none). */
void sw_qp_cold(sw_qp_t *q);
#endif
