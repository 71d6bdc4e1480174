/* sw_qp: Goldfarb-Idnani dual active-set QP solver, bounded and non-recursive (see sw_qp.h). */
#ifdef SW_QP_STANDALONE
#include "sw_qp.h"
#else
#include "softwrist.h"
#endif

#include <math.h>
#include <stddef.h>

#ifdef SW_SINGLE
#define QC(x) x##f
#define QSQRT sqrtf
#define QPD_TOL 1e-7f
#else
#define QC(x) x
#define QSQRT sqrt
#define QPD_TOL 1e-14
#endif

#define SW_QP_READY 0x51505244u

static int finite_r(sw_real v) { return v == v && v - v == QC(0.0); }

/* A bound is present when |b| < SW_QP_INF (an upper bound of -Inf is absent too). */
static int present(sw_real b) { return b < SW_QP_INF && b > -SW_QP_INF; }
static int has_upper(sw_real bu) { return present(bu); }
static int has_lower(sw_real bl) { return present(bl); }

/* Per-constraint flags of one solve (set once from the bounds, the working set kept in step). */
#define K_UP 1u  /* upper bound present */
#define K_LO 2u  /* lower bound present */
#define K_EQ 4u  /* both present and bu - bl <= SW_QP_EQ_TOL: an equality, never dropped */
#define K_ACT 8u /* in the working set */

/* Right-hand side of side s of constraint i, written as (s a_i)' x <= rhs. */
static sw_real rhs_of(const sw_real *bu, const sw_real *bl, int i, int s)
{
    return s > 0 ? bu[i] : -bl[i];
}

/* a_i' v for constraint i (a simple bound when i < ms). */
static sw_real normal_dot(const sw_qp_t *q, int i, const sw_real *v)
{
    const sw_real *a;
    sw_real acc = QC(0.0);
    int j;
    if (i < q->ms) {
        return v[i];
    }
    a = q->A + (ptrdiff_t)(i - q->ms) * q->n;
    for (j = 0; j < SW_QP_NMAX && j < q->n; ++j) {
        acc += a[j] * v[j];
    }
    return acc;
}

/* d = J' (s a_i). */
static void jt_normal(const sw_qp_t *q, int i, int s, sw_real *d)
{
    int j, k;
    for (k = 0; k < SW_QP_NMAX && k < q->n; ++k) {
        sw_real acc = QC(0.0);
        if (i < q->ms) {
            acc = q->J[i][k];
        } else {
            const sw_real *a = q->A + (ptrdiff_t)(i - q->ms) * q->n;
            for (j = 0; j < SW_QP_NMAX && j < q->n; ++j) {
                acc += q->J[j][k] * a[j];
            }
        }
        d[k] = s > 0 ? acc : -acc;
    }
}

/* Givens rotation (c, s) with c a + s b = h >= 0 and -s a + c b = 0. */
static void givens(sw_real a, sw_real b, sw_real *c, sw_real *s)
{
    sw_real h = QSQRT(a * a + b * b);
    if (h == QC(0.0)) {
        *c = QC(1.0);
        *s = QC(0.0);
    } else {
        *c = a / h;
        *s = b / h;
    }
}

/* Rotate columns j and k of J by (c, s). */
static void rotate_j(sw_qp_t *q, int j, int k, sw_real c, sw_real s)
{
    int i;
    for (i = 0; i < SW_QP_NMAX && i < q->n; ++i) {
        sw_real a = q->J[i][j];
        sw_real b = q->J[i][k];
        q->J[i][j] = c * a + s * b;
        q->J[i][k] = c * b - s * a;
    }
}

/* Append constraint i (side s) with d = J'(s a_i) to the working set; u is its multiplier. */
static void add_active(sw_qp_t *q, int i, int s, sw_real *d, sw_real u)
{
    int j, p = q->nact;
    for (j = SW_QP_NMAX - 1; j > 0; --j) {
        sw_real c, sn, a, b;
        if (j >= q->n || j <= p) {
            continue;
        }
        a = d[j - 1];
        b = d[j];
        givens(a, b, &c, &sn);
        rotate_j(q, j - 1, j, c, sn);
        d[j - 1] = c * a + sn * b;
        d[j] = QC(0.0);
    }
    for (j = 0; j < SW_QP_NMAX && j <= p; ++j) {
        q->R[j][p] = d[j];
    }
    q->act[p] = i;
    q->side[p] = s;
    q->u[p] = u;
    q->nact = p + 1;
}

