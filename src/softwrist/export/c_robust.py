"""C source of the robust design's step (the Python it mirrors is named at each function).

``RobustController.update`` -> :c:func:`sw_update`: the outer MPC of each curvature axis on
the plan every ``SW_EVERY`` updates (``LinearMPC.step`` with the plan's state), the plan
(quadratic within an MPC period), the observer's frame correction
(``DelayedESO.correct``: the estimate at the exposure from the history, the Kalman or static
innovation and its filtered frame error, the latency carry, the history's revision, the
stiffness tracking), the model's inverse dynamics on the compiled series
(``CompiledWrist.inverse_dynamics``), the observer's correction, the smooth pair allocation
(``PairAllocation``), the series-elastic travel (``tendon_travel``), the stepper's stopping
lead, the capstan friction compensation (its direction from the plan's rate and the frames'
filtered error, a reversal within ``friction_lead`` from the reference preview's rate), the
microstep quantiser with its dead band (``TravelQuantiser``) and the observer's prediction
(``DelayedESO.predict``). The arithmetic is written in the order the Python evaluates it.

:func:`robust_sources` returns the header, the data and the step of a
:class:`~softwrist.export.robust_design.RobustDesign`.
"""

from __future__ import annotations

import numpy as np

from softwrist.control.disturbance_observer import FRAME_ERROR_GAIN
from softwrist.control.qp import DAQP_INF
from softwrist.export.c_data import Precision, c_array, c_literal, controller_header
from softwrist.export.mpc_scaling import balanced
from softwrist.export.robust_design import RobustDesign

__all__ = ["ROBUST_C", "ROBUST_HEADER_API", "robust_sources"]

ROBUST_HEADER_API = r"""
#define SW_OK 0
#define SW_STATUS_OUTER 1        /* the outer MPC ran at this update */
#define SW_STATUS_QP_FAILED 2    /* an axis' MPC QP failed: its last MV is held (du = 0) */
#define SW_STATUS_UNREACHABLE 4  /* a tension was clipped to the tendon limit */
#define SW_STATUS_RANGE 8        /* |alpha| beyond the inertia series' range (2 rad) */
#define SW_STATUS_BAD_INPUT 16   /* a non-finite frame or reference: nothing was updated */
#define SW_STATUS_STALE_REF 32   /* the outer MPC ran on a reference not set since its last run */
#define SW_ERR_SETUP (-1)        /* sw_init: DAQP rejected a problem or the arena is too small */

typedef struct {
    double t_exposure; /* exposure time of the frame [s] */
    c_float u[2];      /* measured curvature (ux, uy) [rad] */
} sw_frame;

typedef struct {
    c_float tensions[SW_NT]; /* tendon tensions [N] */
    c_float travel[SW_NT];   /* tendon travel command [m] */
    c_float u_est[2];        /* the controller's curvature estimate [rad] */
    c_float v[2];            /* the plan's acceleration [rad/s^2] */
    int status;              /* SW_STATUS_* bits */
    int qp_iterations;       /* iterations of the last MPC solves (the larger of the axes) */
    int qp_exitflag;         /* DAQP exit flag of the last MPC solves (the lower of the axes) */
} sw_output;

typedef struct {
    double t;     /* time of the record [s] */
    c_float u[2]; /* u_hat = u_p + e_hat then [rad] */
} sw_record;

typedef struct {
    sw_qp mpc[2];                      /* the outer MPC of ux and uy */
    c_float theta[2][SW_NTH];          /* [u_prev, x (u', u), R (p x [u', u]), Ut, 1] */
    c_float v[2][SW_NV];               /* [f; b_upper; b_lower] of each QP */
    c_float z[2][SW_NZ], mpc_x[2][SW_NZ], mpc_lam[2][SW_NZ + SW_MC];
    int mpc_sense[2][SW_NZ + SW_MC];
    c_float plan[6];                   /* u_p, u_p', v (x, y) at plan_t0 */
    double plan_t0;                    /* start of the plan's MPC period [s] */
    long k;                            /* updates since the reset */
    c_float obs_z[3][2];               /* (e, e', d0) per axis */
    c_float filt[2][2];                /* the two stages of the smoothing filter of d0 */
    c_float obs_theta;                 /* stiffness error [N m / rad] */
    c_float obs_err[2];                /* the frames' filtered innovation e_bar [rad] */
    sw_record hist[SW_HIST];           /* ring of u_hat records */
    int hist_start, hist_n;
    c_float held[SW_NT];               /* the quantiser's held command [steps] */
    int have_held;
    int ref_fresh;
    int last_iterations, last_exitflag;
    sw_arena arena;
    double heap[SW_ARENA_BYTES / 8];   /* DAQP's workspaces */
} sw_controller;

/* Set up the QPs (DAQP, in the struct's arena) and reset at rest; 0 or SW_ERR_SETUP. */
int sw_init(sw_controller *c);
/* Start again with the plan at the pose u0 [rad] and rate ud0 [rad/s] (the path's start). */
void sw_reset(sw_controller *c, const c_float u0[2], const c_float ud0[2]);
/* 1 when the next sw_update runs the outer MPC (set the reference before it). */
int sw_reference_due(const sw_controller *c, double t);
/* The reference preview u(t + k Ts), u'(t + k Ts), k = 1..SW_P, each SW_P x 2 row-major; call it
 * only when sw_reference_due says so: the friction lead reads it until the next MPC step. */
int sw_set_reference(sw_controller *c, const c_float *u_ref, const c_float *ud_ref);
/* The reference u(t) [rad] of the next sw_update: the same call as the paper's design takes;
 * this design evaluates the travel at its own plan u_p, so it only checks the value. */
int sw_set_pose(sw_controller *c, const c_float u_ref[2]);
/* One inner step at time t [s] with the newest frame (NULL: none since the last step). */
int sw_update(sw_controller *c, double t, const sw_frame *frame, sw_output *out);
/* Bytes of the arena DAQP uses (high-water mark). */
size_t sw_memory_used(const sw_controller *c);
"""

