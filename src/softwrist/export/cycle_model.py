"""A Cortex-M4F cycle model of an executed-instruction trace, with the STM32F446's flash.

The trace (:mod:`~softwrist.export.cycle_trace`) lists, for each executed instruction, its
address and the addresses of its data reads. Each instruction is timed by its class as the
Cortex-M4 Technical Reference Manual gives it (ARM DDI 0439, table 3-1 "Cortex-M4 instruction
set summary" and, for the FPU, table 7-1 "FPU instruction set"):

========================================  =============================================
class                                     cycles
========================================  =============================================
data processing, MOV, CMP, IT, NOP        1
MUL, MLA, MLS, UMULL, SMULL, UMLAL, SMLAL  1
SDIV, UDIV                                12 (the TRM's 2-12, its worst case)
LDR (single word, byte, half)             2, or 1 right after another single load
                                          (address and data phases pipelined); 1 when an
                                          IT block skips it (no data read in the trace)
STR (single)                              1
LDRD, STRD                                3 (1 + N, N = 2)
LDM, STM, PUSH, POP (N registers)         1 + N
VLDR, VSTR                                2
VLDM, VSTM, VPUSH, VPOP (N words)         1 + N
VADD, VSUB, VMUL, VNMUL, VABS, VNEG,      1
VCMP, VCVT, VMOV, VMRS, VMSR
VMLA, VMLS, VNMLA, VNMLS, VFMA, VFMS,     3
VFNMA, VFNMS
VDIV.F32, VSQRT.F32                       14
taken branch (B, BL, BX, BLX, CBZ/CBNZ,   1 + P, P = :attr:`Flash.refill` (the TRM's 1-3)
POP/LDM/LDR into PC, TBB/TBH, ADD/MOV PC) (+ the load's cycles for POP, LDR PC, TBB/TBH)
not taken branch                          1
========================================  =============================================

Flash (STM32F446, RM0390 section 3.4 "Read interface", table 5: 5 wait states for 150 < HCLK
<= 180 MHz at 2.7-3.6 V; the flash delivers one 128-bit line per ``WS + 1`` cycles):

* **conservative**: every fetch after a taken branch pays the wait states; a line entered in
  sequence (the prefetch buffer fetches line k+1 while line k executes) stalls for
  ``max(0, WS + 1 - cycles spent in line k)``; every data read from a flash address pays the
  wait states.
* **ART**: the same flash behind the adaptive real-time accelerator, simulated: an instruction
  cache of 64 lines of 128 bits and a data cache of 8 lines of 128 bits (RM0390 section
  3.4.2), each modelled as fully associative with least-recently-used replacement (the manual
  does not give the organisation); a hit costs nothing, a miss what the conservative model
  charges.

The model assumes zero-wait RAM and no bus contention between the core and DMA.
"""

from __future__ import annotations

import functools
import re
import shutil
import subprocess
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from softwrist.export.errors import ExportError

__all__ = ["Flash", "Instruction", "Program", "Timing", "WindowCycles", "classify", "count"]

_COND = "eq|ne|cs|hs|cc|lo|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al"
_ALU = (
    "adc add addw subw neg pld udf adr and asr bfc bfi bic clz cmn cmp eor lsl lsr mov movt "
    "movw mvn orn orr rbit rev "
    "rev16 revsh ror rrx rsb sbc sbfx ssat sub sxtb sxth teq tst ubfx usat uxtb uxth uxtab "
    "uxtah sxtab sxtah nop dmb dsb isb cpsid cpsie wfi wfe sev bkpt svc mrs msr qadd qsub sel "
    "uadd8 usub8 sadd8 ssub8 pkhbt pkhtb"
).split()
_MUL = "mul mla mls umull smull umlal smlal smulbb smlabb smmul smmla smlad smuad".split()
_DIV = ("sdiv", "udiv")
_LOAD = "ldr ldrb ldrh ldrsb ldrsh ldrt ldrex ldrbt ldrht".split()
_STORE = "str strb strh strt strex strbt strht".split()
_FPU_1 = "vadd vsub vmul vnmul vabs vneg vcmp vcmpe vcvt vcvtr vmov vmrs vmsr vsel".split()
_FPU_3 = "vmla vmls vnmla vnmls vfma vfms vfnma vfnms".split()
_FPU_14 = ("vdiv", "vsqrt")
_SUFFIX = re.compile(r"s?(" + _COND + r")?")
#: base mnemonic -> (cycles, single load)
_TABLE = {
    **{x: (1, False) for x in _ALU + _MUL + _FPU_1 + _STORE},
    **{x: (2, True) for x in _LOAD},
    **{x: (12, False) for x in _DIV},
    **{x: (3, False) for x in _FPU_3},
    **{x: (14, False) for x in _FPU_14},
}


