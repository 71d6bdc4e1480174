/* board.h - the board layer of the softwrist ARM firmware (firmware/arm/README.md).
 *
 * A board file (board_mps2.c for QEMU's MPS2 AN386, board_nucleo_f446.c for an STM32
 * Nucleo-F446RE) implements these functions, the vector table and the reset handler, and calls
 * the two handlers of softwrist_arm.c from its timer interrupts: fw_step_isr() at
 * FW_STEP_HZ (high priority) and fw_control_isr() at FW_CONTROL_HZ (lower priority, so step
 * pulses keep their timing while the controller runs). Nothing else is board-specific.
 */
#ifndef SOFTWRIST_BOARD_H
#define SOFTWRIST_BOARD_H
#include <stdint.h>

#define FW_STEP_HZ 10000u   /* step-generation rate [Hz] */
#define FW_CONTROL_HZ 1000u /* controller update and motion-profile rate [Hz] */

/* Clocks, FPU, pins (drivers disabled, DIR high), UART at `baud`; interrupts still off. */
void board_init(uint32_t baud);
/* Start both timers and enable interrupts. */
void board_start_timers(void);
/* The next received byte, or -1 if none is waiting (never blocks). */
int board_uart_getc(void);
/* Send n bytes (blocks while the transmitter is busy). */
void board_uart_write(const char *data, uint32_t n);
/* Sleep until the next interrupt (a received byte or a timer tick). */
void board_wait(void);
/* Inside fw_control_isr: nonzero if the next control tick is already pending (an overrun). */
int board_control_overran(void);
/* Drive the STEP pins of the motors in `mask` (bit i: motor i) high; board_step_low: all low. */
void board_step_high(uint32_t mask);
void board_step_low(void);
/* DIR pin of motor i: forward (1) or backward (0). */
void board_dir(uint32_t motor, int forward);
/* The drivers' shared ENABLE line (active low on A4988/DRV8825/TMC2209). */
void board_drivers(int on);
/* A free-running 24-bit up-counter of core cycles for timing (SysTick; 0 if none). */
uint32_t board_cycles(void);

/* Implemented by softwrist_arm.c, called from the board's timer interrupts. */
void fw_step_isr(void);
void fw_control_isr(void);
int fw_main(void);

/* A Cortex-M vector table of n entries: the initial stack pointer (entry 0), then the handlers of
 * exceptions 1..n-1 (entry 16 + k is IRQ k; handler[15 + k]). Kept apart so that ISO C never
 * converts a function pointer to an object pointer. */
#define BOARD_VECTOR_TABLE(n)                                                                      \
    struct {                                                                                       \
        uint32_t *stack;                                                                           \
        void (*handler[(n) - 1])(void);                                                            \
    }

static inline void board_irq_off(void) { __asm__ volatile("cpsid i" ::: "memory"); }
static inline void board_irq_on(void) { __asm__ volatile("cpsie i" ::: "memory"); }
#endif