/* Remove the working-set entry at position l, restoring R to upper triangular form. */
static void drop_active(sw_qp_t *q, int l)
{
    int k, j, nq = q->nact - 1;
    for (k = l; k < SW_QP_NMAX - 1 && k < nq; ++k) {
        for (j = 0; j < SW_QP_NMAX && j <= k + 1; ++j) {
            q->R[j][k] = q->R[j][k + 1];
        }
        q->act[k] = q->act[k + 1];
        q->side[k] = q->side[k + 1];
        q->u[k] = q->u[k + 1];
    }
    for (k = l; k < SW_QP_NMAX - 1 && k < nq; ++k) {
        sw_real c, s;
        givens(q->R[k][k], q->R[k + 1][k], &c, &s);
        for (j = k; j < SW_QP_NMAX && j < nq; ++j) {
            sw_real a = q->R[k][j];
            sw_real b = q->R[k + 1][j];
            q->R[k][j] = c * a + s * b;
            q->R[k + 1][j] = c * b - s * a;
        }
        q->R[k + 1][k] = QC(0.0);
        rotate_j(q, k, k + 1, c, s);
    }
    q->nact = nq;
}

/* The minimiser x of the cost with the working set held as equalities, and its multipliers u:
   with y1 = R^-T b and g = J'f, x = J1 y1 - J2 J2' f and R u = -(y1 + J1' f). */
static void working_point(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                          sw_real *x)
{
    sw_real y[SW_QP_NMAX] = {QC(0.0)}, g[SW_QP_NMAX] = {QC(0.0)};
    int i, k, n = q->n, p = q->nact;
    for (k = 0; k < SW_QP_NMAX && k < n; ++k) {
        g[k] = QC(0.0);
        for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
            g[k] += q->J[i][k] * f[i];
        }
    }
    for (k = 0; k < SW_QP_NMAX && k < p; ++k) {
        sw_real acc = rhs_of(bu, bl, q->act[k], q->side[k]);
        for (i = 0; i < SW_QP_NMAX && i < k; ++i) {
            acc -= q->R[i][k] * y[i];
        }
        y[k] = acc / q->R[k][k];
    }
    for (k = p; k < SW_QP_NMAX && k < n; ++k) {
        y[k] = -g[k];
    }
    for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
        sw_real acc = QC(0.0);
        for (k = 0; k < SW_QP_NMAX && k < n; ++k) {
            acc += q->J[i][k] * y[k];
        }
        x[i] = acc;
    }
    for (k = SW_QP_NMAX - 1; k >= 0; --k) {
        sw_real acc;
        if (k >= p) {
            continue;
        }
        acc = -(y[k] + g[k]);
        for (i = k + 1; i < SW_QP_NMAX && i < p; ++i) {
            acc -= q->R[k][i] * q->u[i];
        }
        q->u[k] = acc / q->R[k][k];
    }
}

void sw_qp_cold(sw_qp_t *q)
{
    if (q != NULL) {
        q->nact = 0;
    }
}

sw_qp_status_t sw_qp_setup(sw_qp_t *q, int n, int m, int ms, const sw_real *H, const sw_real *A,
                           int iter_limit)
{
    int i, j, k;
    if (q == NULL) {
        return SW_QP_BAD_SETUP;
    }
    q->ready = 0u;
    q->nact = 0;
    if (H == NULL || n < 1 || n > SW_QP_NMAX || m < 0 || m > SW_QP_MMAX || ms < 0 || ms > m ||
        ms > n || (m > ms && A == NULL)) {
        return SW_QP_BAD_SETUP;
    }
    q->H = H;
    q->A = A;
    q->n = n;
    q->m = m;
    q->ms = ms;
    q->iter_limit = iter_limit < 1 ? 1 : (iter_limit > SW_QP_ITER_MAX ? SW_QP_ITER_MAX : iter_limit);
    for (i = 0; i < SW_QP_MMAX && i < m - ms; ++i) {
        for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
            if (!finite_r(A[(ptrdiff_t)i * n + j])) {
                return SW_QP_BAD_SETUP;
            }
        }
    }
    /* Cholesky H = L L' (L in R as scratch), from the lower triangle of H. */
    for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
        sw_real s = H[(ptrdiff_t)j * n + j];
        sw_real hjj = s;
        for (k = 0; k < SW_QP_NMAX && k < j; ++k) {
            s -= q->R[j][k] * q->R[j][k];
        }
        if (!finite_r(s) || !(s > QPD_TOL * hjj)) {
            return SW_QP_BAD_SETUP;
        }
        q->R[j][j] = QSQRT(s);
        for (i = j + 1; i < SW_QP_NMAX && i < n; ++i) {
            sw_real v = H[(ptrdiff_t)i * n + j];
            for (k = 0; k < SW_QP_NMAX && k < j; ++k) {
                v -= q->R[i][k] * q->R[j][k];
            }
            if (!finite_r(v)) {
                return SW_QP_BAD_SETUP;
            }
            q->R[i][j] = v / q->R[j][j];
        }
    }
    /* L^-1 (lower) by forward substitution, transposed into J0 = L^-T. */
    for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
        for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
            q->J0[j][i] = QC(0.0);
        }
        q->J0[j][j] = QC(1.0) / q->R[j][j];
        for (i = j + 1; i < SW_QP_NMAX && i < n; ++i) {
            sw_real acc = QC(0.0);
            for (k = j; k < SW_QP_NMAX && k < i; ++k) {
                acc += q->R[i][k] * q->J0[j][k];
            }
            q->J0[j][i] = -acc / q->R[i][i];
        }
    }
    q->ready = SW_QP_READY;
    return SW_QP_OPTIMAL;
}

