"""The Cortex-M4F cycle model on hand-written instruction sequences, counted by hand.

Truth: ARM DDI 0439 (Cortex-M4 TRM) table 3-1 and table 7-1, and the STM32F446's flash (RM0390
3.4: 5 wait states at 180 MHz, one 128-bit line per WS + 1 cycles), applied by hand in each
test's derivation; the QEMU test checks that the traced run of a small assembly routine gives
the instructions, reads and cycles derived by hand from its listing.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from softwrist.export.cycle_model import Flash, Program, WindowCycles, classify, count
from softwrist.export.cycle_trace import call_site, read_trace, trace_calls, window_cycles
from softwrist.export.errors import ExportError

RAM, FLASH_DATA = 0x2000_0000, 0x0800_0100


def listing(*lines: tuple[int, str, str, str]) -> Program:
    """A Program from (address, raw halfwords, mnemonic, operands), objdump's layout."""
    text = "\n".join(f"{a:8x}:\t{raw:<10}\t{m}\t{o}" for a, raw, m, o in lines)
    return Program.from_objdump(text)


def run(prog: Program, pcs: list[int], reads: list[tuple[int, int]], flash: Flash) -> WindowCycles:
    addr = np.array([r[1] for r in reads], dtype=np.int64)
    owner = np.array([r[0] for r in reads], dtype=np.int64)
    return count(np.array(pcs, dtype=np.int64), addr, owner, prog, flash)


@pytest.mark.parametrize(
    ("mnemonic", "operands", "cycles"),
    [
        ("adds", "r0, #1", 1),
        ("bics", "r0, r1", 1),  # not "bi" + condition "cs"
        ("mul", "r0, r1, r2", 1),
        ("umull", "r0, r1, r2, r3", 1),
        ("sdiv", "r0, r0, r1", 12),  # 2-12: the worst case
        ("udiv", "r0, r0, r1", 12),
        ("ldr.w", "r3, [r2, #3464]", 2),
        ("ldrbne", "r0, [r1]", 2),
        ("str", "r0, [sp, #4]", 1),
        ("ldrd", "r2, r3, [r0]", 3),  # 1 + N, N = 2
        ("push", "{r4, r5, r6, lr}", 5),  # 1 + N
        ("pop.w", "{r4-r11, pc}", 10),  # 1 + 9 (+ P when taken, added from the trace)
        ("vpush", "{d8-d9}", 5),  # 4 words
        ("vldmia", "r0!, {s0-s7}", 9),
        ("vldr", "s15, [r3, #12]", 2),
        ("vadd.f32", "s0, s1, s2", 1),
        ("vmul.f32", "s0, s1, s2", 1),
        ("vfma.f32", "s0, s1, s2", 3),
        ("vmla.f32", "s0, s1, s2", 3),
        ("vdiv.f32", "s0, s1, s2", 14),
        ("vsqrt.f32", "s0, s0", 14),
        ("bls.n", "1c <f>", 1),
        ("itte", "ne", 1),
    ],
)
def test_instruction_classes_follow_the_trm(mnemonic: str, operands: str, cycles: int) -> None:
    assert classify(mnemonic, operands).cycles == cycles


def test_an_unknown_instruction_is_refused() -> None:
    with pytest.raises(ExportError, match="does not know"):
        classify("vfoo.f64", "d0, d1")


STRAIGHT = listing(
    (0x0, "2001", "movs", "r0, #1"),
    (0x2, "6811", "ldr", "r1, [r2, #0]"),
    (0x4, "6853", "ldr", "r3, [r2, #4]"),
    (0x6, "fb90 f0f1", "sdiv", "r0, r0, r1"),
    (0xA, "ee00 0a81", "vmla.f32", "s0, s1, s2"),
    (0xE, "4770", "bx", "lr"),
)


def test_straight_line_code_with_zero_wait_memory() -> None:
    # movs 1, ldr 2, ldr after ldr 1 (pipelined), sdiv 12, vmla 3, bx lr 1 + P = 1 + 3: 23
    c = run(STRAIGHT, [0x0, 0x2, 0x4, 0x6, 0xA, 0xE], [(1, RAM), (2, RAM + 4)], Flash(0))
    assert (c.instructions, c.core, c.conservative, c.art) == (6, 23, 23, 23)


def test_straight_line_code_with_five_wait_states() -> None:
    # one line (0x0-0xf) entered at the start: + 5; the second load reads flash: + 5 -> 33;
    # the ART misses both the code line and the data line the first time: also 33
    c = run(STRAIGHT, [0x0, 0x2, 0x4, 0x6, 0xA, 0xE], [(1, RAM), (2, FLASH_DATA)], Flash(5))
    assert (c.core, c.conservative, c.art) == (23, 33, 33)


def test_an_it_skipped_load_takes_one_cycle() -> None:
    prog = listing(
        (0x0, "bf18", "it", "ne"),
        (0x2, "6811", "ldrne", "r1, [r2, #0]"),
        (0x4, "4770", "bx", "lr"),
    )
    # it 1, the skipped ldrne (no read) 1, bx lr 4: 6; executed, ldrne takes 2: 7
    assert run(prog, [0x0, 0x2, 0x4], [], Flash(0)).core == 6
    assert run(prog, [0x0, 0x2, 0x4], [(1, RAM)], Flash(0)).core == 7


LOOP = listing(
    (0x10, "3801", "subs", "r0, #1"),
    (0x12, "d1fd", "bne.n", "10 <f>"),
    (0x14, "4770", "bx", "lr"),
)


