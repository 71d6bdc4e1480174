/* The QP contract (sw_qp.h) over DAQP: the calls of softwrist.control.qp.DaqpSolver (setup,
 * update, warm-started solve). DAQP allocates its workspace in sw_qp_setup only, from an arena
 * inside the sw_qp_t: the arena being set up is the one file-scope pointer here, set for the
 * duration of setup_daqp_main and cleared after it (solves allocate nothing). */
#include "softwrist.h"
#include "api.h"
#include "utils.h"

#define SW_ALIGN ((size_t)8)
#define SW_HDR ((size_t)16)
#define SW_FTR ((size_t)8)

typedef struct {
    unsigned char *base; /* the arena's memory */
    size_t size;         /* its size [bytes] */
    size_t top;          /* bytes in use */
} sw_arena;

typedef struct {
    DAQPWorkspace work;
    DAQPProblem qp;
    int sense_cold[SW_QP_MMAX]; /* zeros: an empty working set */
    sw_real f0[SW_QP_NMAX], bu0[SW_QP_MMAX], bl0[SW_QP_MMAX];
    int ready;
    sw_arena arena;
    double heap[1]; /* the rest of sw_qp_t.mem */
} sw_qp_daqp;

/* sw_qp_daqp fits in sw_qp_t with room for the arena (a negative size fails to compile) */
typedef char sw_qp_fits[(sizeof(sw_qp_daqp) + 1024 <= sizeof(sw_qp_t)) ? 1 : -1];

/* DAQP's c_float is sw_real (-DDAQP_SINGLE_PRECISION with -DSW_SINGLE) */
typedef char sw_same_real[(sizeof(c_float) == sizeof(sw_real)) ? 1 : -1];

static sw_arena *sw_setup_arena = NULL;

static sw_qp_daqp *sw_state(sw_qp_t *q) { return (sw_qp_daqp *)(void *)q->mem; }

void *sw_daqp_malloc(size_t n)
{
    sw_arena *a = sw_setup_arena;
    size_t need = ((n + SW_ALIGN - 1) / SW_ALIGN) * SW_ALIGN + SW_HDR + SW_FTR;
    unsigned char *block;
    if (a == NULL || need > a->size - a->top) return NULL;
    block = a->base + a->top;
    ((size_t *)(void *)block)[0] = need;
    ((size_t *)(void *)block)[1] = 1u;
    *(size_t *)(void *)(block + need - SW_FTR) = need;
    a->top += need;
    return block + SW_HDR;
}

void *sw_daqp_calloc(size_t n, size_t size)
{
    size_t i, total = n * size;
    unsigned char *p;
    if (size != 0 && total / size != n) return NULL;
    p = (unsigned char *)sw_daqp_malloc(total);
    if (p != NULL)
        for (i = 0; i < total; i++) p[i] = 0;
    return p;
}

void sw_daqp_free(void *p)
{
    sw_arena *a = sw_setup_arena;
    if (p == NULL || a == NULL) return;
    ((size_t *)(void *)((unsigned char *)p - SW_HDR))[1] = 0u;
    while (a->top > 0) { /* reclaim every free block at the top */
        size_t size = *(size_t *)(void *)(a->base + a->top - SW_FTR);
        if (((size_t *)(void *)(a->base + a->top - size))[1] != 0u) break;
        a->top -= size;
    }
}

