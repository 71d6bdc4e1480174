/* softwrist_sim.c - run the compiled softwrist sketch under simavr, its UART on a pseudo-terminal.
 *
 *   softwrist_sim [-b BOOT_MS] [-s SPEED] [-e EVENTS] MCU FIRMWARE.elf
 *
 * MCU is atmega328p (Uno pinout) or atmega2560 (Mega pinout). The harness prints
 * "PTY /dev/pts/N" on stdout once the pseudo-terminal is ready; the host opens that path as it
 * would open /dev/ttyACM0. Like an Uno, the board resets each time the port is opened: for
 * BOOT_MS (default 100) of wall time the AVR is held in reset and the host's bytes are lost, then
 * the sketch starts (and sends its banner). Closing the port does not reset the board.
 *
 * The AVR runs paced to SPEED times wall-clock time (default 1: real time; 0: as fast as
 * possible). Bytes from the host enter the AVR's UART at the simulated baud rate (simavr models
 * the UART's bit timing; its XON/XOFF signals pace the input), bytes the sketch sends go to the pty.
 *
 * EVENTS (optional) receives one text line per event, written as it happens:
 *   R <cycle>                       the sketch starts after a reset
 *   S <cycle> <motor> <dir> <en>    rising edge on STEP of motor 0..3, DIR and ENABLE pin levels
 *   E <cycle> <level>               the shared ENABLE pin (active low) changed
 *   L <cycle>                       the sketch finished sending a line ('\n' left its UART)
 *   T <cycle> <wall_ns>             pacing mark: simulated cycles and wall time since start
 * where <cycle> counts simulated CPU cycles (16 MHz) since the harness started.
 *
 * Exit status: 0 on SIGTERM/SIGINT, 1 if the simulated CPU crashed, 2 on bad arguments.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

#ifndef SLICE_CYCLES
#define SLICE_CYCLES 1600       /* 100 us of simulated time between host I/O polls */
#endif
#define AHEAD_NS 1000000LL      /* sleep when the simulation is this far ahead of the wall */
#define MARK_NS 200000000LL     /* pacing marks in the event file */
#define BUF_BYTES 65536

typedef struct { char port; uint8_t bit; } pin_t;
typedef struct { const char *mcu; pin_t step[4], dir[4], enable; } board_t;

/* The CNC Shield V3 pinout of firmware/README.md: STEP D2 D3 D4 D12, DIR D5 D6 D7 D13, EN D8. */
static const board_t BOARDS[] = {
    {"atmega328p",
     {{'D', 2}, {'D', 3}, {'D', 4}, {'B', 4}},
     {{'D', 5}, {'D', 6}, {'D', 7}, {'B', 5}},
     {'B', 0}},
    {"atmega2560",
     {{'E', 4}, {'E', 5}, {'G', 5}, {'B', 6}},
     {{'E', 3}, {'H', 3}, {'H', 4}, {'B', 7}},
     {'H', 5}},
};

static avr_t *avr;
static FILE *events;
static volatile sig_atomic_t stopping;
static uint64_t cycle_base;   /* simulated cycles before the current avr->cycle origin */
static uint8_t step_level[4], dir_level[4], enable_level = 1;
static uint8_t in_buf[BUF_BYTES], out_buf[BUF_BYTES];
static size_t in_len, in_done, out_len;
static int xon;
static int dirty;  /* events written since the last flush */

static uint64_t now_cycle(void) { return cycle_base + avr->cycle; }

static int64_t wall_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void on_stop(int sig) { (void)sig; stopping = 1; }

/* ---- pins -------------------------------------------------------------------------------- */

static void on_step(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    int motor = (int)(intptr_t)param;
    uint8_t level = value ? 1 : 0;
    if (level && !step_level[motor] && events)
        {
        fprintf(events, "S %llu %d %u %u\n", (unsigned long long)now_cycle(), motor,
                dir_level[motor], enable_level);
        dirty = 1;
    }
    step_level[motor] = level;
}

static void on_dir(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    dir_level[(intptr_t)param] = value ? 1 : 0;
}

static void on_enable(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    uint8_t level = value ? 1 : 0;
    if (level != enable_level && events)
        {
        fprintf(events, "E %llu %u\n", (unsigned long long)now_cycle(), level);
        dirty = 1;
    }
    enable_level = level;
}