/* Re-enter the remembered working set, then drop entries whose multipliers have the wrong
   sign until the point is dual feasible. Returns the drops made. */
static int warm_start(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                      unsigned char *kind, sw_real *x)
{
    int wl[SW_QP_NMAX], ws[SW_QP_NMAX];
    sw_real d[SW_QP_NMAX];
    int i, j, k, nw = q->nact, n = q->n, drops = 0;
    for (k = 0; k < SW_QP_NMAX && k < nw; ++k) {
        wl[k] = q->act[k];
        ws[k] = q->side[k];
    }
    for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
        for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
            q->J[i][j] = q->J0[i][j];
        }
    }
    q->nact = 0;
    for (k = 0; k < SW_QP_NMAX && k < nw; ++k) {
        sw_real dz = QC(0.0), dn = QC(0.0);
        int c = wl[k], s = ws[k];
        if (c < 0 || c >= q->m || (kind[c] & (s > 0 ? K_UP : K_LO)) == 0u) {
            continue;
        }
        jt_normal(q, c, s, d);
        for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
            dn += d[j] * d[j];
            if (j >= q->nact) {
                dz += d[j] * d[j];
            }
        }
        if (dz > SW_QP_DEP_TOL * dn) {
            add_active(q, c, s, d, QC(0.0));
        }
    }
    working_point(q, f, bu, bl, x);
    for (k = 0; k < SW_QP_NMAX; ++k) {
        int l = -1;
        sw_real worst = QC(0.0);
        for (j = 0; j < SW_QP_NMAX && j < q->nact; ++j) {
            if ((kind[q->act[j]] & K_EQ) == 0u && q->u[j] < worst) {
                worst = q->u[j];
                l = j;
            }
        }
        if (l < 0) {
            break;
        }
        drop_active(q, l);
        working_point(q, f, bu, bl, x);
        ++drops;
    }
    for (k = 0; k < SW_QP_NMAX && k < q->nact; ++k) {
        kind[q->act[k]] |= K_ACT;
    }
    return drops;
}