ROBUST_C = r"""/* The robust ID-MPC (RobustController), generated by softwrist export. */
#include <math.h>
#include "softwrist_controller.h"
#include "sw_data.h"

#define SW_TH_UP 0
#define SW_TH_X 1
#define SW_TH_R 3
#define SW_TH_ONE (SW_NTH - 1)
#if SW_SINGLE_PRECISION
#define SW_SQRT sqrtf
#define SW_HYPOT hypotf
#define SW_FABS fabsf
#define SW_TANH tanhf
#define SW_EXP expf
#define SW_RINT rintf
#else
#define SW_SQRT sqrt
#define SW_HYPOT hypot
#define SW_FABS fabs
#define SW_TANH tanh
#define SW_EXP exp
#define SW_RINT rint
#endif
#define SW_HALF ((c_float)0.5)

static c_float sw_clip(c_float x, c_float lo, c_float hi, int *status)
{
    if (x > hi) *status |= SW_STATUS_UNREACHABLE;
    return x < lo ? lo : (x > hi ? hi : x);
}

int sw_init(sw_controller *c)
{
    int i, j, flag;
    c_float zero2[2] = {0, 0};
    sw_arena_init(&c->arena, c->heap, sizeof(c->heap));
    sw_arena_use(&c->arena);
    for (j = 0; j < 2; j++) {
        for (i = 0; i < SW_NTH; i++) c->theta[j][i] = 0;
        c->theta[j][SW_TH_ONE] = 1;
        for (i = 0; i < SW_NV; i++) c->v[j][i] = sw_v0[i];
        flag = sw_qp_setup(&c->mpc[j], SW_NZ, SW_NZ + SW_MC, SW_NZ, sw_H, c->v[j], sw_A,
                           c->v[j] + SW_NZ, c->v[j] + SW_NZ + SW_NB, c->mpc_sense[j],
                           c->mpc_x[j], c->mpc_lam[j], SW_PRIMAL_TOL, SW_MAX_ITER);
        if (flag < 0) return SW_ERR_SETUP;
    }
    c->last_iterations = 0;
    c->last_exitflag = 0;
    sw_reset(c, zero2, zero2);
    return SW_OK;
}

size_t sw_memory_used(const sw_controller *c) { return c->arena.peak; }

/* RobustController.reset (LinearMPC.reset, DelayedESO.reset, TravelQuantiser.reset) */
void sw_reset(sw_controller *c, const c_float u0[2], const c_float ud0[2])
{
    int i, j;
    sw_arena_use(&c->arena);
    for (j = 0; j < 2; j++) {
        c->theta[j][SW_TH_UP] = 0;
        c->theta[j][SW_TH_X] = ud0[j];
        c->theta[j][SW_TH_X + 1] = u0[j];
        sw_qp_reset_warm_start(&c->mpc[j]);
        c->plan[j] = u0[j];
        c->plan[2 + j] = ud0[j];
        c->plan[4 + j] = 0;
    }
    c->plan_t0 = 0.0;
    c->k = 0;
    for (i = 0; i < 3; i++) c->obs_z[i][0] = c->obs_z[i][1] = 0;
    for (i = 0; i < 2; i++) c->filt[i][0] = c->filt[i][1] = 0;
    c->obs_theta = 0;
    c->obs_err[0] = c->obs_err[1] = 0;
    c->hist_start = c->hist_n = 0;
    c->have_held = 0;
    c->ref_fresh = 0;
}

int sw_reference_due(const sw_controller *c, double t)
{
    (void)t;
    return c->k % SW_EVERY == 0;
}

int sw_set_pose(sw_controller *c, const c_float u_ref[2])
{
    (void)c;
    if (!isfinite(u_ref[0]) || !isfinite(u_ref[1])) return SW_STATUS_BAD_INPUT;
    return SW_OK;
}

int sw_set_reference(sw_controller *c, const c_float *u_ref, const c_float *ud_ref)
{
    int i, j;
    for (i = 0; i < 2 * SW_P; i++)
        if (!isfinite(u_ref[i]) || !isfinite(ud_ref[i])) return SW_STATUS_BAD_INPUT;
    for (j = 0; j < 2; j++)
        for (i = 0; i < SW_P; i++) { /* np.column_stack([ref_ud[:, j], ref_u[:, j]]) */
            c->theta[j][SW_TH_R + 2 * i] = ud_ref[2 * i + j];
            c->theta[j][SW_TH_R + 2 * i + 1] = u_ref[2 * i + j];
        }
    c->ref_fresh = 1;
    return SW_OK;
}

/* RobustController.plan */
static void sw_plan(const sw_controller *c, double t, c_float u[2], c_float ud[2])
{
    c_float tau = (c_float)(t - c->plan_t0);
    c_float h = SW_HALF * tau * tau;
    int j;
    for (j = 0; j < 2; j++) {
        u[j] = c->plan[j] + c->plan[2 + j] * tau + c->plan[4 + j] * h;
        ud[j] = c->plan[2 + j] + c->plan[4 + j] * tau;
    }
}

static c_float sw_row_dot(const c_float *row, const c_float *theta, const c_float *z)
{
    c_float s = 0;
    int j;
    for (j = 0; j < SW_NTH; j++) s += row[j] * theta[j];
    for (j = 0; j < SW_NZ; j++) s += row[SW_NTH + j] * z[j];
    return s;
}

/* LinearMPC.step(None, ref, x=[u'_j, u_j]) of one axis; the MV into *mv */
static int sw_axis_mpc(sw_controller *c, int j, c_float u, c_float ud, c_float *mv)
{
    int i, k, flag, iterations = 0, status = 0;
    c_float *theta = c->theta[j], *v = c->v[j];
    theta[SW_TH_X] = ud;
    theta[SW_TH_X + 1] = u;
    {
    c_float acc[SW_NHR];
    /* K_hot theta on the rows that depend on theta (the others are constant: v0), column by
     * column: each row's sum in the order of theta, the loop over the rows vectorisable */
    for (i = 0; i < SW_NHR; i++) acc[i] = 0;
    for (k = 0; k < SW_NHC; k++) {
        const c_float th = theta[sw_hot_cols[k]], *col = sw_K_cols + (size_t)k * SW_NHR;
        for (i = 0; i < SW_NHR; i++) acc[i] += col[i] * th;
    }
    for (i = 0; i < SW_NHR; i++) v[sw_hot_rows[i]] = acc[i];
    }
    sw_qp_update(&c->mpc[j], v, v + SW_NZ, v + SW_NZ + SW_NB);
    flag = sw_qp_solve(&c->mpc[j], &iterations);
    if (j == 0 || iterations > c->last_iterations) c->last_iterations = iterations;
    if (j == 0 || flag < c->last_exitflag) c->last_exitflag = flag;
    if (flag > 0) {
        for (i = 0; i < SW_NZ; i++) c->z[j][i] = c->mpc_x[j][i];
    } else {
        for (i = 0; i < SW_NZ; i++) c->z[j][i] = 0;
        status |= SW_STATUS_QP_FAILED;
    }
    *mv = sw_row_dot(sw_P_rows + 2 * (SW_NTH + SW_NZ), theta, c->z[j]);
    theta[SW_TH_UP] = sw_row_dot(sw_P_rows + 3 * (SW_NTH + SW_NZ), theta, c->z[j]);
    return status;
}

/* RobustController._outer */
static int sw_outer(sw_controller *c, double t)
{
    c_float u[2], ud[2], mv[2];
    int j, status = SW_STATUS_OUTER;
    sw_plan(c, t, u, ud);
    for (j = 0; j < 2; j++) status |= sw_axis_mpc(c, j, u[j], ud[j], &mv[j]);
    for (j = 0; j < 2; j++) {
        c->plan[j] = u[j];
        c->plan[2 + j] = ud[j];
        c->plan[4 + j] = mv[j];
    }
    c->plan_t0 = t;
    return status;
}

/* CompiledWrist.profile: m, m', w, w' */
static void sw_profile(c_float a, c_float *p, int *status)
{
    c_float x2 = a * a, m = 0, w = 0, dm = 0, dw = 0, m0, w0;
    const c_float *h;
    int k, n;
    if (x2 <= 1) {
        h = sw_near; n = SW_NNEAR; m0 = sw_near0[0]; w0 = sw_near0[1];
    } else {
        h = sw_far; n = SW_NFAR; m0 = sw_far0[0]; w0 = sw_far0[1];
        if (SW_FABS(a) >= 2) *status |= SW_STATUS_RANGE;
    }
    for (k = 0; k < n; k++) {
        m = m * x2 + h[4 * k];
        w = w * x2 + h[4 * k + 1];
        dm = dm * x2 + h[4 * k + 2];
        dw = dw * x2 + h[4 * k + 3];
    }
    p[0] = m * x2 + m0;
    p[1] = dm * a;
    p[2] = w * x2 + w0;
    p[3] = dw * a;
}

/* CompiledWrist.inverse_dynamics (through _terms): Q = M(u) u'' + c + kb u + beta u' */
static void sw_inverse_dynamics(const c_float u[2], const c_float ud[2], const c_float acc[2],
                                c_float q[2], int *status)
{
    c_float a = SW_HYPOT(u[0], u[1]), ex = 1, ey = 0, p[4], pr, tr, mw_a = 0, radial, tang;
    c_float bx, by, d, m11, m12, m22;
    if (a > 0) {
        ex = u[0] / a;
        ey = u[1] / a;
    }
    sw_profile(a, p, status);
    pr = ex * ud[0] + ey * ud[1];
    tr = -ey * ud[0] + ex * ud[1];
    if (a > 0) mw_a = (p[0] - p[2]) / a;
    radial = SW_HALF * p[1] * pr * pr + (mw_a - SW_HALF * p[3]) * tr * tr;
    tang = p[3] * pr * tr;
    bx = (radial * ex - tang * ey) + sw_kb * u[0] + sw_beta * ud[0];
    by = (radial * ey + tang * ex) + sw_kb * u[1] + sw_beta * ud[1];
    d = p[0] - p[2];
    m11 = p[2] + d * ex * ex + sw_sliding[0];
    m12 = d * ex * ey + sw_sliding[1];
    m22 = p[2] + d * ey * ey + sw_sliding[2];
    q[0] = m11 * acc[0] + m12 * acc[1] + bx;
    q[1] = m12 * acc[0] + m22 * acc[1] + by;
}

/* DelayedESO.deviation */
static void sw_deviation(const sw_controller *c, c_float e[2])
{
    int j;
    for (j = 0; j < 2; j++)
        e[j] = SW_OBS_DYNAMIC ? c->obs_z[0][j] : (c->obs_z[2][j] - c->filt[1][j]) / SW_OBS_K;
}

/* PairAllocation.__call__ */
static void sw_allocate(const c_float q[2], c_float *f, int *status)
{
    int k;
    for (k = 0; k < SW_NPAIRS; k++) {
        const c_float *r = sw_pairs + 4 * k;
        c_float net = r[2] * q[0] + r[3] * q[1];
        c_float fi = SW_PRE + SW_HALF * (net + SW_SQRT(net * net + SW_W2));
        f[(int)r[0]] = sw_clip(fi, 0, SW_FMAX, status);
        f[(int)r[1]] = sw_clip(fi - net, 0, SW_FMAX, status);
    }
}

/* tendon_travel(f, B^T u, k_t) */
static void sw_travel(const c_float *f, const c_float u[2], c_float *x)
{
    int i;
    for (i = 0; i < SW_NT; i++) x[i] = (sw_B[i] * u[0] + sw_B[SW_NT + i] * u[1]) + f[i] / SW_KT;
}

/* RobustController._stopping_lead */
static void sw_stopping_lead(const sw_controller *c, double t, const c_float *travel,
                             const c_float q[2], const c_float u0[2], const c_float q0[2],
                             c_float *lead, int *status)
{
    c_float u1[2], ud1[2], v1[2], q1[2], dq[2], f1[SW_NT], x1[SW_NT];
    int j, i;
    sw_plan(c, t + SW_TS_INNER, u1, ud1);
    v1[0] = c->plan[4];
    v1[1] = c->plan[5];
    sw_inverse_dynamics(u1, ud1, v1, q1, status);
    for (j = 0; j < 2; j++) {
        dq[j] = q1[j] - q0[j];
        dq[j] = dq[j] - ((c->filt[1][j] - c->obs_theta * u1[j]) -
                         (c->filt[1][j] - c->obs_theta * u0[j]));
        dq[j] = q[j] + dq[j];
    }
    sw_allocate(dq, f1, status);
    sw_travel(f1, u1, x1);
    for (i = 0; i < SW_NT; i++) {
        c_float rate = (x1[i] - travel[i]) / (c_float)SW_TS_INNER;
        lead[i] = rate * SW_FABS(rate) / (2 * SW_ACCEL);
    }
}

/* RobustController._with_friction: the reference's rate SW_FRICTION_LEAD MPC periods ahead
 * is read from the preview the outer MPC ran on (theta's R, set by sw_set_reference) */
static void sw_friction(const sw_controller *c, double t, c_float *f, const c_float u[2],
                        const c_float ud[2], const c_float err[2], int *status)
{
    c_float wrap = SW_HYPOT(u[0], u[1]), w[2] = {0, 0};
    int i;
    if (SW_FRICTION_LEAD > 0) {
        c_float frac = (c_float)((t - c->plan_t0) / SW_TS_OUTER);
        for (i = 0; i < 2; i++) {
            c_float r0 = c->theta[i][SW_TH_R + 2 * (SW_FRICTION_LEAD - 1)];
            c_float r1 = c->theta[i][SW_TH_R + 2 * SW_FRICTION_LEAD];
            w[i] = r0 + frac * (r1 - r0);
        }
    }
    for (i = 0; i < SW_NT; i++) {
        c_float rate = sw_B[i] * ud[0] + sw_B[SW_NT + i] * ud[1];
        c_float ahead = sw_B[i] * w[0] + sw_B[SW_NT + i] * w[1];
        c_float arg;
        if (rate * ahead < 0) rate = ahead; /* a reversal within the lead */
        arg = rate / SW_FRICTION_SPEED;
        if (SW_FRICTION_ERR_SCALE > 0)
            arg = arg - (sw_B[i] * err[0] + sw_B[SW_NT + i] * err[1]) / SW_FRICTION_ERR_SCALE;
        f[i] = sw_clip(f[i] * SW_EXP(SW_FRICTION * wrap * SW_TANH(arg)), 0, SW_FMAX, status);
    }
}

/* TravelQuantiser.__call__ */
static void sw_quantise(sw_controller *c, c_float *x)
{
    int i;
    if (!(SW_STEP > 0)) return;
    for (i = 0; i < SW_NT; i++) {
        c_float steps = x[i] / SW_STEP;
        if (!c->have_held) c->held[i] = SW_RINT(steps);
        if (SW_FABS(steps - c->held[i]) > SW_HYSTERESIS) c->held[i] = SW_RINT(steps);
        x[i] = c->held[i] * SW_STEP;
    }
    c->have_held = 1;
}

/* numpy.linalg.matrix_power(phi, n) (its special cases and binary decomposition) */
static void sw_mat3(const c_float *a, const c_float *b, c_float *out)
{
    c_float r[9];
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            r[3 * i + j] = a[3 * i] * b[j] + a[3 * i + 1] * b[3 + j] + a[3 * i + 2] * b[6 + j];
    for (i = 0; i < 9; i++) out[i] = r[i];
}

static void sw_phi_power(long n, c_float *out)
{
    c_float z[9];
    int i, have_z = 0, have_r = 0;
    if (n <= 3) {
        for (i = 0; i < 9; i++) out[i] = (i % 4 == 0) ? 1 : 0;
        if (n >= 1) for (i = 0; i < 9; i++) out[i] = sw_obs_phi[i];
        if (n >= 2) sw_mat3(sw_obs_phi, sw_obs_phi, out);
        if (n == 3) sw_mat3(out, sw_obs_phi, out);
        return;
    }
    while (n > 0) {
        int bit;
        if (!have_z) {
            for (i = 0; i < 9; i++) z[i] = sw_obs_phi[i];
            have_z = 1;
        } else {
            sw_mat3(z, z, z);
        }
        bit = (int)(n % 2);
        n /= 2;
        if (bit) {
            if (!have_r) {
                for (i = 0; i < 9; i++) out[i] = z[i];
                have_r = 1;
            } else {
                sw_mat3(out, z, out);
            }
        }
    }
}

static sw_record *sw_hist_at(sw_controller *c, int j)
{
    return &c->hist[(c->hist_start + j) % SW_HIST];
}

/* DelayedESO._revise_history */
static void sw_revise(sw_controller *c, int after, c_float delta[3][2])
{
    int j, i, n = c->hist_n;
    for (j = 0; j <= after; j++) {
        sw_record *rec = sw_hist_at(c, n - 1 - after + j);
        for (i = 0; i < 2; i++) {
            c_float step;
            if (SW_OBS_DYNAMIC) {
                const c_float *cr = sw_carry_rows + 3 * j;
                step = cr[0] * delta[0][i] + cr[1] * delta[1][i] + cr[2] * delta[2][i];
            } else {
                step = delta[2][i] / SW_OBS_K;
            }
            rec->u[i] += step;
        }
    }
}

/* DelayedESO._track_stiffness */
static void sw_track_stiffness(sw_controller *c, const c_float u[2], const c_float ud[2])
{
    c_float n2 = u[0] * u[0] + u[1] * u[1], gain = SW_STIFF_GAIN, dtheta;
    int j;
    if (!(SW_STIFF_GAIN > 0) || n2 < SW_STIFF_MIN_A2) return;
    if (SW_STIFF_RATE2 > 0) gain /= 1 + (ud[0] * ud[0] + ud[1] * ud[1]) / SW_STIFF_RATE2;
    dtheta = -gain * (c->obs_z[2][0] * u[0] + c->obs_z[2][1] * u[1]) / n2;
    c->obs_theta += dtheta;
    for (j = 0; j < 2; j++) {
        c->obs_z[2][j] += dtheta * u[j];
        c->filt[0][j] += dtheta * u[j];
        c->filt[1][j] += dtheta * u[j];
    }
}

/* DelayedESO.correct (with the plan u_p, u_p' now) */
static void sw_correct(sw_controller *c, double t_now, const sw_frame *fr, const c_float u[2],
                       const c_float ud[2])
{
    double t_ref = SW_OBS_LATENCY ? fr->t_exposure : t_now;
    c_float past[2], delta[3][2], innov[2];
    int after = -1, i, j, r;
    if (c->hist_n == 0 || t_ref >= sw_hist_at(c, c->hist_n - 1)->t + 0.5 * SW_OBS_DT) {
        sw_deviation(c, past);
        for (i = 0; i < 2; i++) past[i] = u[i] + past[i];
    } else { /* DelayedESO._estimate_at */
        const sw_record *best = NULL;
        for (j = c->hist_n - 1; j >= 0; j--) {
            best = sw_hist_at(c, j);
            if (best->t <= t_ref + 1e-9) break;
        }
        if (j < 0) j = 0;
        past[0] = best->u[0];
        past[1] = best->u[1];
        after = c->hist_n - 1 - j;
    }
    for (i = 0; i < 2; i++) {
        innov[i] = fr->u[i] - past[i];
        c->obs_err[i] = c->obs_err[i] + SW_FRAME_ERR_GAIN * (innov[i] - c->obs_err[i]);
    }
    if (SW_OBS_DYNAMIC) {
        c_float carry[9];
        double ratio = rint((t_now - t_ref) / SW_OBS_DT);
        long steps = ratio > 0 ? (long)ratio : 0;
        const c_float *gain =
            (ud[0] * ud[0] + ud[1] * ud[1]) > SW_OBS_MOVING2 ? sw_obs_gain_moving : sw_obs_gain;
        for (r = 0; r < 3; r++)
            for (i = 0; i < 2; i++) delta[r][i] = gain[r] * innov[i];
        sw_phi_power(steps, carry);
        for (r = 0; r < 3; r++)
            for (i = 0; i < 2; i++)
                c->obs_z[r][i] = c->obs_z[r][i] + (carry[3 * r] * delta[0][i] +
                                 carry[3 * r + 1] * delta[1][i] + carry[3 * r + 2] * delta[2][i]);
    } else {
        for (r = 0; r < 2; r++) delta[r][0] = delta[r][1] = 0;
        for (i = 0; i < 2; i++) {
            delta[2][i] = SW_STATIC_GAIN * SW_OBS_K * innov[i];
            c->obs_z[2][i] += delta[2][i];
        }
    }
    if (SW_OBS_LATENCY) sw_revise(c, after, delta);
    sw_track_stiffness(c, u, ud);
}

/* DelayedESO.predict */
static void sw_predict(sw_controller *c, double t, const c_float u[2])
{
    c_float e[2];
    int i, r;
    sw_record *rec;
    sw_deviation(c, e);
    if (c->hist_n < SW_HIST) {
        rec = sw_hist_at(c, c->hist_n);
        c->hist_n++;
    } else { /* the deque drops its oldest record */
        rec = sw_hist_at(c, 0);
        c->hist_start = (c->hist_start + 1) % SW_HIST;
    }
    rec->t = t;
    rec->u[0] = u[0] + e[0];
    rec->u[1] = u[1] + e[1];
    if (SW_OBS_DYNAMIC) {
        c_float w[2], z[3][2];
        for (i = 0; i < 2; i++) w[i] = -c->filt[1][i] + -SW_OBS_DINJ * c->obs_z[1][i];
        for (r = 0; r < 3; r++)
            for (i = 0; i < 2; i++)
                z[r][i] = (sw_obs_phi[3 * r] * c->obs_z[0][i] + sw_obs_phi[3 * r + 1] *
                           c->obs_z[1][i] + sw_obs_phi[3 * r + 2] * c->obs_z[2][i]) +
                          sw_obs_gam[r] * w[i];
        for (r = 0; r < 3; r++)
            for (i = 0; i < 2; i++) c->obs_z[r][i] = z[r][i];
    }
    for (i = 0; i < 2; i++) {
        if (!(SW_SMOOTH_K > 0)) {
            c->filt[0][i] = c->filt[1][i] = c->obs_z[2][i];
            continue;
        }
        c->filt[0][i] += SW_SMOOTH_K * (c->obs_z[2][i] - c->filt[0][i]);
        c->filt[1][i] += SW_SMOOTH_K * (c->filt[0][i] - c->filt[1][i]);
    }
}

/* RobustController.update */
int sw_update(sw_controller *c, double t, const sw_frame *frame, sw_output *out)
{
    int i, j, status = 0;
    c_float u[2], ud[2], v[2], q_model[2], q[2], e[2], lead[SW_NT];
    sw_arena_use(&c->arena);
    if (!isfinite(t) || (frame != NULL && (!isfinite(frame->u[0]) || !isfinite(frame->u[1]) ||
                                           !isfinite(frame->t_exposure)))) {
        out->status = SW_STATUS_BAD_INPUT;
        return SW_STATUS_BAD_INPUT;
    }
    if (c->k % SW_EVERY == 0) {
        if (!c->ref_fresh) status |= SW_STATUS_STALE_REF;
        status |= sw_outer(c, t);
        c->ref_fresh = 0;
    }
    c->k++;
    sw_plan(c, t, u, ud);
    v[0] = c->plan[4];
    v[1] = c->plan[5];
    if (frame != NULL) sw_correct(c, t, frame, u, ud);
    sw_inverse_dynamics(u, ud, v, q_model, &status);
    for (j = 0; j < 2; j++) {
        c_float inj = SW_OBS_DYNAMIC ? -SW_OBS_DINJ * c->obs_z[1][j] : 0;
        q[j] = q_model[j] - (c->filt[1][j] - c->obs_theta * u[j]) + inj;
    }
    sw_allocate(q, out->tensions, &status);
    sw_travel(out->tensions, u, out->travel);
    for (i = 0; i < SW_NT; i++) lead[i] = 0;
    if (SW_ACCEL > 0) sw_stopping_lead(c, t, out->travel, q, u, q_model, lead, &status);
    if (SW_FRICTION > 0) {
        sw_friction(c, t, out->tensions, u, ud, c->obs_err, &status);
        sw_travel(out->tensions, u, out->travel);
    }
    for (i = 0; i < SW_NT; i++) out->travel[i] = out->travel[i] + lead[i];
    sw_quantise(c, out->travel);
    sw_deviation(c, e);
    out->u_est[0] = u[0] + e[0];
    out->u_est[1] = u[1] + e[1];
    sw_predict(c, t, u);
    out->v[0] = v[0];
    out->v[1] = v[1];
    out->status = status;
    out->qp_iterations = c->last_iterations;
    out->qp_exitflag = c->last_exitflag;
    return status;
}
"""