@dataclass(frozen=True)
class Instruction:
    """One instruction of the program: address, size [bytes], mnemonic and operands."""

    addr: int
    size: int
    mnemonic: str
    operands: str


@dataclass(frozen=True)
class Timing:
    """An instruction's timing class.

    Attributes
    ----------
    cycles : int
        Cycles when not a taken branch and, for a load, not pipelined.
    load : bool
        A single load (LDR*, VLDR): 1 cycle less right after another single load.

    A taken branch (seen in the trace: the next address is not the following instruction)
    adds the pipeline refill to these cycles.
    """

    cycles: int
    load: bool = False


def _registers(operands: str) -> int:
    """Number of registers (words) in the first ``{...}`` list of ``operands``."""
    m = re.search(r"\{([^}]*)\}", operands)
    if m is None:
        return 1
    n = 0
    for part in m.group(1).split(","):
        ends = re.findall(r"\d+", part)
        n += int(ends[1]) - int(ends[0]) + 1 if "-" in part and len(ends) == 2 else 1
    if re.search(r"\bd\d+", m.group(1)):
        n *= 2  # a double register is two words
    return n


@functools.lru_cache(maxsize=65536)
def classify(mnemonic: str, operands: str = "") -> Timing:
    """The timing class of one instruction (objdump's spelling: ``ldr.w``, ``bne.n``...).

    Raises
    ------
    ExportError
        For a mnemonic the model does not know.
    """
    full = mnemonic.lower()
    m = full.split(".")[0]
    ops = operands.lower().replace(" ", "")
    writes_pc = ops.startswith("pc,") or bool(re.search(r"\{[^}]*\bpc\}", ops))
    if re.fullmatch(r"it[te]{0,3}", m):
        return Timing(1)
    if m in ("tbb", "tbh"):
        return Timing(2)
    if re.fullmatch(rf"(b|bl|blx|bx)({_COND})?", m) or m in ("cbz", "cbnz"):
        return Timing(1)
    if m.startswith(("push", "pop", "ldm", "stm", "vpush", "vpop", "vldm", "vstm")):
        return Timing(1 + _registers(ops))
    if re.fullmatch(rf"(ldrd|strd)({_COND})?", m):
        return Timing(3)
    if re.fullmatch(rf"vldr({_COND})?", m):
        return Timing(2, load=True)
    if re.fullmatch(rf"vstr({_COND})?", m):
        return Timing(2)
    for k in range(len(m), 0, -1):  # the longest known base, then an optional S and condition
        stem, rest = m[:k], m[k:]
        if stem in _TABLE and _SUFFIX.fullmatch(rest):
            cycles, is_load = _TABLE[stem]
            return Timing(cycles, load=is_load and not writes_pc)
    raise ExportError(f"the cycle model does not know the instruction {full!r} {operands!r}")


class Program:
    """The instructions of an ELF by address (from ``arm-none-eabi-objdump -d``).

    Parameters
    ----------
    instructions : list of Instruction
        Every instruction of the executable sections.
    """

    def __init__(self, instructions: list[Instruction]) -> None:
        self.by_addr = {i.addr: i for i in instructions}

    @classmethod
    def from_elf(cls, elf: Path) -> Program:
        """Disassemble ``elf`` (needs ``arm-none-eabi-objdump``)."""
        tool = "arm-none-eabi-objdump"
        if shutil.which(tool) is None:
            raise ExportError(f"{tool} not found (apt-get install binutils-arm-none-eabi)")
        run = subprocess.run([tool, "-d", str(elf)], capture_output=True, text=True, check=False)
        if run.returncode != 0:
            raise ExportError(f"{tool} failed on {elf}: {run.stderr.strip()[:200]}")
        return cls.from_objdump(run.stdout)

    @classmethod
    def from_objdump(cls, text: str) -> Program:
        """Parse ``objdump -d`` output (raw bytes shown: they give each instruction's size)."""
        out = []
        line_re = re.compile(
            r"^\s*([0-9a-f]+):\s+([0-9a-f]{4}(?: [0-9a-f]{4})?)\s+(\S+)\s*([^@;]*)"
        )
        for line in text.splitlines():
            m = line_re.match(line)
            if m is None or m.group(3).startswith("."):
                continue
            size = 2 * len(m.group(2).split())
            out.append(Instruction(int(m.group(1), 16), size, m.group(3), m.group(4).strip()))
        return cls(out)