sw_qp_status_t sw_qp_solve(sw_qp_t *q, const sw_real *f, const sw_real *bu, const sw_real *bl,
                           sw_real *x, sw_real *lam, int *iterations)
{
    sw_real d[SW_QP_NMAX], z[SW_QP_NMAX], r[SW_QP_NMAX];
    unsigned char kind[SW_QP_MMAX];
    sw_qp_status_t status = SW_QP_ITER_LIMIT;
    int i, j, k, it = 0, n, m, stop = 0;
    if (iterations != NULL) {
        *iterations = 0;
    }
    if (q == NULL || q->ready != SW_QP_READY) {
        return SW_QP_BAD_SETUP;
    }
    n = q->n;
    m = q->m;
    for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
        x[i] = QC(0.0);
    }
    for (i = 0; i < SW_QP_MMAX && i < m; ++i) {
        lam[i] = QC(0.0);
    }
    if (f == NULL || bu == NULL || bl == NULL) {
        q->nact = 0;
        return SW_QP_NONFINITE;
    }
    for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
        if (!finite_r(f[i])) {
            q->nact = 0;
            return SW_QP_NONFINITE;
        }
    }
    for (i = 0; i < SW_QP_MMAX && i < m; ++i) {
        if (bu[i] != bu[i] || bl[i] != bl[i]) {
            q->nact = 0;
            return SW_QP_NONFINITE;
        }
        kind[i] = (unsigned char)((has_upper(bu[i]) ? K_UP : 0u) | (has_lower(bl[i]) ? K_LO : 0u));
        if (kind[i] == (K_UP | K_LO)) {
            if (bl[i] - bu[i] > SW_QP_PRIMAL_TOL) {
                q->nact = 0;
                return SW_QP_INFEASIBLE;
            }
            if (bu[i] - bl[i] <= SW_QP_EQ_TOL) {
                kind[i] = (unsigned char)(kind[i] | K_EQ);
            }
        }
    }
    it = warm_start(q, f, bu, bl, kind, x);
    for (k = 0; k < SW_QP_ITER_MAX; ++k) {
        sw_real best = SW_QP_PRIMAL_TOL, uplus = QC(0.0);
        int p = -1, ps = 0, step;
        /* the most violated constraint outside the working set */
        for (i = 0; i < SW_QP_MMAX && i < m; ++i) {
            sw_real ax;
            if ((kind[i] & K_ACT) != 0u || (kind[i] & (K_UP | K_LO)) == 0u) {
                continue;
            }
            ax = normal_dot(q, i, x);
            if ((kind[i] & K_UP) != 0u && ax - bu[i] > best) {
                best = ax - bu[i];
                p = i;
                ps = 1;
            }
            if ((kind[i] & K_LO) != 0u && bl[i] - ax > best) {
                best = bl[i] - ax;
                p = i;
                ps = -1;
            }
        }
        if (p < 0) {
            status = SW_QP_OPTIMAL;
            break;
        }
        /* add p: partial steps drop blocking constraints, a full step adds p */
        for (step = 0; step <= SW_QP_NMAX; ++step) {
            sw_real dz = QC(0.0), dn = QC(0.0), t1 = SW_QP_INF, t2 = SW_QP_INF, t;
            int l = -1, dep;
            if (it >= q->iter_limit) {
                stop = 1;
                break;
            }
            ++it;
            jt_normal(q, p, ps, d);
            for (j = 0; j < SW_QP_NMAX && j < n; ++j) {
                dn += d[j] * d[j];
                if (j >= q->nact) {
                    dz += d[j] * d[j];
                }
            }
            dep = !(dz > SW_QP_DEP_TOL * dn);
            for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
                z[i] = QC(0.0);
                if (!dep) {
                    for (j = q->nact; j < SW_QP_NMAX && j < n; ++j) {
                        z[i] -= q->J[i][j] * d[j];
                    }
                }
            }
            for (j = SW_QP_NMAX - 1; j >= 0; --j) {
                sw_real acc;
                if (j >= q->nact) {
                    continue;
                }
                acc = d[j];
                for (i = j + 1; i < SW_QP_NMAX && i < q->nact; ++i) {
                    acc -= q->R[j][i] * r[i];
                }
                r[j] = acc / q->R[j][j];
            }
            for (j = 0; j < SW_QP_NMAX && j < q->nact; ++j) {
                if (r[j] > QC(0.0) && (kind[q->act[j]] & K_EQ) == 0u && q->u[j] / r[j] < t1) {
                    t1 = q->u[j] / r[j];
                    l = j;
                }
            }
            if (!dep) {
                t2 = ((sw_real)ps * normal_dot(q, p, x) - rhs_of(bu, bl, p, ps)) / dz;
                if (t2 < QC(0.0)) {
                    t2 = QC(0.0);
                }
            } else if (l < 0) {
                status = SW_QP_INFEASIBLE;
                stop = 1;
                break;
            }
            t = (dep || t1 < t2) ? t1 : t2;
            for (i = 0; i < SW_QP_NMAX && i < n; ++i) {
                x[i] += t * z[i];
            }
            for (j = 0; j < SW_QP_NMAX && j < q->nact; ++j) {
                q->u[j] -= t * r[j];
            }
            uplus += t;
            if (!dep && !(t1 < t2)) {
                add_active(q, p, ps, d, uplus);
                kind[p] = (unsigned char)(kind[p] | K_ACT);
                working_point(q, f, bu, bl, x);
                break;
            }
            kind[q->act[l]] = (unsigned char)(kind[q->act[l]] & ~K_ACT);
            drop_active(q, l);
        }
        if (stop) {
            break;
        }
    }
    for (k = 0; k < SW_QP_NMAX && k < q->nact; ++k) {
        lam[q->act[k]] = q->side[k] > 0 ? q->u[k] : -q->u[k];
    }
    if (iterations != NULL) {
        *iterations = it;
    }
    if (status != SW_QP_OPTIMAL) {
        q->nact = 0;
    }
    return status;
}