sw_qp_status_t sw_qp_setup(sw_qp_t *q, int n, int m, int ms, const sw_real *H, const sw_real *A,
                           int iter_limit)
{
    sw_qp_daqp *s;
    c_float setup_time = 0;
    int i, flag;
    unsigned char *w;
    if (q == NULL) return SW_QP_BAD_SETUP;
    s = sw_state(q);
    w = (unsigned char *)s;
    for (i = 0; i < (int)sizeof(*s); i++) w[i] = 0;
    if (n < 1 || n > SW_QP_NMAX || m < 0 || m > SW_QP_MMAX || ms < 0 || ms > m || ms > n ||
        H == NULL || (m > ms && A == NULL) || iter_limit < 1)
        return SW_QP_BAD_SETUP;
    s->arena.base = (unsigned char *)s->heap;
    s->arena.size = sizeof(sw_qp_t) - (size_t)((unsigned char *)s->heap - (unsigned char *)q);
    s->arena.top = 0;
    for (i = 0; i < m; i++) {
        s->bu0[i] = (sw_real)SW_QP_INF;
        s->bl0[i] = (sw_real)-SW_QP_INF;
    }
    s->qp.n = n;
    s->qp.m = m;
    s->qp.ms = ms;
    s->qp.H = (c_float *)H; /* DAQP reads H and A, never writes them */
    s->qp.f = s->f0;
    s->qp.A = m > ms ? (c_float *)A : NULL;
    s->qp.bupper = s->bu0;
    s->qp.blower = s->bl0;
    s->qp.sense = s->sense_cold;
    s->qp.break_points = NULL;
    s->qp.nh = 0;
    s->qp.problem_type = 0;
    sw_setup_arena = &s->arena;
    allocate_daqp_settings(&s->work);
    flag = s->work.settings == NULL ? -1 : setup_daqp_main(&s->qp, &s->work, &setup_time, 0);
    sw_setup_arena = NULL;
    if (flag < 0) return SW_QP_BAD_SETUP;
    s->work.settings->primal_tol = (c_float)SW_QP_PRIMAL_TOL;
    s->work.settings->iter_limit = iter_limit;
    s->ready = 1;
    return SW_QP_OPTIMAL;
}

void sw_qp_cold(sw_qp_t *q)
{
    sw_qp_daqp *s = sw_state(q);
    int i;
    if (!s->ready) return;
    for (i = 0; i < s->qp.m; i++) s->sense_cold[i] = 0;
    s->qp.sense = s->sense_cold;
    daqp_update_ldp(DAQP_UPDATE_sense, &s->work, &s->qp);
}

static int sw_finite(const sw_real *v, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (!(v[i] - v[i] == 0)) return 0; /* NaN and +-Inf give NaN */
    return 1;
}

static int sw_bounds_ok(const sw_real *b, int n)
{
    int i;
    for (i = 0; i < n; i++)
        if (b[i] != b[i]) return 0; /* NaN; +-Inf is an absent bound */
    return 1;
}

sw_qp_status_t sw_qp_solve(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                           sw_real *x, sw_real *lam, int *iterations)
{
    sw_qp_daqp *s = sw_state(q);
    DAQPResult res;
    int i;
    if (iterations != NULL) *iterations = 0;
    if (!s->ready) {
        for (i = 0; i < SW_QP_NMAX; i++) x[i] = 0;
        return SW_QP_BAD_SETUP;
    }
    if (!sw_finite(f, s->qp.n) || !sw_bounds_ok(bu, s->qp.m) || !sw_bounds_ok(bl, s->qp.m)) {
        for (i = 0; i < s->qp.n; i++) x[i] = 0;
        for (i = 0; i < s->qp.m; i++) lam[i] = 0;
        return SW_QP_NONFINITE;
    }
    s->qp.f = (c_float *)f; /* DAQP reads f and the bounds, never writes them */
    s->qp.bupper = (c_float *)bu;
    s->qp.blower = (c_float *)bl;
    daqp_update_ldp(DAQP_UPDATE_v + DAQP_UPDATE_d, &s->work, &s->qp);
    res.x = x;
    res.lam = lam;
    res.fval = 0;
    res.soft_slack = 0;
    res.exitflag = 0;
    res.iter = 0;
    res.nodes = 0;
    res.solve_time = 0;
    res.setup_time = 0;
    daqp_solve(&res, &s->work);
    if (iterations != NULL) *iterations = res.iter;
    if (res.exitflag <= 0) sw_qp_cold(q);
    if (res.exitflag > 0) return SW_QP_OPTIMAL;
    if (res.exitflag == DAQP_EXIT_ITERLIMIT) return SW_QP_ITER_LIMIT;
    if (res.exitflag == DAQP_EXIT_INFEASIBLE) return SW_QP_INFEASIBLE;
    return SW_QP_BAD_SETUP;
}
