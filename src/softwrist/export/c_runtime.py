"""C sources shared by every exported design: the static arena DAQP allocates from, and the
warm-started QP wrapper that mirrors :class:`~softwrist.control.qp.DaqpSolver`.

DAQP's setup allocates its workspace with ``malloc``/``calloc``. The exported library compiles
DAQP with ``-include sw_daqp_alloc.h``, which routes those calls to a bump allocator over an
array inside the controller struct (blocks freed in any order are reclaimed from the top), so
the library needs no heap: all of its memory is the struct the caller owns.
"""

from __future__ import annotations

__all__ = ["ALLOC_H", "ARENA_C", "QP_C", "QP_H"]

ALLOC_H = r"""/* Routes DAQP's heap calls to the controller's static arena (sw_arena.c). */
#ifndef SW_DAQP_ALLOC_H
#define SW_DAQP_ALLOC_H
#include <stdlib.h>
void *sw_daqp_malloc(size_t n);
void *sw_daqp_calloc(size_t n, size_t size);
void sw_daqp_free(void *p);
#define malloc(n) sw_daqp_malloc(n)
#define calloc(n, s) sw_daqp_calloc(n, s)
#define free(p) sw_daqp_free(p)
#endif
"""

QP_H = r"""/* A warm-started DAQP problem with fixed H and A (softwrist's DaqpSolver, in C). */
#ifndef SW_QP_H
#define SW_QP_H
#include <stddef.h>
#include "api.h"

typedef struct {
    unsigned char *base; /* the arena's memory */
    size_t size;         /* its size [bytes] */
    size_t top;          /* bytes in use */
    size_t peak;         /* high-water mark [bytes] */
} sw_arena;

void sw_arena_init(sw_arena *a, void *memory, size_t size);
void sw_arena_use(sw_arena *a);

typedef struct {
    DAQPWorkspace work;
    DAQPProblem qp;
    int *sense_cold; /* m zeros: an empty working set */
    c_float *x;      /* solution, n */
    c_float *lam;    /* multipliers, m */
} sw_qp;

int sw_qp_setup(sw_qp *s, int n, int m, int ms, const c_float *H, c_float *f, const c_float *A,
                c_float *bupper, c_float *blower, int *sense_cold, c_float *x, c_float *lam,
                c_float primal_tol, int iter_limit);
void sw_qp_update(sw_qp *s, c_float *f, c_float *bupper, c_float *blower);
void sw_qp_reset_warm_start(sw_qp *s);
int sw_qp_solve(sw_qp *s, int *iterations);
#endif
"""

ARENA_C = r"""/* A static arena for DAQP: blocks [header | payload | footer], 8-byte aligned. */
#include "sw_qp.h"

#define SW_ALIGN ((size_t)8)
#define SW_HDR ((size_t)16)
#define SW_FTR ((size_t)8)

static sw_arena *sw_current = NULL;

void sw_arena_init(sw_arena *a, void *memory, size_t size)
{
    a->base = (unsigned char *)memory;
    a->size = size;
    a->top = 0;
    a->peak = 0;
}

void sw_arena_use(sw_arena *a) { sw_current = a; }

void *sw_daqp_malloc(size_t n)
{
    sw_arena *a = sw_current;
    size_t need = ((n + SW_ALIGN - 1) / SW_ALIGN) * SW_ALIGN + SW_HDR + SW_FTR;
    unsigned char *block;
    if (a == NULL || need > a->size - a->top) return NULL;
    block = a->base + a->top;
    ((size_t *)(void *)block)[0] = need;
    ((size_t *)(void *)block)[1] = 1u;
    *(size_t *)(void *)(block + need - SW_FTR) = need;
    a->top += need;
    if (a->top > a->peak) a->peak = a->top;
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
    sw_arena *a = sw_current;
    if (p == NULL || a == NULL) return;
    ((size_t *)(void *)((unsigned char *)p - SW_HDR))[1] = 0u;
    while (a->top > 0) { /* reclaim every free block at the top */
        size_t size = *(size_t *)(void *)(a->base + a->top - SW_FTR);
        if (((size_t *)(void *)(a->base + a->top - size))[1] != 0u) break;
        a->top -= size;
    }
}
"""

QP_C = r"""/* The DAQP calls of softwrist.control.qp.DaqpSolver: setup, update, solve. */
#include "sw_qp.h"
#include "utils.h"

int sw_qp_setup(sw_qp *s, int n, int m, int ms, const c_float *H, c_float *f, const c_float *A,
                c_float *bupper, c_float *blower, int *sense_cold, c_float *x, c_float *lam,
                c_float primal_tol, int iter_limit)
{
    c_float setup_time = 0;
    int i, flag;
    unsigned char *w = (unsigned char *)&s->work;
    for (i = 0; i < (int)sizeof(s->work); i++) w[i] = 0;
    for (i = 0; i < m; i++) sense_cold[i] = 0;
    s->sense_cold = sense_cold;
    s->x = x;
    s->lam = lam;
    allocate_daqp_settings(&s->work);
    if (s->work.settings == NULL) return -100;
    s->qp.n = n;
    s->qp.m = m;
    s->qp.ms = ms;
    s->qp.H = (c_float *)H; /* DAQP reads H and A, never writes them */
    s->qp.f = f;
    s->qp.A = m > ms ? (c_float *)A : NULL;
    s->qp.bupper = bupper;
    s->qp.blower = blower;
    s->qp.sense = sense_cold;
    s->qp.break_points = NULL;
    s->qp.nh = 0;
    s->qp.problem_type = 0;
    flag = setup_daqp_main(&s->qp, &s->work, &setup_time, 0);
    if (flag < 0) return flag;
    s->work.settings->primal_tol = primal_tol;
    s->work.settings->iter_limit = iter_limit;
    return 0;
}

void sw_qp_update(sw_qp *s, c_float *f, c_float *bupper, c_float *blower)
{
    s->qp.f = f;
    s->qp.bupper = bupper;
    s->qp.blower = blower;
    daqp_update_ldp(DAQP_UPDATE_v + DAQP_UPDATE_d, &s->work, &s->qp);
}

void sw_qp_reset_warm_start(sw_qp *s)
{
    int i;
    for (i = 0; i < s->qp.m; i++) s->sense_cold[i] = 0;
    s->qp.sense = s->sense_cold;
    daqp_update_ldp(DAQP_UPDATE_sense, &s->work, &s->qp);
}

int sw_qp_solve(sw_qp *s, int *iterations)
{
    DAQPResult res;
    res.x = s->x;
    res.lam = s->lam;
    res.fval = 0;
    res.soft_slack = 0;
    res.exitflag = 0;
    res.iter = 0;
    res.nodes = 0;
    res.solve_time = 0;
    res.setup_time = 0;
    daqp_solve(&res, &s->work);
    if (iterations != NULL) *iterations = res.iter;
    if (res.exitflag <= 0) sw_qp_reset_warm_start(s);
    return res.exitflag;
}
"""
