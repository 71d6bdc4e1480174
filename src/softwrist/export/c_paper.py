"""C source of the paper design's step (the Python it mirrors is named at each function).

``PlanarAdapter.update`` -> :c:func:`sw_update`: the frame projected on the bending plane and
differenced, the outer MPC (``IDMPC.step`` / ``LinearMPC.step_in_place``, non-estimated) when
due, the feedback linearisation (``IDMPC.generalized_force``) and the tendon allocation
(``TendonAllocator.allocate_xy`` with its DAQP fallbacks), then the travel
``x = B^T (a_pose e) + F / k_t`` at the design's pose policy (``PlanarAdapter._pose``; the
default, the reference, is given every step by :c:func:`sw_set_pose`). The arithmetic is
written in the order the Python evaluates it. The ``SW_POSE_*`` values are the indices of
:data:`~softwrist.control.planar_adapter.POSE_POLICIES`.
"""

from __future__ import annotations

__all__ = ["CONTROLLER_C", "HEADER_API"]

HEADER_API = r"""
#define SW_OK 0
#define SW_STATUS_OUTER 1        /* the outer MPC ran at this update */
#define SW_STATUS_QP_FAILED 2    /* the MPC QP failed: the last MV is held (du = 0) */
#define SW_STATUS_UNREACHABLE 4  /* the tendon limits made the wanted force unreachable */
#define SW_STATUS_RANGE 8        /* |alpha| beyond the inertia series' range (2 rad) */
#define SW_STATUS_BAD_INPUT 16   /* a non-finite frame or reference: nothing was updated */
#define SW_STATUS_STALE_REF 32   /* the outer MPC ran on a reference not set since its last run */
#define SW_STATUS_STALE_POSE 64  /* SW_POSE reference: the pose was not set since the last update */
#define SW_ERR_SETUP (-1)        /* sw_init: DAQP rejected a problem or the arena is too small */
/* SW_POSE (sw_data.h): where the travel x = B^T (a_pose e) + F / k_t takes a_pose */
#define SW_POSE_ESTIMATED 0      /* the measured angle */
#define SW_POSE_PREDICTED 1      /* the outer step's prediction a0 + a0' tau + v tau^2 / 2 */
#define SW_POSE_REFERENCE 2      /* the reference now (sw_set_pose before each sw_update) */

typedef struct {
    double t_exposure; /* exposure time of the frame [s] */
    c_float u[2];      /* measured curvature (ux, uy) [rad] */
} sw_frame;

typedef struct {
    c_float tensions[SW_NT]; /* tendon tensions [N] */
    c_float travel[SW_NT];   /* tendon travel [m] */
    c_float u_est[2];        /* the controller's curvature estimate [rad] */
    c_float v[2];            /* virtual acceleration of the outer loop [rad/s^2] */
    int status;              /* SW_STATUS_* bits */
    int qp_iterations;       /* iterations of the last MPC solve */
    int qp_exitflag;         /* DAQP exit flag of the last MPC solve */
} sw_output;

typedef struct {
    sw_qp mpc, exact, fit;
    c_float theta[SW_NTH];       /* [u_prev, x (alpha', alpha), R (p x [alpha', alpha]), Ut, 1] */
    c_float v[SW_NV];            /* [f; b_upper; b_lower] of the MPC QP */
    c_float z[SW_NZ], mpc_x[SW_NZ], mpc_lam[SW_NZ + SW_MC];
    int mpc_sense[SW_NZ + SW_MC];
    c_float ex_f[SW_NT], ex_bu[SW_NT + 2], ex_bl[SW_NT + 2], ex_x[SW_NT], ex_lam[SW_NT + 2];
    int ex_sense[SW_NT + 2];
    c_float fit_f[SW_NT], fit_bu[SW_NT], fit_bl[SW_NT], fit_x[SW_NT], fit_lam[SW_NT];
    int fit_sense[SW_NT];
    int alloc_last;              /* candidate set of the last allocation (-1: none) */
    c_float mv, pred0[2];        /* v held over the MPC period; x(k|k) = [alpha', alpha] */
    double next, t_step;         /* time of the next outer step, of the last one [s] */
    c_float meas_a, meas_rate;   /* measured alpha [rad], alpha' [rad/s] */
    c_float step_a, step_ad;     /* the (alpha, alpha') the last outer step ran from */
    c_float pose_ref;            /* the reference's in-plane angle now [rad] (sw_set_pose) */
    int pose_fresh;
    int have_last;
    double last_t;
    c_float last_a;
    int ref_fresh;
    int last_iterations, last_exitflag;
    sw_arena arena;
    double heap[SW_ARENA_BYTES / 8]; /* DAQP's workspaces */
} sw_controller;

/* Set up the QPs (DAQP, in the struct's arena) and reset at rest; 0 or SW_ERR_SETUP. */
int sw_init(sw_controller *c);
/* Start again at the pose u0 with rate ud0 (projected on the bending plane), MV 0. */
void sw_reset(sw_controller *c, const c_float u0[2], const c_float ud0[2]);
/* 1 when sw_update at time t runs the outer MPC (set the reference before it). */
int sw_reference_due(const sw_controller *c, double t);
/* The reference preview u(t + k Ts), u'(t + k Ts), k = 1..SW_P, each SW_P x 2 row-major. */
int sw_set_reference(sw_controller *c, const c_float *u_ref, const c_float *ud_ref);
/* The reference u(t) [rad] at the time t of the next sw_update: the travel's pose when
 * SW_POSE is SW_POSE_REFERENCE (call it before every sw_update; ignored otherwise). */
int sw_set_pose(sw_controller *c, const c_float u_ref[2]);
/* One inner step at time t [s] with the newest frame (NULL: none since the last step). */
int sw_update(sw_controller *c, double t, const sw_frame *frame, sw_output *out);
/* Bytes of the arena DAQP uses (high-water mark). */
size_t sw_memory_used(const sw_controller *c);
"""