static void hook_pin(pin_t pin, avr_irq_notify_t fn, intptr_t param) {
    avr_irq_t *irq = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(pin.port), pin.bit);
    if (irq == NULL) {
        fprintf(stderr, "softwrist_sim: no IRQ for pin P%c%u\n", pin.port, pin.bit);
        exit(1);
    }
    avr_irq_register_notify(irq, fn, (void *)param);
}

/* ---- UART -------------------------------------------------------------------------------- */

static void feed_uart(void) {
    avr_irq_t *input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    while (xon && in_done < in_len) avr_raise_irq(input, in_buf[in_done++]);
    if (in_done == in_len) in_done = in_len = 0;
}

static void on_uart_out(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)param;
    if (out_len < BUF_BYTES) out_buf[out_len++] = (uint8_t)value;
    if (value == '\n' && events) {
        fprintf(events, "L %llu\n", (unsigned long long)now_cycle());
        dirty = 1;
    }
}

static void on_xon(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    xon = 1;
    feed_uart();
}

static void on_xoff(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq;
    (void)value;
    (void)param;
    xon = 0;
}

/* ---- the pty and its openers ---------------------------------------------------------------- */

/* Counts openers of the slave from inotify events; returns 1 when the count went from 0 to 1. */
static int track_openers(int watch, int *openers) {
    char buf[4096] __attribute__((aligned(__alignof__(struct inotify_event))));
    int opened = 0;
    for (;;) {
        ssize_t n = read(watch, buf, sizeof buf);
        if (n <= 0) break;
        for (char *p = buf; p < buf + n;) {
            struct inotify_event *ev = (struct inotify_event *)p;
            if (ev->mask & IN_OPEN) {
                if (++*openers == 1) opened = 1;
            } else if (*openers > 0) {
                --*openers;
            }
            p += sizeof *ev + ev->len;
        }
    }
    return opened;
}

static void read_host(int master, int keep) {
    uint8_t scratch[4096];
    uint8_t *dst = keep ? in_buf + in_len : scratch;
    size_t room = keep ? BUF_BYTES - in_len : sizeof scratch;
    if (room == 0) return;
    ssize_t n = read(master, dst, room);
    if (n > 0 && keep) in_len += (size_t)n;
}

static void write_host(int master, int connected) {
    if (!connected) {
        out_len = 0;
        return;
    }
    if (out_len == 0) return;
    ssize_t n = write(master, out_buf, out_len);
    if (n > 0) {
        memmove(out_buf, out_buf + n, out_len - (size_t)n);
        out_len -= (size_t)n;
    }
}

static void reset_board(void) {
    cycle_base += avr->cycle;
    avr_reset(avr);
    cycle_base -= avr->cycle;
    in_len = in_done = out_len = 0;
    if (events) {
        fprintf(events, "R %llu\n", (unsigned long long)now_cycle());
        dirty = 1;
    }
}

/* ---- main ---------------------------------------------------------------------------------- */

static int usage(const char *msg) {
    fprintf(stderr, "softwrist_sim: %s\nusage: softwrist_sim [-b BOOT_MS] [-s SPEED] "
                    "[-e EVENTS] atmega328p|atmega2560 FIRMWARE.elf\n", msg);
    return 2;
}

static const board_t *find_board(const char *mcu) {
    for (size_t i = 0; i < sizeof BOARDS / sizeof BOARDS[0]; i++)
        if (strcmp(BOARDS[i].mcu, mcu) == 0) return &BOARDS[i];
    return NULL;
}

static void setup_avr(const board_t *board, elf_firmware_t *fw) {
    avr_init(avr);
    avr->frequency = 16000000;
    avr_load_firmware(avr, fw);
    avr->frequency = 16000000;
    for (intptr_t i = 0; i < 4; i++) {
        hook_pin(board->step[i], on_step, i);
        hook_pin(board->dir[i], on_dir, i);
    }
    hook_pin(board->enable, on_enable, 0);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_out, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            on_xon, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            on_xoff, NULL);
    uint32_t flags = 0;  /* no stdio echo, no sleeping in the UART's polling detector */
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

