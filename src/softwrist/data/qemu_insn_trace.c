/* qemu_insn_trace.c - a QEMU TCG plugin that records executed instructions and data reads.
 *
 * Used by softwrist.export.cycle_trace: built with the host's C compiler as a shared object and
 * loaded with `qemu-system-arm ... -plugin qemu_insn_trace.so,start=A,stop=B,out=FILE[,select=S]`
 * (up to MAX_PAIRS start/stop arguments, pair i the i-th of each). Between each execution of the
 * instruction at A (a function's entry) and the next execution of the one at B (the instruction
 * after its call), it writes little-endian uint32 pairs to FILE: (pc, 16 i) per executed
 * instruction, (address, 16 i + 1) per data read, (address, 16 i + 2) per data write, and
 * (0, 16 i + 3) at the end of each window of pair i; an instruction inside the windows of two
 * pairs (an interrupt inside a traced call) is recorded for each. S, if given, is a file of one
 * byte per window of pair 0 (0: skip window k, nonzero: record it; later windows are skipped).
 *
 * The plugin API (QEMU_PLUGIN_VERSION 1, QEMU 7.x) is declared here: Debian ships no
 * qemu-plugin.h. Only the calls used are declared.
 */
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
typedef uint32_t qemu_plugin_meminfo_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
typedef struct qemu_info_t qemu_info_t;
enum qemu_plugin_cb_flags { QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_CB_R_REGS, QEMU_PLUGIN_CB_RW_REGS };
enum qemu_plugin_mem_rw { QEMU_PLUGIN_MEM_R = 1, QEMU_PLUGIN_MEM_W, QEMU_PLUGIN_MEM_RW };
typedef void (*tb_trans_cb)(qemu_plugin_id_t, struct qemu_plugin_tb *);
typedef void (*udata_cb)(unsigned int, void *);
typedef void (*mem_cb)(unsigned int, qemu_plugin_meminfo_t, uint64_t, void *);
typedef void (*atexit_cb)(qemu_plugin_id_t, void *);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t, tb_trans_cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *, size_t);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *);
void qemu_plugin_register_vcpu_insn_exec_cb(struct qemu_plugin_insn *, udata_cb,
                                            enum qemu_plugin_cb_flags, void *);
void qemu_plugin_register_vcpu_mem_cb(struct qemu_plugin_insn *, mem_cb, enum qemu_plugin_cb_flags,
                                      enum qemu_plugin_mem_rw, void *);
bool qemu_plugin_mem_is_store(qemu_plugin_meminfo_t);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t, atexit_cb, void *);

#define EXPORT __attribute__((visibility("default")))
EXPORT int qemu_plugin_version = 1;

#define MAX_PAIRS 4
static FILE *out;
static uint32_t start[MAX_PAIRS], stop[MAX_PAIRS];
static int inside[MAX_PAIRS], n_start, n_stop;
static unsigned char *selected;
static size_t n_selected, window;
static uint32_t buf[1 << 17];
static size_t nbuf;

static void put(uint32_t a, uint32_t b)
{
    if (nbuf + 2 > sizeof buf / sizeof buf[0]) {
        fwrite(buf, 4, nbuf, out);
        nbuf = 0;
    }
    buf[nbuf++] = a;
    buf[nbuf++] = b;
}

static int recording(int i)
{
    return inside[i] && (i > 0 || !selected || (window < n_selected && selected[window]));
}

static void on_exec(unsigned int vcpu, void *udata)
{
    uint32_t pc = (uint32_t)(uintptr_t)udata;
    (void)vcpu;
    for (int i = 0; i < n_start; i++) {
        if (!inside[i] && pc == start[i]) {
            inside[i] = 1;
        } else if (inside[i] && pc == stop[i]) {
            if (recording(i)) put(0, 16u * (uint32_t)i + 3u);
            inside[i] = 0;
            if (i == 0) window++;
        }
        if (recording(i)) put(pc, 16u * (uint32_t)i);
    }
}

static void on_mem(unsigned int vcpu, qemu_plugin_meminfo_t info, uint64_t addr, void *udata)
{
    uint32_t kind = qemu_plugin_mem_is_store(info) ? 2u : 1u;
    (void)vcpu;
    (void)udata;
    for (int i = 0; i < n_start; i++)
        if (recording(i)) put((uint32_t)addr, 16u * (uint32_t)i + kind);
}

static void on_tb(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    (void)id;
    size_t n = qemu_plugin_tb_n_insns(tb);
    for (size_t i = 0; i < n; i++) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        void *pc = (void *)(uintptr_t)qemu_plugin_insn_vaddr(insn);
        qemu_plugin_register_vcpu_insn_exec_cb(insn, on_exec, QEMU_PLUGIN_CB_NO_REGS, pc);
        qemu_plugin_register_vcpu_mem_cb(insn, on_mem, QEMU_PLUGIN_CB_NO_REGS, QEMU_PLUGIN_MEM_RW,
                                         NULL);
    }
}

static void at_exit(qemu_plugin_id_t id, void *udata)
{
    (void)id;
    (void)udata;
    fwrite(buf, 4, nbuf, out);
    fclose(out);
}

static int read_selection(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    selected = malloc(n > 0 ? (size_t)n : 1u);
    n_selected = selected && n > 0 ? fread(selected, 1, (size_t)n, f) : 0;
    fclose(f);
    return selected ? 0 : -1;
}

EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc, char **argv)
{
    const char *path = NULL;
    (void)info;
    for (int i = 0; i < argc; i++) {
        if (!strncmp(argv[i], "start=", 6) && n_start < MAX_PAIRS)
            start[n_start++] = (uint32_t)strtoul(argv[i] + 6, NULL, 0);
        else if (!strncmp(argv[i], "stop=", 5) && n_stop < MAX_PAIRS)
            stop[n_stop++] = (uint32_t)strtoul(argv[i] + 5, NULL, 0);
        else if (!strncmp(argv[i], "out=", 4)) path = argv[i] + 4;
        else if (!strncmp(argv[i], "select=", 7) && read_selection(argv[i] + 7) != 0) return -1;
    }
    if (!path || n_start == 0 || n_start != n_stop || !(out = fopen(path, "wb"))) return -1;
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_tb);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