CONTROLLER_C = r"""/* The paper's ID-MPC (PlanarAdapter + IDMPC), generated by softwrist export. */
#include <math.h>
#include "softwrist_controller.h"
#include "sw_data.h"

#define SW_TH_UP 0
#define SW_TH_X 1
#define SW_TH_R 3
#define SW_TH_ONE (SW_NTH - 1)

static c_float sw_clip(c_float x, c_float lo, c_float hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

int sw_init(sw_controller *c)
{
    int i, flag;
    c_float zero2[2] = {0, 0};
    sw_arena_init(&c->arena, c->heap, sizeof(c->heap));
    sw_arena_use(&c->arena);
    for (i = 0; i < SW_NTH; i++) c->theta[i] = 0;
    c->theta[SW_TH_ONE] = 1;
    for (i = 0; i < SW_NV; i++) c->v[i] = sw_v0[i];
    flag = sw_qp_setup(&c->mpc, SW_NZ, SW_NZ + SW_MC, SW_NZ, sw_H, c->v, sw_A, c->v + SW_NZ,
                       c->v + SW_NZ + SW_NB, c->mpc_sense, c->mpc_x, c->mpc_lam,
                       SW_PRIMAL_TOL, SW_MAX_ITER);
    if (flag < 0) return SW_ERR_SETUP;
    for (i = 0; i < SW_NT; i++) {
        c->ex_f[i] = -sw_pre[i];
        c->ex_bu[i] = sw_tmax[i];
        c->ex_bl[i] = sw_lo[i];
        c->fit_f[i] = 0;
        c->fit_bu[i] = sw_tmax[i];
        c->fit_bl[i] = sw_tmin[i];
    }
    for (i = 0; i < 2; i++) c->ex_bu[SW_NT + i] = c->ex_bl[SW_NT + i] = 0;
    flag = sw_qp_setup(&c->exact, SW_NT, SW_NT + 2, SW_NT, sw_eye, c->ex_f, sw_B, c->ex_bu,
                       c->ex_bl, c->ex_sense, c->ex_x, c->ex_lam, SW_ALLOC_TOL, SW_ALLOC_ITER);
    if (flag < 0) return SW_ERR_SETUP;
    flag = sw_qp_setup(&c->fit, SW_NT, SW_NT, SW_NT, sw_fit_H, c->fit_f, NULL, c->fit_bu,
                       c->fit_bl, c->fit_sense, c->fit_x, c->fit_lam, SW_ALLOC_TOL, SW_ALLOC_ITER);
    if (flag < 0) return SW_ERR_SETUP;
    c->alloc_last = -1;
    c->last_iterations = 0;
    c->last_exitflag = 0;
    sw_reset(c, zero2, zero2);
    return SW_OK;
}

size_t sw_memory_used(const sw_controller *c) { return c->arena.peak; }

/* IDMPC.reset + PlanarAdapter.reset */
void sw_reset(sw_controller *c, const c_float u0[2], const c_float ud0[2])
{
    c_float a = sw_e[0] * u0[0] + sw_e[1] * u0[1];
    c_float ad = sw_e[0] * ud0[0] + sw_e[1] * ud0[1];
    sw_arena_use(&c->arena);
    c->theta[SW_TH_UP] = 0;
    sw_qp_reset_warm_start(&c->mpc);
    c->mv = 0;
    c->pred0[0] = ad;
    c->pred0[1] = a;
    c->meas_a = a;
    c->meas_rate = ad;
    c->step_a = a;
    c->step_ad = ad;
    c->pose_ref = 0;
    c->pose_fresh = 0;
    c->have_last = 0;
    c->next = 0.0;
    c->t_step = 0.0;
    c->ref_fresh = 0;
}

int sw_reference_due(const sw_controller *c, double t) { return t >= c->next - 1e-12; }

int sw_set_reference(sw_controller *c, const c_float *u_ref, const c_float *ud_ref)
{
    int i;
    for (i = 0; i < 2 * SW_P; i++)
        if (!isfinite(u_ref[i]) || !isfinite(ud_ref[i])) return SW_STATUS_BAD_INPUT;
    for (i = 0; i < SW_P; i++) { /* u @ e, ud @ e into the rows [alpha', alpha] */
        c->theta[SW_TH_R + 2 * i] = ud_ref[2 * i] * sw_e[0] + ud_ref[2 * i + 1] * sw_e[1];
        c->theta[SW_TH_R + 2 * i + 1] = u_ref[2 * i] * sw_e[0] + u_ref[2 * i + 1] * sw_e[1];
    }
    c->ref_fresh = 1;
    return SW_OK;
}

int sw_set_pose(sw_controller *c, const c_float u_ref[2])
{
    if (!isfinite(u_ref[0]) || !isfinite(u_ref[1])) return SW_STATUS_BAD_INPUT;
    c->pose_ref = sw_e[0] * u_ref[0] + sw_e[1] * u_ref[1];
    c->pose_fresh = 1;
    return SW_OK;
}

/* PlanarAdapter._pose: where the travel's tendon path is evaluated */
static c_float sw_pose(sw_controller *c, double t, c_float a, int *status)
{
    if (SW_POSE == SW_POSE_PREDICTED) {
        c_float tau = (c_float)(t - c->t_step);
        a = c->step_a + c->step_ad * tau + (c_float)0.5 * c->mv * tau * tau;
    } else if (SW_POSE == SW_POSE_REFERENCE) {
        if (!c->pose_fresh) *status |= SW_STATUS_STALE_POSE;
        a = c->pose_ref;
        c->pose_fresh = 0;
    }
    if (SW_POSE_CLIP) a = sw_clip(a, -SW_POSE_BOUND, SW_POSE_BOUND);
    return a;
}

static c_float sw_row_dot(const c_float *row, const c_float *theta, const c_float *z)
{
    c_float s = 0;
    int j;
    for (j = 0; j < SW_NTH; j++) s += row[j] * theta[j];
    for (j = 0; j < SW_NZ; j++) s += row[SW_NTH + j] * z[j];
    return s;
}

/* LinearMPC.step_in_place(estimated=False) through IDMPC.step */
static int sw_outer(sw_controller *c, c_float a, c_float ad)
{
    int i, j, flag, status = SW_STATUS_OUTER;
    c->theta[SW_TH_X] = ad;
    c->theta[SW_TH_X + 1] = a;
    for (i = 0; i < SW_NHOT; i++) {
        c_float s = 0;
        const c_float *row = sw_K_hot + (size_t)i * SW_NTH;
        for (j = 0; j < SW_NTH; j++) s += row[j] * c->theta[j];
        c->v[i] = s;
    }
    if (!isfinite(c->v[0])) { /* 0 * nan = nan: any non-finite input reaches v[0] */
        c->theta[SW_TH_X] = c->theta[SW_TH_X + 1] = 0;
        return SW_STATUS_BAD_INPUT;
    }
    sw_qp_update(&c->mpc, c->v, c->v + SW_NZ, c->v + SW_NZ + SW_NB);
    flag = sw_qp_solve(&c->mpc, &c->last_iterations);
    c->last_exitflag = flag;
    if (flag > 0) {
        for (i = 0; i < SW_NZ; i++) c->z[i] = c->mpc_x[i];
    } else {
        for (i = 0; i < SW_NZ; i++) c->z[i] = 0;
        status |= SW_STATUS_QP_FAILED;
    }
    c->pred0[0] = sw_row_dot(sw_P_rows, c->theta, c->z);
    c->pred0[1] = sw_row_dot(sw_P_rows + (SW_NTH + SW_NZ), c->theta, c->z);
    c->mv = sw_row_dot(sw_P_rows + 2 * (SW_NTH + SW_NZ), c->theta, c->z);
    c->theta[SW_TH_UP] = sw_row_dot(sw_P_rows + 3 * (SW_NTH + SW_NZ), c->theta, c->z);
    return status;
}

/* IDMPC.generalized_force */
static c_float sw_force(const sw_controller *c, c_float alpha, c_float alpha_dot, c_float tau,
                        int *status)
{
    c_float v = c->mv, m = 0, dm = 0, x2;
    int k, n;
    const c_float *h;
    if (SW_PREDICTED) {
        c_float ad0 = c->pred0[0], a0 = c->pred0[1];
        alpha = a0 + ad0 * tau + (c_float)0.5 * v * tau * tau;
        alpha_dot = ad0 + v * tau;
    }
    if (SW_INERTIA_SERIES) {
        c_float m0;
        x2 = alpha * alpha;
        if (x2 <= 1) {
            h = sw_near; n = SW_NNEAR; m0 = sw_near0;
        } else {
            h = sw_far; n = SW_NFAR; m0 = sw_far0;
            if (fabs(alpha) >= 2) *status |= SW_STATUS_RANGE;
        }
        for (k = 0; k < n; k++) {
            m = m * x2 + h[2 * k];
            dm = dm * x2 + h[2 * k + 1];
        }
        m = m * x2 + m0;
        dm = dm * alpha;
        return (m + sw_m_tendons) * v + (c_float)0.5 * dm * alpha_dot * alpha_dot + sw_kb * alpha +
               sw_beta * alpha_dot;
    }
    for (k = 0; k < SW_NPM; k++) m = m * alpha + sw_printed_m[k];
    for (k = 0; k < SW_NPC; k++) dm = dm * alpha + sw_printed_c[k];
    return m * v + dm * (alpha_dot * alpha_dot) + sw_kb * alpha + sw_beta * alpha_dot;
}

/* TendonAllocator._try: -1 KKT signs fail, 0 an upper limit passed, 1 tensions in f */
static int sw_try(int k, c_float qx, c_float qy, c_float *f)
{
    const c_float *inv = sw_inverses + 3 * k;
    c_float lx = inv[0] * qx + inv[1] * qy;
    c_float ly = inv[1] * qx + inv[2] * qy;
    int i;
    for (i = 0; i < SW_NT; i++) {
        c_float g = sw_B[i] * lx + sw_B[SW_NT + i] * ly;
        if (sw_on[k * SW_NT + i]) {
            if (g < (c_float)-1e-12) return -1;
            f[i] = g > 0 ? sw_lo[i] + g : sw_lo[i];
            if (f[i] > sw_tmax[i]) return 0;
        } else if (g > (c_float)1e-12) {
            return -1;
        } else {
            f[i] = sw_lo[i];
        }
    }
    return 1;
}

/* TendonAllocator.allocate_xy */
static int sw_allocate(sw_controller *c, c_float qx, c_float qy, c_float *f)
{
    c_float dx = qx - sw_offset[0], dy = qy - sw_offset[1];
    int i, r = -1, flag;
    if (c->alloc_last >= 0) r = sw_try(c->alloc_last, dx, dy, f);
    if (r < 0) { /* TendonAllocator._search */
        double heading = atan2((double)dy, (double)dx);
        int start = (int)((heading + SW_PI) / (2 * SW_PI) * SW_NHEAD);
        const int *order = sw_by_heading + (start % SW_NHEAD) * SW_NSETS;
        for (i = 0; i < SW_NSETS; i++) {
            r = sw_try(order[i], dx, dy, f);
            if (r >= 0) {
                c->alloc_last = order[i];
                break;
            }
        }
    }
    if (r > 0) return 0;
    c->ex_bu[SW_NT] = c->ex_bl[SW_NT] = sw_clip(qx, -SW_DAQP_INF, SW_DAQP_INF);
    c->ex_bu[SW_NT + 1] = c->ex_bl[SW_NT + 1] = sw_clip(qy, -SW_DAQP_INF, SW_DAQP_INF);
    sw_qp_update(&c->exact, c->ex_f, c->ex_bu, c->ex_bl);
    flag = sw_qp_solve(&c->exact, NULL);
    if (flag > 0) {
        for (i = 0; i < SW_NT; i++) f[i] = sw_clip(c->ex_x[i], sw_tmin[i], sw_tmax[i]);
        return 0;
    }
    for (i = 0; i < SW_NT; i++)
        c->fit_f[i] = -2 * (sw_B[i] * qx + sw_B[SW_NT + i] * qy) - 2 * SW_MU * sw_pre[i];
    sw_qp_update(&c->fit, c->fit_f, c->fit_bu, c->fit_bl);
    flag = sw_qp_solve(&c->fit, NULL);
    for (i = 0; i < SW_NT; i++)
        f[i] = flag > 0 ? sw_clip(c->fit_x[i], sw_tmin[i], sw_tmax[i]) : sw_pre[i];
    return SW_STATUS_UNREACHABLE;
}

/* PlanarAdapter.update */
int sw_update(sw_controller *c, double t, const sw_frame *frame, sw_output *out)
{
    int i, status = 0;
    c_float a, ad, q, pose;
    sw_arena_use(&c->arena);
    if (frame != NULL) {
        c_float fa = sw_e[0] * frame->u[0] + sw_e[1] * frame->u[1];
        c_float rate = c->meas_rate;
        if (!isfinite(fa) || !isfinite(frame->t_exposure)) {
            out->status = SW_STATUS_BAD_INPUT;
            return SW_STATUS_BAD_INPUT;
        }
        if (c->have_last && frame->t_exposure > c->last_t)
            rate = (fa - c->last_a) / (c_float)(frame->t_exposure - c->last_t);
        c->have_last = 1;
        c->last_t = frame->t_exposure;
        c->last_a = fa;
        c->meas_a = fa;
        c->meas_rate = rate;
    }
    a = c->meas_a;
    ad = c->meas_rate;
    if (t >= c->next - 1e-12) {
        if (!c->ref_fresh) status |= SW_STATUS_STALE_REF;
        status |= sw_outer(c, a, ad);
        c->t_step = t;
        c->step_a = a;
        c->step_ad = ad;
        c->next = t + SW_TS_OUTER;
        c->ref_fresh = 0;
    }
    q = sw_force(c, a, ad, (c_float)(t - c->t_step), &status);
    status |= sw_allocate(c, q * sw_e[0], q * sw_e[1], out->tensions);
    pose = sw_pose(c, t, a, &status);
    out->u_est[0] = a * sw_e[0];
    out->u_est[1] = a * sw_e[1];
    for (i = 0; i < SW_NT; i++)
        out->travel[i] = (sw_B[i] * (pose * sw_e[0]) + sw_B[SW_NT + i] * (pose * sw_e[1])) +
                         out->tensions[i] / SW_KT;
    out->v[0] = c->mv * sw_e[0];
    out->v[1] = c->mv * sw_e[1];
    out->status = status;
    out->qp_iterations = c->last_iterations;
    out->qp_exitflag = c->last_exitflag;
    return status;
}
"""
