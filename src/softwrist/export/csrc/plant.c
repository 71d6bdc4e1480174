/* The constant-curvature plant's RK4 step: softwrist.simulation.plant.CCPlant in C.
   A fixed source shipped as package data: softwrist.export.plant_c.plant_source() writes the
   constants (MAX_TENDONS, MAX_TERMS, NEAR_R, FAR_R, DIV_LIMIT) and <math.h> before it, and the
   wrist's numbers are data (sw_wrist, softwrist.export.plant_c.wrist_data). */
#ifndef MAX_TENDONS
#error "plant.c is compiled after the constants of softwrist.export.plant_c.plant_source()"
#endif

#define RANGE_STOP 2
#define DIVERGED 1

typedef struct { int n; double cm0, cw0; double c[4 * MAX_TERMS]; } sw_series;
typedef struct {
    int nt;
    double kb, beta, s11, s12, s22;
    double bx[MAX_TENDONS], by[MAX_TENDONS];
    sw_series near, far;
} sw_wrist;

int swp_steps(const sw_wrist *w, double *x, int n, double dt, const double *drive, int travel,
              double k_t, int *status);
int swp_motor_steps(const sw_wrist *w, double *x, double *motor, int n, double dt,
                    const double *cfg, double k_t, int *status);

/* m, m', w, w' of CompiledWrist.profile; nonzero when |a| needs the closed form. */
static int profile(const sw_wrist *wr, double a, double *m, double *dm, double *w, double *dw) {
    double x2 = a * a, pm = 0.0, pw = 0.0, pdm = 0.0, pdw = 0.0;
    const sw_series *h = x2 <= NEAR_R * NEAR_R ? &wr->near : &wr->far;
    const double *c = h->c;
    int i;
    if (h == &wr->far && fabs(a) >= FAR_R) return 1;
    for (i = 0; i < h->n; ++i, c += 4) {
        pm = pm * x2 + c[0]; pw = pw * x2 + c[1];
        pdm = pdm * x2 + c[2]; pdw = pdw * x2 + c[3];
    }
    *m = pm * x2 + h->cm0; *w = pw * x2 + h->cw0;
    *dm = pdm * a; *dw = pdw * a;
    return 0;
}

/* x' of CCPlant._rhs: tensions of the drive (travel: series-elastic law), Q = B F, u''. */
static int rhs(const sw_wrist *wr, const double *x, const double *drive, int travel,
               double k_t, double *out) {
    double ux = x[0], uy = x[1], vx = x[2], vy = x[3], qx = 0.0, qy = 0.0;
    double a, ex, ey, m, dm, w, dw, pr, tr, mw_a, radial, tang, bx, by, d;
    double m11, m12, m22, fx, fy, det, f, s;
    int i;
    for (i = 0; i < wr->nt; ++i) {
        if (travel) {
            s = drive[i] - (wr->bx[i] * ux + wr->by[i] * uy);
            f = k_t * (0.0 > s ? 0.0 : s);
        } else {
            f = drive[i];
        }
        qx += wr->bx[i] * f;
        qy += wr->by[i] * f;
    }
    a = hypot(ux, uy);
    if (a > 0.0) { ex = ux / a; ey = uy / a; } else { ex = 1.0; ey = 0.0; }
    if (profile(wr, a, &m, &dm, &w, &dw)) return RANGE_STOP;
    pr = ex * vx + ey * vy;
    tr = -ey * vx + ex * vy;
    mw_a = a > 0.0 ? (m - w) / a : 0.0;
    radial = 0.5 * dm * pr * pr + (mw_a - 0.5 * dw) * tr * tr;
    tang = dw * pr * tr;
    bx = (radial * ex - tang * ey) + wr->kb * ux + wr->beta * vx;
    by = (radial * ey + tang * ex) + wr->kb * uy + wr->beta * vy;
    d = m - w;
    m11 = w + d * ex * ex + wr->s11; m12 = d * ex * ey + wr->s12; m22 = w + d * ey * ey + wr->s22;
    fx = qx - bx; fy = qy - by;
    det = m11 * m22 - m12 * m12;
    out[0] = vx; out[1] = vy;
    out[2] = (m22 * fx - m12 * fy) / det;
    out[3] = (m11 * fy - m12 * fx) / det;
    return 0;
}