def _live(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``K_hot`` that depend on theta (not only on its constant, the last entry) and
    the columns those rows read (nonzero somewhere)."""
    rows = np.flatnonzero(np.any(k[:, :-1] != 0, axis=1))
    cols = np.flatnonzero(np.any(k[rows] != 0, axis=0))
    return rows, cols


def _arena_bytes(d: RobustDesign) -> int:
    """Arena for the two MPC workspaces [bytes] (a bound: usage is checked by the tests)."""
    n, m = d.mpc.nz, d.mpc.nz + d.mpc.mc
    total = 2 * 8 * (2 * (n + 2) ** 2 + 2 * n * m + 8 * m + 8 * n + 64)
    return (total + 7) // 8 * 8


def _header(d: RobustDesign, precision: Precision) -> str:
    m = d.mpc
    single = precision == "single"
    defs = {
        "SW_NT": d.n_tendons, "SW_P": m.p, "SW_NZ": m.nz, "SW_MC": m.mc, "SW_NB": m.nz + m.mc,
        "SW_NTH": m.n_theta, "SW_NHOT": m.K_hot.shape[0], "SW_NV": m.v0.size,
        "SW_HIST": d.observer.history, "SW_EVERY": d.every, "SW_ARENA_BYTES": _arena_bytes(d),
    }  # fmt: skip
    api = ROBUST_HEADER_API
    return controller_header("the robust ID-MPC", defs, d.Ts_outer, d.Ts_inner, api, single)


def _data(d: RobustDesign, precision: Precision) -> tuple[str, str]:
    """``sw_data.h`` (scalars as macros, array declarations) and ``sw_data.c`` (arrays)."""
    m, o, s = (balanced(d.mpc) if precision == "single" else d.mpc), d.observer, d.settings
    lit = lambda x: c_literal(x, precision)  # noqa: E731
    rows, cols = _live(m.K_hot)
    arrays = {
        "sw_H": m.H, "sw_A": m.A, "sw_K_cols": m.K_hot[np.ix_(rows, cols)].T, "sw_v0": m.v0,
        "sw_P_rows": m.P_rows,
        "sw_B": d.B, "sw_pairs": d.pairs, "sw_near": d.near, "sw_near0": np.array(d.near0),
        "sw_far": d.far, "sw_far0": np.array(d.far0), "sw_sliding": np.array(d.sliding),
        "sw_obs_phi": o.phi, "sw_obs_gam": o.gam, "sw_obs_gain": o.gain,
        "sw_obs_gain_moving": o.gain_moving,
        "sw_carry_rows": o.carry_rows,
    }  # fmt: skip
    ints = {"sw_hot_rows": rows, "sw_hot_cols": cols}
    accel = s.stepper_accel
    macros = {
        "SW_NHR": rows.size, "SW_NHC": cols.size,
        "SW_NNEAR": d.near.shape[0], "SW_NFAR": d.far.shape[0], "SW_NPAIRS": d.pairs.shape[0],
        "SW_MAX_ITER": m.max_iter, "SW_PRIMAL_TOL": lit(m.primal_tol),
        "SW_DAQP_INF": lit(DAQP_INF), "sw_kb": lit(d.kb), "sw_beta": lit(d.beta),
        "SW_KT": lit(s.tendon_stiffness), "SW_PRE": lit(s.pretension),
        "SW_W2": lit(s.smooth_width * s.smooth_width), "SW_FMAX": lit(d.fmax),
        "SW_ACCEL": lit(accel), "SW_FRICTION": lit(d.friction),
        "SW_FRICTION_SPEED": lit(s.friction_speed),
        "SW_FRICTION_ERR_SCALE": lit(d.friction_error_scale),
        "SW_FRICTION_LEAD": int(d.friction_lead_steps),
        "SW_FRAME_ERR_GAIN": lit(FRAME_ERROR_GAIN), "SW_STEP": lit(s.step_size),
        "SW_HYSTERESIS": lit(s.hysteresis), "SW_OBS_DYNAMIC": int(o.dynamic),
        "SW_OBS_LATENCY": int(o.latency), "SW_OBS_K": lit(o.K), "SW_OBS_DINJ": lit(o.d_inj),
        "SW_OBS_DT": repr(o.dt), "SW_STATIC_GAIN": lit(o.static_gain),
        "SW_STIFF_GAIN": lit(o.stiffness_gain),
        "SW_STIFF_MIN_A2": lit(o.stiffness_min_alpha**2),
        "SW_STIFF_RATE2": lit(o.stiffness_rate**2), "SW_SMOOTH_K": lit(o.smooth_k),
        "SW_OBS_MOVING2": lit(o.moving_speed**2),
    }  # fmt: skip
    h = ["/* Design data of the exported controller (generated). */", "#ifndef SW_DATA_H",
         "#define SW_DATA_H", '#include "softwrist_controller.h"']  # fmt: skip
    h += [f"#define {k} ({v})" for k, v in macros.items()]
    h += [f"extern const c_float {k}[{max(np.size(v), 1)}];" for k, v in arrays.items()]
    h += [f"extern const int {k}[{max(np.size(v), 1)}];" for k, v in ints.items()]
    h += ["#endif", ""]
    c = ["/* Design data of the exported controller (generated). */", '#include "sw_data.h"', ""]
    c += [c_array(k, v, precision) for k, v in arrays.items()]
    c += [c_array(k, v, precision, integer=True) for k, v in ints.items()]
    c += ["size_t sw_controller_size(void) { return sizeof(sw_controller); }", ""]
    return "\n".join(h), "\n".join(c)


def robust_sources(d: RobustDesign, precision: Precision) -> dict[str, str]:
    """The design-specific files of the robust library, by path in the output."""
    data_h, data_c = _data(d, precision)
    return {
        "include/softwrist_controller.h": _header(d, precision),
        "src/sw_data.h": data_h,
        "src/sw_data.c": data_c,
        "src/softwrist_controller.c": ROBUST_C,
    }
