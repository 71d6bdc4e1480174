"""The ARM firmware's footprint and its 1 kHz update budget under QEMU (firmware/arm).

Builds the paper design's firmware (``make -C firmware DESIGN=paper arm nucleo``; the robust
default's worst case is in ``bench_cycles.py``), prints flash and RAM of each board's ELF
(``arm-none-eabi-size``), then runs the MPS2 AN386 build under ``qemu-system-arm -icount
shift=0`` (one instruction per ns of virtual time), drives on-board control through the pty for
a reference move (``OnboardLink``: MODE, SEGMENT, FRAMEs of the reference itself, GET STATUS), and
reads the firmware's timing counters through QEMU's monitor (``xp``): SysTick counts of each
``sw_update`` and of each whole control tick, converted to instructions with the firmware's boot
calibration (a loop of 200,000 instructions).

    .venv/bin/python benchmarks/bench_firmware_arm.py [BUILD_DIR] [--write-figures]
"""

from __future__ import annotations

import argparse
import re
import select
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.hardware import codec
from softwrist.hardware.onboard import OnboardLink
from softwrist.hardware.serial_link import LinkConfig

REPO = Path(__file__).resolve().parents[1]
COUNTERS = ("fw_calibration", "fw_ticks", "fw_update_cycles_max", "fw_update_cycles_sum",
            "fw_tick_cycles_max", "fw_tick_cycles_sum")  # fmt: skip


def build(out: Path) -> dict[str, Path]:
    softwrist = Path(sys.executable).with_name("softwrist")
    subprocess.run(["make", "-s", "-C", str(REPO / "firmware"), f"BUILD={out}",
                    f"SOFTWRIST={softwrist}", "GAMMA=0", "DESIGN=paper", "arm", "nucleo"],
                   check=True)  # fmt: skip
    d = out / "arm" / "paper-gamma0"
    return {
        "mps2_an386": d / "softwrist_mps2_an386.elf",
        "nucleo_f446": d / "softwrist_nucleo_f446.elf",
    }


def footprint(elf: Path) -> tuple[int, int]:
    """(flash, RAM) [bytes]: text + data, data + bss (stack not counted)."""
    line = subprocess.run(["arm-none-eabi-size", str(elf)], capture_output=True, text=True,
                          check=True).stdout.splitlines()[1].split()  # fmt: skip
    text, data, bss = (int(x) for x in line[:3])
    return text + data, data + bss


