/* sw_qp: a bounded, non-recursive, heap-free dense QP solver for the exported controller.
 *
 * Solves   minimise x'Hx/2 + f'x   s.t.   bl <= [x[0..ms-1]; A x] <= bu
 * for a fixed strictly convex H (n x n) and A ((m - ms) x n) with the dual active-set method of
 * Goldfarb and Idnani (1983): H = L L' is factored once at setup, the working set is kept as
 * J = L^-T Q and the upper triangular R of L^-1 N = Q [R; 0] (N: the active normals), updated by
 * Givens rotations when a constraint is added or dropped. Every loop is bounded by SW_QP_NMAX,
 * SW_QP_MMAX or SW_QP_ITER_MAX; no function calls itself; all storage is in sw_qp_t.
 *
 * The semantics mirror DAQP's as used by softwrist.control.qp.DaqpSolver: the same minimiser,
 * the same multiplier convention (lam > 0: upper bound active, lam < 0: lower bound active),
 * bounds with |b| >= SW_QP_INF absent, a constraint with bu - bl <= SW_QP_EQ_TOL an equality.
 */
#ifndef SW_QP_H
#define SW_QP_H

/* In the library this header comes through softwrist.h, after sw_data.h: sw_real from
 * softwrist.h, SW_QP_NMAX / SW_QP_MMAX (the largest QP of the design) and SW_QP_PRIMAL_TOL (the
 * MPC settings' primal_tol) from sw_data.h, so every file sees one sw_qp_t. Built alone
 * (-DSW_QP_STANDALONE, softwrist.export.qp_solver), the sizes come from -D flags. */
#ifdef SW_QP_STANDALONE
#ifndef SW_REAL_DEFINED
#define SW_REAL_DEFINED
#ifdef SW_SINGLE
typedef float sw_real;
#else
typedef double sw_real;
#endif
#endif
#ifndef SW_QP_NMAX
#define SW_QP_NMAX 8
#endif
#ifndef SW_QP_MMAX
#define SW_QP_MMAX 16
#endif
#elif !defined(SW_REAL_DEFINED) || !defined(SW_QP_NMAX) || !defined(SW_QP_MMAX)
#error "include softwrist.h (sw_real; SW_QP_NMAX, SW_QP_MMAX from sw_data.h), not sw_qp.h"
#endif
/* Compile-time bound on the active-set iterations of one solve (iter_limit is clamped to it). */
#ifndef SW_QP_ITER_MAX
#define SW_QP_ITER_MAX 1000
#endif

#ifdef SW_SINGLE
#define SW_QP_INF 1e30f
#ifndef SW_QP_PRIMAL_TOL
#define SW_QP_PRIMAL_TOL 1e-5f /* largest accepted constraint violation, constraint units */
#endif
#ifndef SW_QP_EQ_TOL
#define SW_QP_EQ_TOL 1e-7f /* bu - bl at or below this: an equality */
#endif
#ifndef SW_QP_DEP_TOL
#define SW_QP_DEP_TOL 1e-6f /* |new normal off the active span|^2 / |normal|^2: dependent */
#endif
#else
#define SW_QP_INF 1e30
#ifndef SW_QP_PRIMAL_TOL
#define SW_QP_PRIMAL_TOL 1e-9
#endif
#ifndef SW_QP_EQ_TOL
#define SW_QP_EQ_TOL 1e-11
#endif
#ifndef SW_QP_DEP_TOL
#define SW_QP_DEP_TOL 1e-14
#endif
#endif

typedef enum {
    SW_QP_OPTIMAL = 1,      /* solved */
    SW_QP_ITER_LIMIT = -1,  /* iteration bound reached: x is the last primal iterate, flagged */
    SW_QP_INFEASIBLE = -2,  /* the constraints admit no point */
    SW_QP_NONFINITE = -3,   /* f or a bound is NaN or +-Inf where it must be finite */
    SW_QP_BAD_SETUP = -4    /* sizes beyond SW_QP_NMAX/MMAX, H not positive definite, H or A
                               not finite, or a solve on a solver whose setup failed */
} sw_qp_status_t;

typedef struct {
    const sw_real *H;                       /* n x n row-major (only read at setup) */
    const sw_real *A;                       /* (m - ms) x n row-major */
    int n, m, ms, iter_limit;
    unsigned ready;                         /* SW_QP_READY after a successful setup */
    sw_real J0[SW_QP_NMAX][SW_QP_NMAX];     /* L^-T (upper triangular) */
    sw_real J[SW_QP_NMAX][SW_QP_NMAX];      /* L^-T Q */
    sw_real R[SW_QP_NMAX][SW_QP_NMAX];      /* upper triangular, first nact columns used */
    sw_real u[SW_QP_NMAX];                  /* multipliers of the active normals (>= 0 unless eq) */
    int act[SW_QP_NMAX];                    /* active constraint indices, in R's column order */
    int side[SW_QP_NMAX];                   /* +1: upper side (normal a), -1: lower (normal -a) */
    int nact;                               /* number of active constraints (<= n) */
} sw_qp_t;

/* n variables, m constraints of which the first ms are simple bounds on x[0..ms-1], the rest the
   rows of A ((m - ms) x n, row-major); H n x n row-major, symmetric positive definite (its lower
   triangle is read), factored here once. H and A must outlive q. iter_limit bounds every solve
   (clamped to 1..SW_QP_ITER_MAX). */
sw_qp_status_t sw_qp_setup(sw_qp_t *q, int n, int m, int ms, const sw_real *H, const sw_real *A,
                           int iter_limit);
/* minimise x'Hx/2 + f'x  s.t.  bl <= [x[0..ms-1]; A x] <= bu. Warm-starts from the last working
   set. Writes x (n) and lam (m, DAQP's sign convention: lam > 0 upper bound active, < 0 lower
   active) and *iterations on every return. After a return other than SW_QP_OPTIMAL the working
   set is forgotten (the next solve starts cold), as DaqpSolver does. */
sw_qp_status_t sw_qp_solve(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                           sw_real *x, sw_real *lam, int *iterations);
void sw_qp_cold(sw_qp_t *q); /* forget the working set (the next solve starts from none) */

#endif /* SW_QP_H */
