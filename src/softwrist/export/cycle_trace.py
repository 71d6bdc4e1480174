"""Executed-instruction traces of a Cortex-M4F ELF under QEMU, cut into call windows.

A TCG plugin (``softwrist/data/qemu_insn_trace.c``, compiled with the host's C compiler into
the cache) records each executed instruction's address and each data read's address between
the entry of a function and the instruction after its call; :func:`trace_calls` runs the ELF
on ``qemu-system-arm -M mps2-an386 -icount shift=0`` with it and returns one
:class:`Window` per call, which :func:`~softwrist.export.cycle_model.count` times.
"""

from __future__ import annotations

import hashlib
import re
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from softwrist.export.build import find_compiler
from softwrist.export.cycle_model import Flash, Program, WindowCycles, count
from softwrist.export.errors import ExportError
from softwrist.export.safe_files import cache_root

_CALL = re.compile(r"^\s*([0-9a-f]+):\s+((?:[0-9a-f]{4} ?){1,2})\s+bl\S*\s+[0-9a-f]+ <(\S+)>")

__all__ = [
    "Window",
    "call_site",
    "plugin",
    "qemu_trace_command",
    "read_trace",
    "trace_calls",
    "window_cycles",
]


@dataclass(frozen=True)
class Window:
    """One traced call.

    Attributes
    ----------
    pcs : ndarray of int, shape (n,)
        Executed instructions' addresses, in order.
    reads, owner : ndarray of int, shape (m,)
        Data reads' addresses and the index into ``pcs`` of the instruction that made each.
    """

    pcs: NDArray[np.int64]
    reads: NDArray[np.int64]
    owner: NDArray[np.int64]


def plugin() -> Path:
    """The compiled trace plugin (built once into the cache)."""
    src = resources.files("softwrist") / "data" / "qemu_insn_trace.c"
    text = src.read_text()
    key = hashlib.sha256(text.encode()).hexdigest()[:12]
    out = cache_root() / f"qemu-trace-{key}.so"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
            c = Path(tmp) / "qemu_insn_trace.c"
            c.write_text(text)
            so = Path(tmp) / "trace.so"
            cmd = [find_compiler(), "-O2", "-shared", "-fPIC", "-Wall", "-Wextra", "-Werror"]
            run = subprocess.run([*cmd, str(c), "-o", str(so)], capture_output=True, text=True)
            if run.returncode != 0:
                raise ExportError(f"compiling the QEMU trace plugin failed: {run.stderr[:200]}")
            so.replace(out)
    return out


def call_site(elf: Path, caller: str, callee: str) -> tuple[int, int]:
    """``(entry of callee, address after the one call to callee in caller)``.

    Raises
    ------
    ExportError
        If ``caller`` calls ``callee`` other than exactly once.
    """
    run = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], capture_output=True,
                         text=True, check=True)  # fmt: skip
    entry, calls, inside = None, [], False
    for line in run.stdout.splitlines():
        head = re.match(r"^([0-9a-f]+) <(\S+)>:$", line)
        if head:
            inside = head.group(2) == caller
            if head.group(2) == callee:
                entry = int(head.group(1), 16)
            continue
        m = _CALL.match(line)
        if inside and m and m.group(3) == callee:
            calls.append(int(m.group(1), 16) + 2 * len(m.group(2).split()))
    if entry is None or len(calls) != 1:
        raise ExportError(f"{caller} calls {callee} {len(calls)} times in {elf.name}; need one")
    return entry, calls[0]


def qemu_trace_command(elf: Path, pairs: Sequence[tuple[int, int]], out: Path,
                       select: Path | None = None) -> list[str]:  # fmt: skip
    """The ``qemu-system-arm -M mps2-an386 -icount shift=0`` arguments that run ``elf`` with
    the trace plugin recording the windows of each (start, stop) pair into ``out``
    (``select``: the file of one byte per window of the first pair; UART and semihosting are
    the caller's to add)."""
    args = f"{plugin()}" + "".join(f",start={a:#x},stop={b:#x}" for a, b in pairs)
    args += f",out={out}" + (f",select={select}" if select is not None else "")
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-icount", "shift=0"]
    return [*cmd, "-plugin", args, "-kernel", str(elf)]


def trace_calls(elf: Path, start: int, stop: int, select: Sequence[bool] | None = None,
                timeout: float = 1800) -> list[Window]:  # fmt: skip
    """Run ``elf`` under QEMU (semihosting exits it) and trace every window start..stop.

    Parameters
    ----------
    elf : Path
        A Cortex-M4F executable for the MPS2 AN386 that ends by semihosting.
    start, stop : int
        The function's entry and the address after its call.
    select : sequence of bool, optional
        Trace window k only if ``select[k]`` (all windows if None).
    timeout : float
        Wall-clock limit of the run [s].

    Returns
    -------
    list of Window
        The traced windows, in order.
    """
    if shutil.which("qemu-system-arm") is None:
        raise ExportError("qemu-system-arm not found (apt-get install qemu-system-arm)")
    with tempfile.TemporaryDirectory() as tmp:
        out, chosen = Path(tmp) / "trace.bin", None
        if select is not None:
            chosen = Path(tmp) / "select"
            chosen.write_bytes(bytes(1 if s else 0 for s in select))
        cmd = qemu_trace_command(elf, [(start, stop)], out, chosen)
        cmd += ["-monitor", "none", "-serial", "none"]
        cmd += ["-semihosting-config", "enable=on,target=native"]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise ExportError(f"the traced QEMU run timed out after {timeout:g} s") from None
        if run.returncode != 0:
            raise ExportError(f"the traced QEMU run failed: {run.stderr.strip()[:200]}")
        return read_trace(out, 1)[0]


def read_trace(path: Path, n_pairs: int) -> list[list[Window]]:
    """The windows of each pair in the plugin's file ``path``."""
    rec = np.fromfile(path, dtype="<u4").reshape(-1, 2).astype(np.int64)
    return [split_windows(rec[rec[:, 1] // 16 == i] % [1 << 32, 16]) for i in range(n_pairs)]


def split_windows(rec: NDArray[np.int64]) -> list[Window]:
    """The windows of one pair's records ``(value, kind)``, shape (r, 2)."""
    ends = np.flatnonzero(rec[:, 1] == 3)
    windows, begin = [], 0
    for end in ends.tolist():
        part = rec[begin:end]
        begin = end + 1
        is_insn = part[:, 1] == 0
        index = np.cumsum(is_insn) - 1
        is_read = part[:, 1] == 1
        windows.append(Window(part[is_insn, 0], part[is_read, 0], index[is_read]))
    return windows


def window_cycles(windows: Sequence[Window], program: Program,
                  flash: Flash | None = None) -> list[WindowCycles]:  # fmt: skip
    """The cycle model's count of each window (the STM32F446's flash unless ``flash``)."""
    flash = flash or Flash()
    return [count(w.pcs, w.reads, w.owner, program, flash) for w in windows]