@dataclass(frozen=True)
class Flash:
    """The flash and the core's pipeline refill.

    Attributes
    ----------
    wait_states : int
        Flash wait states (RM0390 table 5: 5 at 150-180 MHz, 2.7-3.6 V).
    refill : int
        Pipeline refill P of a taken branch [cycles] (TRM: 1-3; 3 is the worst case).
    line : int
        Flash line [bytes] (128 bits).
    regions : tuple of (start, end)
        Address ranges that are flash (code and constants); every other address is RAM.
    icache_lines, dcache_lines : int
        ART caches [lines] (RM0390 3.4.2: 64 and 8).
    """

    wait_states: int = 5
    refill: int = 3
    line: int = 16
    regions: tuple[tuple[int, int], ...] = ((0x0000_0000, 0x0800_0000 + 0x0008_0000),)
    icache_lines: int = 64
    dcache_lines: int = 8

    def in_flash(self, addr: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Which addresses are flash."""
        hit = np.zeros(addr.shape, dtype=bool)
        for lo, hi in self.regions:
            hit |= (addr >= lo) & (addr < hi)
        return hit


@dataclass(frozen=True)
class WindowCycles:
    """One measured window (one call) in instructions and model cycles.

    Attributes
    ----------
    instructions : int
        Executed instructions.
    core : int
        Cycles with zero-wait memory (the TRM's timing alone).
    conservative : int
        With every flash fetch after a branch and every flash data read paying the wait
        states, and sequential line fetches limited to one line per ``WS + 1`` cycles.
    art : int
        With the ART accelerator's caches simulated.
    """

    instructions: int
    core: int
    conservative: int
    art: int


class _Lru:
    def __init__(self, size: int) -> None:
        self.size, self.lines = size, OrderedDict[int, None]()

    def miss(self, line: int) -> bool:
        if line in self.lines:
            self.lines.move_to_end(line)
            return False
        self.lines[line] = None
        if len(self.lines) > self.size:
            self.lines.popitem(last=False)
        return True


def count(
    pcs: NDArray[np.int64],
    reads: NDArray[np.int64],
    owner: NDArray[np.int64],
    program: Program,
    flash: Flash = Flash(),
) -> WindowCycles:
    """Cycles of one window of executed instructions.

    Parameters
    ----------
    pcs : ndarray of int, shape (n,)
        Addresses of the executed instructions, in order; the flow after the last one is taken
        to be a taken branch (the window ends in a return).
    reads, owner : ndarray of int, shape (m,)
        Every data read: its address, and the index into ``pcs`` of the instruction that made
        it (an IT-skipped load makes none).
    program : Program
        The disassembled executable.
    flash : Flash
        Wait states, refill, flash regions and caches.

    Returns
    -------
    WindowCycles
    """
    n = len(pcs)
    if n == 0:
        return WindowCycles(0, 0, 0, 0)
    unique, inverse = np.unique(pcs, return_inverse=True)
    try:
        insns = [program.by_addr[int(pc)] for pc in unique]
    except KeyError as exc:
        raise ExportError(f"the trace executes {exc.args[0]:#x}, not an instruction") from None
    timings = [classify(i.mnemonic, i.operands) for i in insns]
    size = np.array([i.size for i in insns], dtype=np.int64)[inverse]
    cycles = np.array([t.cycles for t in timings], dtype=np.int64)[inverse]
    load = np.array([t.load for t in timings], dtype=bool)[inverse]
    n_reads = np.bincount(owner, minlength=n)
    taken = np.ones(n, dtype=bool)
    taken[:-1] = pcs[1:] != pcs[:-1] + size[:-1]
    skipped = load & (n_reads == 0)
    pipelined = np.zeros(n, dtype=bool)
    pipelined[1:] = load[1:] & load[:-1] & ~skipped[:-1]
    cycles = np.where(skipped, 1, cycles - pipelined)
    cycles = cycles + np.where(taken, flash.refill, 0)  # a branch, a return, an exception
    core = int(cycles.sum())
    ws = flash.wait_states
    data_flash = flash.in_flash(reads)
    # instruction fetch: one event per line entered, in sequence or by a branch
    line = pcs // flash.line
    entered = np.ones(n, dtype=bool)
    entered[1:] = (line[1:] != line[:-1]) | taken[:-1]
    starts = np.flatnonzero(entered)
    after_branch = np.ones(len(starts), dtype=bool)
    after_branch[1:] = taken[starts[1:] - 1]
    spent = np.add.reduceat(cycles, starts)  # core cycles spent in each line entered
    seq_stall = np.zeros(len(starts), dtype=np.int64)
    seq_stall[1:] = np.maximum(0, ws + 1 - spent[:-1])
    fetch_cost = np.where(after_branch, ws, seq_stall) * flash.in_flash(pcs[starts])
    conservative = core + int(fetch_cost.sum()) + ws * int(data_flash.sum())
    icache, dcache = _Lru(flash.icache_lines), _Lru(flash.dcache_lines)
    art = core
    for cost, ln in zip(fetch_cost.tolist(), line[starts].tolist(), strict=True):
        if icache.miss(ln):
            art += cost
    for addr in (reads[data_flash] // flash.line).tolist():
        if dcache.miss(addr):
            art += ws
    return WindowCycles(n, core, conservative, art)