static int open_pty(char *name, size_t size) {
    int master, slave;
    if (openpty(&master, &slave, NULL, NULL, NULL) < 0) return -1;
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    snprintf(name, size, "%s", ttyname(slave));
    close(slave);  /* the master sees a hang-up until the host opens the slave */
    fcntl(master, F_SETFL, fcntl(master, F_GETFL) | O_NONBLOCK);
    return master;
}

int main(int argc, char **argv) {
    long boot_ms = 100;
    double speed = 1.0;
    const char *events_path = NULL;
    int opt;
    while ((opt = getopt(argc, argv, "b:s:e:")) != -1) {
        if (opt == 'b') boot_ms = strtol(optarg, NULL, 10);
        else if (opt == 's') speed = strtod(optarg, NULL);
        else if (opt == 'e') events_path = optarg;
        else return usage("unknown option");
    }
    if (argc - optind != 2) return usage("needs MCU and FIRMWARE.elf");
    if (boot_ms < 0 || !(speed >= 0.0)) return usage("BOOT_MS and SPEED must be >= 0");
    const board_t *board = find_board(argv[optind]);
    if (board == NULL) return usage("MCU must be atmega328p or atmega2560");
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[optind + 1], &fw) != 0) return usage("cannot read the ELF file");
    avr = avr_make_mcu_by_name(board->mcu);
    if (avr == NULL) return usage("simavr does not know this MCU");
    if (events_path && (events = fopen(events_path, "w")) == NULL) return usage("cannot write EVENTS");
    setup_avr(board, &fw);

    char name[128];
    int master = open_pty(name, sizeof name);
    int watch = inotify_init1(IN_NONBLOCK | IN_CLOEXEC);
    if (master < 0 || watch < 0 || inotify_add_watch(watch, name, IN_OPEN | IN_CLOSE) < 0) {
        perror("softwrist_sim: pty");
        return 1;
    }
    signal(SIGTERM, on_stop);
    signal(SIGINT, on_stop);
    signal(SIGPIPE, SIG_IGN);
    printf("PTY %s\n", name);
    fflush(stdout);

    int openers = 0, connected = 0;
    int64_t start_ns = wall_ns(), boot_until = -1, next_mark = start_ns;
    int64_t anchor_ns = start_ns;
    uint64_t anchor_cycle = now_cycle();
    int status = 0;
    while (!stopping) {
        int64_t now = wall_ns();
        struct pollfd fds[2] = {{master, POLLIN, 0}, {watch, POLLIN, 0}};
        poll(fds, 2, 0);
        if ((fds[1].revents & POLLIN) && track_openers(watch, &openers))
            boot_until = now + boot_ms * 1000000LL;
        if (fds[0].revents & POLLHUP) openers = 0;
        connected = openers > 0;
        int readable = (fds[0].revents & POLLIN) != 0;
        if (boot_until >= 0) {  /* held in reset: the host's bytes are lost */
            if (readable) read_host(master, 0);
            if (now < boot_until) {
                usleep(1000);
                continue;
            }
            boot_until = -1;
            reset_board();
            anchor_ns = wall_ns();
            anchor_cycle = now_cycle();
        }
        if (readable) read_host(master, connected);
        feed_uart();
        uint64_t end = avr->cycle + SLICE_CYCLES;
        while (avr->cycle < end) {
            int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "softwrist_sim: simulated CPU stopped (state %d)\n", state);
                stopping = 1;
                status = 1;
                break;
            }
        }
        write_host(master, connected);
        now = wall_ns();
        if (events && now >= next_mark) {
            fprintf(events, "T %llu %lld\n", (unsigned long long)now_cycle(),
                    (long long)(now - start_ns));
            next_mark = now + MARK_NS;
            dirty = 1;
        }
        if (dirty) fflush(events);
        dirty = 0;
        if (speed > 0.0) {
            double sim_ns = (double)(now_cycle() - anchor_cycle) * 1e9 / 16e6 / speed;
            int64_t ahead = (int64_t)sim_ns - (now - anchor_ns);
            if (ahead > AHEAD_NS) {
                struct timespec ts = {ahead / 1000000000LL, ahead % 1000000000LL};
                nanosleep(&ts, NULL);
            }
        }
    }
    if (events) {
        fprintf(events, "T %llu %lld\n", (unsigned long long)now_cycle(),
                (long long)(wall_ns() - start_ns));
        fclose(events);
    }
    close(watch);
    close(master);
    return status;
}