def test_a_loop_pays_the_refill_and_the_wait_states_per_taken_branch() -> None:
    pcs = [0x10, 0x12, 0x10, 0x12, 0x10, 0x12, 0x14]  # three turns
    # subs 1 x3, bne taken 1 + 3 x2, bne not taken 1, bx lr 4: 3 + 8 + 1 + 4 = 16
    # conservative: line 0x10 entered at the start and after each of the 2 taken bne: 3 x 5
    # ART: only the first entry misses the instruction cache: + 5
    c = run(LOOP, pcs, [], Flash(5))
    assert (c.instructions, c.core, c.conservative, c.art) == (7, 16, 31, 21)


def test_a_sequential_line_waits_for_the_prefetch() -> None:
    prog = listing(
        *[(0x20 + 4 * k, "f100 0001", "add.w", "r0, r0, #1") for k in range(5)],
        (0x34, "4770", "bx", "lr"),
    )
    pcs = [0x20, 0x24, 0x28, 0x2C, 0x30, 0x34]
    # core: 5 x 1 + 4 = 9. Line 0x20 entered at the start: + 5; 4 cycles spent in it, line
    # 0x30 (prefetched meanwhile) arrives WS + 1 = 6 cycles after line 0x20: + 2 -> 16
    c = run(prog, pcs, [], Flash(5))
    assert (c.core, c.conservative, c.art) == (9, 16, 16)
    assert run(prog, pcs, [], Flash(5, regions=())).conservative == 9  # all RAM: no waits


ASM = r"""
extern unsigned long _estack;
void Reset_Handler(void);
__attribute__((section(".isr_vector"), used)) static const void *const vectors[2] = {
    &_estack, (const void *)Reset_Handler};
__attribute__((naked, noinline)) void work(void)
{
    __asm__ volatile("movs r0, #3\n ldr r1, =0x20000004\n"
                     "1: ldr r2, [r1, #-4]\n ldr r3, [r1]\n subs r0, #1\n bne 1b\n"
                     "bx lr\n .ltorg\n");
}
__attribute__((noinline)) static void leave(void)
{
    register int r0 __asm__("r0") = 0x18; /* SYS_EXIT */
    register unsigned long r1 __asm__("r1") = 0x20026ul;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
}
void Reset_Handler(void)
{
    work();
    leave();
    for (;;) {
    }
}
"""
LD = """MEMORY { FLASH (rx) : ORIGIN = 0, LENGTH = 4M
RAM (rwx) : ORIGIN = 0x20000000, LENGTH = 4M }
SECTIONS { .text : { KEEP(*(.isr_vector)) *(.text*) } > FLASH
_estack = ORIGIN(RAM) + LENGTH(RAM); }
"""


@pytest.mark.skipif(
    not (shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")),
    reason="arm-none-eabi-gcc or qemu-system-arm missing",
)
def test_a_traced_routine_under_qemu_counts_as_derived(tmp_path: Path) -> None:
    (tmp_path / "t.c").write_text(ASM)
    (tmp_path / "t.ld").write_text(LD)
    elf = tmp_path / "t.elf"
    flags = ["-O2", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard", "-mfpu=fpv4-sp-d16"]
    subprocess.run(["arm-none-eabi-gcc", *flags, "-nostartfiles", "-nostdlib",
                    f"-T{tmp_path / 't.ld'}", str(tmp_path / "t.c"), "-o", str(elf)],
                   check=True)  # fmt: skip
    (w,) = trace_calls(elf, *call_site(elf, "Reset_Handler", "work"), timeout=120)
    # movs, ldr =, then 3 turns of 4, then bx lr: 15 instructions; reads: the literal, 2 per turn
    assert len(w.pcs) == 15 and len(w.reads) == 7
    assert np.count_nonzero(w.reads >= RAM) == 6
    # movs 1, ldr literal 2; turn 1: ldr after ldr 1, ldr 1, subs 1, bne taken 4 = 7;
    # turn 2: ldr after bne 2, 1, 1, 4 = 8; turn 3: 2, 1, 1, bne not taken 1 = 5; bx lr 4: 27
    (c,) = window_cycles([w], Program.from_elf(elf), Flash(5))
    assert c.core == 27
    # the literal read from flash pays 5 wait states; the fetches pay at least the entry's 5
    assert c.conservative >= c.core + 5 + 5 and c.art <= c.conservative


def test_the_records_of_two_pairs_split_into_their_windows(tmp_path: Path) -> None:
    # pair 0 (tag 0-3) holds a call whose second instruction is interrupted by pair 1 (16-19),
    # whose instructions the plugin writes for both
    rec = [(0x10, 0), (0x20, 1), (0x12, 0), (0x40, 16), (0x40, 0), (0x2000_0000, 17),
           (0x2000_0000, 1), (0, 19), (0x14, 0), (0, 3), (0x10, 0), (0, 3)]  # fmt: skip
    path = tmp_path / "trace.bin"
    np.array(rec, dtype="<u4").tofile(path)
    (calls, irq) = read_trace(path, 2)
    assert [w.pcs.tolist() for w in calls] == [[0x10, 0x12, 0x40, 0x14], [0x10]]
    assert calls[0].reads.tolist() == [0x20, 0x2000_0000] and calls[0].owner.tolist() == [0, 2]
    assert [w.pcs.tolist() for w in irq] == [[0x40]] and irq[0].owner.tolist() == [0]
