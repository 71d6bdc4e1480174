/* What a design's step file (sw_paper.c or sw_robust.c) gives the public API (sw_api.c): the
 * step on the design's state, with inputs sw_api.c has checked. Internal to the library. */
#ifndef SW_DESIGN_H
#define SW_DESIGN_H
#include <math.h>
#include "softwrist.h"

#ifdef SW_SINGLE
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
#define SW_HALF ((sw_real)0.5)

/* Rows of theta = [u_prev, x, R, Ut, 1] of the outer MPC (LinearMPC's parameter vector) */
#define SW_TH_UP 0
#define SW_TH_X 1
#define SW_TH_R 3
#define SW_TH_ONE (SW_NTH - 1)

/* One row of LinearMPC's prediction P_rows = [P_theta, P_z] times [theta; z] */
static inline sw_real sw_row_dot(const sw_real *row, const sw_real *theta, const sw_real *z)
{
    sw_real s = 0;
    int j;
    for (j = 0; j < SW_NTH; j++) s += row[j] * theta[j];
    for (j = 0; j < SW_NZ; j++) s += row[SW_NTH + j] * z[j];
    return s;
}

/* Set up the design's QPs and reset at rest; 0, or -1 when a QP cannot be set up. */
int sw_design_init(sw_state_t *c);
/* Start again at the pose u0 [rad] with rate ud0 [rad/s]. */
void sw_design_reset(sw_state_t *c, const sw_real u0[2], const sw_real ud0[2]);
/* 1 when the update at t [s] runs the outer MPC. */
int sw_design_due(const sw_state_t *c, double t);
/* Take the reference preview (p x 2 each, row-major). */
void sw_design_set_reference(sw_state_t *c, const sw_real *u_ref, const sw_real *ud_ref);
/* Take the reference u(t) of the next update. */
void sw_design_set_pose(sw_state_t *c, const sw_real u_ref[2]);
/* One step: writes out's tensions, travel, u_est, v, qp_*; returns the SW_FLAG_* bits. */
uint32_t sw_design_update(sw_state_t *c, double t, const sw_frame_t *frame, sw_output_t *out);
/* The output at rest at the pose u0 [rad]: pretensions and their travel. */
void sw_design_rest(const sw_real u0[2], sw_real *tensions, sw_real *travel);
#endif