def object_bytes(elf: Path, name: str) -> int:
    """Size [bytes] of the firmware's object ``name`` (``arm-none-eabi-nm -S``)."""
    out = subprocess.run(["arm-none-eabi-nm", "-S", str(elf)], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    sizes = [int(p[1], 16) for p in (line.split() for line in out.splitlines())
             if len(p) == 4 and p[3] == name]  # fmt: skip
    if len(sizes) != 1:
        raise AssertionError(f"{elf.name} has {len(sizes)} objects named {name}")
    return sizes[0]


def symbols(elf: Path) -> dict[str, int]:
    out = subprocess.run(["arm-none-eabi-nm", str(elf)], capture_output=True, text=True,
                         check=True).stdout  # fmt: skip
    return {p[2]: int(p[0], 16) for p in (line.split() for line in out.splitlines()) if len(p) == 3}


def read_words(mon: socket.socket, addr: int, n: int) -> list[int]:
    mon.sendall(f"xp /{n}wx {addr:#x}\n".encode())
    # the monitor echoes the command (its "0x" too) before the answer: wait for the answer's line
    text, deadline, prefix = "", time.monotonic() + 5.0, f"{addr:016x}:"
    while time.monotonic() < deadline:
        done = text[: text.rfind("\n") + 1].splitlines()  # complete lines only
        lines = [x.strip() for x in done if x.strip().startswith(prefix)]
        if lines and len(lines[-1].split(":")[1].split()) >= n:
            return [int(w, 16) for w in lines[-1].split(":")[1].split()[:n]]
        ready, _, _ = select.select([mon], [], [], 0.2)
        if ready:
            text += mon.recv(65536).decode(errors="replace")
    raise TimeoutError(f"QEMU's monitor did not answer xp at {addr:#x}: {text[-200:]!r}")


def drive_onboard(port: str, seconds: float = 1.5) -> None:
    """A reference move in on-board mode over ``port``: MODE, SEGMENT, frames of the reference
    itself at 30 Hz of board time until ``seconds`` of board time, then back and disabled."""
    cfg = LinkConfig(reply_timeout_s=1.0, retries=3, reset_on_open=False, boot_timeout_s=20)
    ref = Reference(start=0.0, target=0.5, t0=0.2, duration=1.0)
    line = LinePath(ref, 0.0)
    with OnboardLink(port, cfg) as link:
        link.enable()
        st = link.set_mode(codec.Mode.ONBOARD, 0.0)
        link.send_segment(ref, 0.0)
        while st.t_us < seconds * 1e6:
            t = st.t_us * 1e-6
            st = link.send_frame(t, line(np.array([t]))[0][0])
            time.sleep(0.033)
        link.set_mode(codec.Mode.HOST_TARGETS, 0.0)
        link.disable()


def qemu_pty(proc: subprocess.Popen[bytes]) -> str:
    """The pty QEMU (started with ``-serial pty``) put the board's UART on."""
    assert proc.stdout is not None
    for _ in range(20):
        port = re.search(r"/dev/pts/\d+", proc.stdout.readline().decode())
        if port:
            return port.group(0)
    raise AssertionError("QEMU did not open a pty")


def run_qemu(elf: Path, work: Path) -> dict[str, int]:
    sock = work / "monitor.sock"
    cmd = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-serial", "pty", "-icount",
           "shift=0", "-monitor", f"unix:{sock},server,nowait", "-kernel", str(elf)]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        drive_onboard(qemu_pty(proc))
        syms = symbols(elf)
        mon = socket.socket(socket.AF_UNIX)
        mon.connect(str(sock))
        values = {}
        for name in COUNTERS:
            words = read_words(mon, syms[name], 2)
            values[name] = words[0] + (words[1] << 32 if name.endswith("_sum") else 0)
        mon.close()
        return values
    finally:
        proc.terminate()
        proc.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("build", nargs="?", type=Path, default=None,
                    help="build folder (default: a fresh one; make rebuilds only what is stale)")  # fmt: skip
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/firmware-arm.json (the numbers the docs quote)")  # fmt: skip
    args = ap.parse_args()
    fresh = tempfile.TemporaryDirectory(prefix="softwrist-bench-fw-")
    elves = build(args.build if args.build is not None else Path(fresh.name))
    values: dict[str, str] = {}
    print("firmware          flash [B]   RAM [B] (static; stack not counted)")
    for name, elf in elves.items():
        flash, ram = footprint(elf)
        values |= {f"{name}_flash": f"{flash:,}", f"{name}_ram": f"{ram:,}",
                   f"{name}_flash_kB": f"{flash / 1e3:.1f}", f"{name}_ram_kB": f"{ram / 1e3:.1f}"}  # fmt: skip
        print(f"{name:16s} {flash:10d} {ram:9d}")
    ctrl = object_bytes(elves["mps2_an386"], "ctrl")  # the firmware's sw_controller_t
    values["controller_kB"] = f"{ctrl / 1e3:.1f}"
    print(f"the controller (sw_controller_t): {ctrl} B")
    with tempfile.TemporaryDirectory() as tmp:
        v = run_qemu(elves["mps2_an386"], Path(tmp))
    per_count = 200_000 / v["fw_calibration"]  # instructions per SysTick count
    n = v["fw_ticks"]
    print(f"\nQEMU mps2-an386, -icount shift=0: {n} on-board ticks, {per_count:.1f} instructions "
          "per SysTick count")  # fmt: skip
    print("per 1 kHz tick       mean [instr]   max [instr]   max / 1 ms at 180 MHz")
    for label, key in (("sw_update", "update"), ("whole tick", "tick")):
        mean = v[f"fw_{key}_cycles_sum"] / n * per_count
        worst = v[f"fw_{key}_cycles_max"] * per_count
        values |= {f"{key}_mean": f"{mean:,.0f}", f"{key}_max": f"{worst:,.0f}",
                   f"{key}_mhz": f"{worst / 1e3:.0f}", f"{key}_f446": f"{worst / 180e3:.2f}"}  # fmt: skip
        print(f"{label:18s} {mean:13.0f} {worst:13.0f}   {worst / 180e3:8.2f}")
    if args.write_figures:
        from figures import write_figure

        note = ("paper design, single precision: flash (text + data) and static RAM (data + bss) "
                "[bytes], controller_kB the sw_controller_t in it [kB]; instructions per 1 kHz "
                "tick under QEMU (-icount shift=0), mean and max; *_mhz: the clock [MHz] the max "
                "needs to fit one 1 ms tick, *_f446: its share of a 180 MHz tick")  # fmt: skip
        path = write_figure("firmware-arm", "benchmarks/bench_firmware_arm.py --write-figures",
                            values=values, note=note)  # fmt: skip
        print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