/* One classical RK4 step of CCPlant.step; x is left unchanged on RANGE_STOP. */
static int rk4(const sw_wrist *w, double *x, double h, const double *drive, int travel,
               double k_t) {
    double k1[4], k2[4], k3[4], k4[4], y[4], h2 = h / 2, h6 = h / 6;
    int i;
    if (rhs(w, x, drive, travel, k_t, k1)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h2 * k1[i];
    if (rhs(w, y, drive, travel, k_t, k2)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h2 * k2[i];
    if (rhs(w, y, drive, travel, k_t, k3)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) y[i] = x[i] + h * k3[i];
    if (rhs(w, y, drive, travel, k_t, k4)) return RANGE_STOP;
    for (i = 0; i < 4; ++i) x[i] = x[i] + h6 * (((k1[i] + 2 * k2[i]) + 2 * k3[i]) + k4[i]);
    return 0;
}

static int diverged(const double *x) {
    int i;
    for (i = 0; i < 4; ++i)
        if (!isfinite(x[i])) return 1;
    return hypot(x[0], x[1]) > DIV_LIMIT;
}

/* StepperBank.advance: trapezoidal motors in discrete time, travel in whole microsteps. */
static void motors(int nt, double *pos, double *vel, const double *tgt, double *travel,
                   double dt, const double *cfg) {
    double vmax = cfg[0], amax = cfg[1], spm = cfg[2], dv = amax * dt, p, v, d, want, lim, acc;
    int i;
    for (i = 0; i < nt; ++i) {
        p = pos[i]; v = vel[i]; d = tgt[i] - p;
        if (d == 0.0 && v == 0.0) continue;
        if (fabs(d) <= fabs(v) * dt && fabs(v) <= dv) {
            pos[i] = tgt[i]; vel[i] = 0.0;
        } else {
            lim = sqrt(2.0 * amax * fabs(d));
            want = copysign(lim < vmax ? lim : vmax, d);
            acc = want - v;
            acc = acc < dv ? acc : dv;
            acc = acc > -dv ? acc : -dv;
            v = v + acc;
            pos[i] = p + v * dt; vel[i] = v;
        }
        travel[i] = nearbyint(pos[i]) / spm;
    }
}

/* n steps of dt under a fixed drive (travel != 0: travel [m] on tendons of k_t). Returns the
   steps done; *status: 0, DIVERGED (after the last step done) or RANGE_STOP (the next step
   needs the reference; nothing of it was done). */
int swp_steps(const sw_wrist *w, double *x, int n, double dt, const double *drive, int travel,
              double k_t, int *status) {
    int j;
    *status = 0;
    for (j = 0; j < n; ++j) {
        if (rk4(w, x, dt, drive, travel, k_t)) { *status = RANGE_STOP; return j; }
        if (diverged(x)) { *status = DIVERGED; return j + 1; }
    }
    return n;
}

/* n steps of dt, each moving the motors and then the wrist on their travel; as swp_steps.
   motor = positions [microsteps], speeds [microsteps/s], targets [microsteps], travel [m],
   nt each; cfg = max speed [steps/s], max acceleration [steps/s^2], steps per metre. On
   RANGE_STOP the motors of the step not done are restored. */
int swp_motor_steps(const sw_wrist *w, double *x, double *motor, int n, double dt,
                    const double *cfg, double k_t, int *status) {
    int nt = w->nt, i, j;
    double saved[4 * MAX_TENDONS], *pos = motor, *vel = motor + nt, *tgt = motor + 2 * nt;
    double *travel = motor + 3 * nt;
    *status = 0;
    for (j = 0; j < n; ++j) {
        for (i = 0; i < 4 * nt; ++i) saved[i] = motor[i];
        motors(nt, pos, vel, tgt, travel, dt, cfg);
        if (rk4(w, x, dt, travel, 1, k_t)) {
            for (i = 0; i < 4 * nt; ++i) motor[i] = saved[i];
            *status = RANGE_STOP;
            return j;
        }
        if (diverged(x)) { *status = DIVERGED; return j + 1; }
    }
    return n;
}
