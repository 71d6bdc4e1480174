/* Instruction counts of sw_qp_solve on the Cortex-M4F under QEMU (bench_qp_solver.py --m4f).
 * Bare-metal image for `qemu-system-arm -M mps2-an386 -icount shift=0 -semihosting`: the vector
 * table and reset below, SysTick at the 25 MHz system clock as the counter (calibrated against a
 * loop of 200,000 instructions), results printed through semihosting. The problems come from the
 * generated qp_m4f_data.h: QP_GROUPS solvers, each with its H, A, sizes and recorded solves. */
#include <stdint.h>

#include "sw_qp.h"
/* after sw_qp.h: the data use sw_real */
#include "qp_m4f_data.h"

#define REG(addr) (*(volatile uint32_t *)(addr))
#define SYST_CSR REG(0xE000E010u)
#define SYST_RVR REG(0xE000E014u)
#define SYST_CVR REG(0xE000E018u)
#define SCB_CPACR REG(0xE000ED88u)

static uint32_t ticks(void) { return 0xFFFFFFu - (SYST_CVR & 0xFFFFFFu); }

static void semihost(uint32_t op, const void *arg)
{
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
}

static void put(const char *s) { semihost(0x04u, s); }

static void put_u(uint32_t v)
{
    char buf[12];
    int i = 10;
    buf[11] = '\0';
    do {
        buf[i--] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v != 0u && i >= 0);
    put(&buf[i + 1]);
}

static sw_qp_t q;

static void run(void)
{
    static sw_real x[SW_QP_NMAX], lam[SW_QP_MMAX];
    uint32_t c0, calib, loops = 100000u;
    int g, k, it;
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* processor clock, no interrupt */
    c0 = ticks();
    __asm__ volatile("1: subs %0, %0, #1\n bne 1b" : "+r"(loops));
    calib = (ticks() - c0) & 0xFFFFFFu;
    put("calibration ");
    put_u(calib);
    put("\n");
    for (g = 0; g < QP_GROUPS; ++g) {
        const qp_group_t *p = &qp_groups[g];
        uint32_t worst = 0u, sum = 0u, failed = 0u, worst_it = 0u;
        if (sw_qp_setup(&q, p->n, p->m, p->n, p->H, p->A, 1000) != SW_QP_OPTIMAL) {
            put("setup refused\n");
            continue;
        }
        for (k = 0; k < p->count; ++k) {
            uint32_t t;
            sw_qp_status_t s;
            if (!p->warm[k]) {
                sw_qp_cold(&q);
            }
            c0 = ticks();
            s = sw_qp_solve(&q, p->f + k * p->n, p->bu + k * p->m, p->bl + k * p->m, x, lam, &it);
            t = (ticks() - c0) & 0xFFFFFFu;
            failed += s != SW_QP_OPTIMAL;
            sum += t;
            worst = t > worst ? t : worst;
            worst_it = (uint32_t)it > worst_it ? (uint32_t)it : worst_it;
        }
        put("group ");
        put_u((uint32_t)g);
        put(" n ");
        put_u((uint32_t)p->n);
        put(" m ");
        put_u((uint32_t)p->m);
        put(" solves ");
        put_u((uint32_t)p->count);
        put(" worst ");
        put_u(worst);
        put(" sum ");
        put_u(sum);
        put(" iterations ");
        put_u(worst_it);
        put(" failed ");
        put_u(failed);
        put("\n");
    }
}

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
void Reset_Handler(void);
void Fault_Handler(void);

void Fault_Handler(void)
{
    put("fault\n");
    semihost(0x18u, (const void *)0x20026u);
    for (;;) {
    }
}

__attribute__((section(".isr_vector"), used)) static const void *const vectors[16] = {
    &_estack, (const void *)Reset_Handler, (const void *)Fault_Handler,
    (const void *)Fault_Handler, (const void *)Fault_Handler, (const void *)Fault_Handler,
    (const void *)Fault_Handler,
};

void Reset_Handler(void)
{
    uint32_t *src = &_sidata, *dst = &_sdata;
    for (; dst < &_edata; ++dst, ++src) {
        *dst = *src;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    SCB_CPACR |= 0xFu << 20; /* CP10, CP11: the FPU */
    __asm__ volatile("dsb\n isb");
    run();
    semihost(0x18u, (const void *)0x20026u); /* SYS_EXIT, ADP_Stopped_ApplicationExit */
    for (;;) {
    }
}
