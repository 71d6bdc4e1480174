/* Timing harness of bench_qp_solver.py: replays one solver's recorded solves in order (the warm
 * starts as recorded) and times each sw_qp_solve with clock_gettime, so no ctypes call is in the
 * measured time. For each solve the fastest of `repeats` replays is kept [ns]. */
#define _POSIX_C_SOURCE 199309L
#include <time.h>

#include "sw_qp.h"

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int sw_qp_time(const sw_real *H, const sw_real *A, int n, int m, int ms, int count,
               const sw_real *f, const sw_real *bu, const sw_real *bl, const int *warm,
               int repeats, double *ns, sw_real *x)
{
    sw_qp_t q;
    sw_real lam[SW_QP_MMAX];
    int r, k, it;
    if (sw_qp_setup(&q, n, m, ms, H, A, 1000) != SW_QP_OPTIMAL) {
        return -1;
    }
    for (k = 0; k < count; ++k) {
        ns[k] = 1e30;
    }
    for (r = 0; r < repeats; ++r) {
        sw_qp_cold(&q);
        for (k = 0; k < count; ++k) {
            double t0, t1;
            if (!warm[k]) {
                sw_qp_cold(&q);
            }
            t0 = now_ns();
            (void)sw_qp_solve(&q, f + (long)k * n, bu + (long)k * m, bl + (long)k * m,
                              x + (long)k * n, lam, &it);
            t1 = now_ns();
            if (t1 - t0 < ns[k]) {
                ns[k] = t1 - t0;
            }
        }
    }
    return 0;
}
