/* The public API (softwrist.h) of every design: the instance guard, the input ranges, the safe
 * output; the step itself is the design's (sw_design.h). */
#include "sw_design.h"

#define SW_MAGIC 0x53574331u /* "SWC1" */

size_t sw_controller_size(void) { return sizeof(sw_controller_t); }

static int sw_ready(const sw_controller_t *c) { return c->magic == SW_MAGIC && c->self == c; }

/* 0, SW_ERR_NONFINITE or SW_ERR_RANGE for n values bounded by |x| <= lim */
static sw_error_t sw_check(const sw_real *x, int n, sw_real lim)
{
    int i;
    sw_error_t e = SW_OK;
    for (i = 0; i < n; i++) {
        if (!isfinite(x[i])) return SW_ERR_NONFINITE;
        if (x[i] > lim || x[i] < -lim) e = SW_ERR_RANGE;
    }
    return e;
}

static sw_error_t sw_check_time(double t)
{
    if (!isfinite(t)) return SW_ERR_NONFINITE;
    return (t > SW_T_MAX || t < -SW_T_MAX) ? SW_ERR_RANGE : SW_OK;
}

/* The safe output: the last valid tensions and travel (or the rest at 0 without an instance),
 * flagged refused. */
static void sw_safe(const sw_controller_t *c, sw_output_t *out, uint32_t flags)
{
    static const sw_real zero[2] = {0, 0};
    int i;
    if (c != NULL) {
        for (i = 0; i < SW_NT; i++) {
            out->tensions[i] = c->safe_tensions[i];
            out->travel[i] = c->safe_travel[i];
        }
        out->u_est[0] = c->safe_u_est[0];
        out->u_est[1] = c->safe_u_est[1];
    } else {
        sw_design_rest(zero, out->tensions, out->travel);
        out->u_est[0] = out->u_est[1] = 0;
    }
    out->v[0] = out->v[1] = 0;
    out->flags = flags;
    out->qp_iterations = 0;
    out->qp_status = 0;
}

static void sw_take_safe(sw_controller_t *c, const sw_real u0[2])
{
    sw_design_rest(u0, c->safe_tensions, c->safe_travel);
    c->safe_u_est[0] = u0[0];
    c->safe_u_est[1] = u0[1];
    c->have_t = 0;
    c->t_last = 0.0;
}

sw_error_t sw_init(sw_controller_t *c)
{
    static const sw_real zero[2] = {0, 0};
    if (c == NULL) return SW_ERR_NULL;
    c->magic = 0;
    c->self = NULL;
    if (sw_design_init(&c->s) != 0) return SW_ERR_SETUP;
    sw_take_safe(c, zero);
    c->self = c;
    c->magic = SW_MAGIC;
    return SW_OK;
}

sw_error_t sw_reset(sw_controller_t *c, const sw_real u0[2], const sw_real ud0[2])
{
    sw_error_t e;
    if (c == NULL || u0 == NULL || ud0 == NULL) return SW_ERR_NULL;
    if (!sw_ready(c)) return SW_ERR_NOT_INIT;
    if ((e = sw_check(u0, 2, (sw_real)SW_U_MAX)) != SW_OK) return e;
    if ((e = sw_check(ud0, 2, (sw_real)SW_UD_MAX)) != SW_OK) return e;
    sw_design_reset(&c->s, u0, ud0);
    sw_take_safe(c, u0);
    return SW_OK;
}

int sw_reference_due(const sw_controller_t *c, double t)
{
    if (c == NULL || !sw_ready(c) || sw_check_time(t) != SW_OK) return 0;
    return sw_design_due(&c->s, t);
}

sw_error_t sw_set_reference(sw_controller_t *c, const sw_real *u_ref, const sw_real *ud_ref)
{
    sw_error_t e;
    if (c == NULL || u_ref == NULL || ud_ref == NULL) return SW_ERR_NULL;
    if (!sw_ready(c)) return SW_ERR_NOT_INIT;
    if ((e = sw_check(u_ref, 2 * SW_P, (sw_real)SW_U_MAX)) != SW_OK) return e;
    if ((e = sw_check(ud_ref, 2 * SW_P, (sw_real)SW_UD_MAX)) != SW_OK) return e;
    sw_design_set_reference(&c->s, u_ref, ud_ref);
    return SW_OK;
}

sw_error_t sw_set_pose(sw_controller_t *c, const sw_real u_ref[2])
{
    sw_error_t e;
    if (c == NULL || u_ref == NULL) return SW_ERR_NULL;
    if (!sw_ready(c)) return SW_ERR_NOT_INIT;
    if ((e = sw_check(u_ref, 2, (sw_real)SW_U_MAX)) != SW_OK) return e;
    sw_design_set_pose(&c->s, u_ref);
    return SW_OK;
}

static sw_error_t sw_check_update(const sw_controller_t *c, double t, const sw_frame_t *frame)
{
    sw_error_t e;
    if ((e = sw_check_time(t)) != SW_OK) return e;
    if (c->have_t && t < c->t_last) return SW_ERR_TIME;
    if (frame == NULL) return SW_OK;
    if (!isfinite(frame->t_exposure)) return SW_ERR_NONFINITE;
    if ((e = sw_check(frame->u, 2, (sw_real)SW_U_MAX)) != SW_OK) return e;
    if (frame->t_exposure > t || frame->t_exposure < t - SW_LATENCY_MAX) return SW_ERR_RANGE;
    return SW_OK;
}

sw_error_t sw_update(sw_controller_t *c, double t, const sw_frame_t *frame, sw_output_t *out)
{
    sw_error_t e;
    uint32_t flags;
    int i, finite = 1;
    if (out == NULL) return SW_ERR_NULL;
    if (c == NULL) {
        sw_safe(NULL, out, SW_FLAG_REFUSED);
        return SW_ERR_NULL;
    }
    if (!sw_ready(c)) {
        sw_safe(NULL, out, SW_FLAG_REFUSED);
        return SW_ERR_NOT_INIT;
    }
    if ((e = sw_check_update(c, t, frame)) != SW_OK) {
        sw_safe(c, out, SW_FLAG_REFUSED);
        return e;
    }
    flags = sw_design_update(&c->s, t, frame, out);
    c->have_t = 1;
    c->t_last = t;
    for (i = 0; i < SW_NT; i++)
        if (!isfinite(out->tensions[i]) || !isfinite(out->travel[i])) finite = 0;
    if (!finite || !isfinite(out->u_est[0]) || !isfinite(out->u_est[1])) {
        int iterations = out->qp_iterations, status = out->qp_status;
        sw_safe(c, out, flags | SW_FLAG_OUTPUT_CLAMPED); /* never command a NaN */
        out->qp_iterations = iterations;
        out->qp_status = status;
        return SW_WARN_OUTPUT;
    }
    for (i = 0; i < SW_NT; i++) {
        c->safe_tensions[i] = out->tensions[i];
        c->safe_travel[i] = out->travel[i];
    }
    c->safe_u_est[0] = out->u_est[0];
    c->safe_u_est[1] = out->u_est[1];
    out->flags = flags;
    return (flags & SW_FLAG_QP_FAILED) ? SW_WARN_QP : SW_OK;
}
