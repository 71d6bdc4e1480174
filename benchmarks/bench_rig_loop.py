"""The rig loop's controllers on the virtual rig: tracking of the true angle, plant vs model.

Run:  .venv/bin/python benchmarks/bench_rig_loop.py [--duration 4] [--motion ulnar]

Each cell is one ``softwrist run --virtual --fast`` (the device emulator on a pseudo-terminal,
the simulated undamped wrist driven by tendon travel, frames rendered at 30 Hz and tracked),
35 deg move, the controller's model always the default wrist; the plant's stiffness is set with
``--plant-set kb=...``. Cells: RMSE / final error of the true angle [rad] (the last sample
before the safe stop's ramp), "no settle" when it never stays in the 2 % band. Also the
compute time per cycle (p50 / p99, ms) of each controller at 100 Hz.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from softwrist.cli.main import main as softwrist

PLANTS = ("kb=0.5", "kb=0.35", "kb=0.65")
DESIGNS = (("robust", 100.0), ("robust", 200.0), ("paper", 100.0))


def run(design: str, rate: float, plant: str, duration: float, motion: str) -> dict:
    """One fast virtual run; its metrics and timing summary."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.csv"
        out = io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
            status = softwrist(["run", "--virtual", "--fast", "--motion", motion,
                                "--duration", str(duration), "--rate", str(rate),
                                "--design", design, "--plant-set", plant,
                                "--log", str(log)])  # fmt: skip
        summary = json.loads(log.with_suffix(".timing.json").read_text())
    summary["status"] = status
    return summary


def cell(s: dict) -> str:
    m = s["metrics"]
    settle = "" if m["settling_time_s"] is not None else ", no settle"
    stop = "" if s["status"] == 0 else f", stop: {s['reason']}"
    return f"{m['rmse_rad']:.2e} / {m['steady_state_error_rad']:.1e}{settle}{stop}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=4.0, help="run length [s]")
    ap.add_argument("--motion", default="ulnar", help="bending plane")
    args = ap.parse_args()
    t0 = time.perf_counter()
    print(f"bench_rig_loop: {platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs), "
          f"Python {platform.python_version()}, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    header = [f"{d}, {r:g} Hz" for d, r in DESIGNS]
    print("\n| virtual wrist | " + " | ".join(header) + " |")
    print("|---|" + "---|" * len(header))
    timing: dict[str, list[float]] = {}
    for plant in PLANTS:
        row = []
        for design, rate in DESIGNS:
            s = run(design, rate, plant, args.duration, args.motion)
            row.append(cell(s))
            if rate == 100.0 and plant == PLANTS[0]:
                timing[design] = [s["compute_ms"]["p50"], s["compute_ms"]["p99"]]
        print(f"| `--plant-set {plant}` | " + " | ".join(row) + " |", flush=True)
    for design, (p50, p99) in timing.items():
        print(f"compute per cycle, {design} at 100 Hz: p50 {p50:.2f} ms, p99 {p99:.2f} ms")
    print(f"\n{args.motion}, {args.duration:g} s runs; load {os.getloadavg()[0]:.2f}; "
          f"{time.perf_counter() - t0:.0f} s")  # fmt: skip


if __name__ == "__main__":
    main()
