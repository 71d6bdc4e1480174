"""Per-call cost of the health gates (docs/health.md) against the whole design update.

One nominal run of each design (``robust``, ``paper``) on the rig preset (steppers, 30 Hz camera,
the 35 degree move, 3 s) records every (t, frame) its update is given. Each design is then
replayed on that sequence from a fresh reset (cycled, reset outside the timing), and its gates
alone are replayed on the same inputs and the recorded outputs: the clock
(``Clock.admit``), the frame checks (``FrameGate.check``, and the rate gate's ``admits``
where a frame came) and the output clamps (``clamp_outputs``). The gates' share is their median
over the update's median.

Times are wall clock (``time.perf_counter_ns`` around each call, gc disabled, after a warm-up);
the machine is shared, so the load average is printed at the start and the end.

Run: ``.venv/bin/python benchmarks/bench_health.py [--cycles N]``.
"""

from __future__ import annotations

import argparse
import gc
import os
import time

import numpy as np

from softwrist.control.command import Command, Controller2D, Frame, PathLike
from softwrist.control.health import Clock, FrameGate, HealthRecord, clamp_outputs
from softwrist.control.paths import LinePath
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig


class _Recorder:
    """Steps a design and keeps the inputs and outputs of every call."""

    def __init__(self, design: Controller2D) -> None:
        self.design = design
        self.Ts = design.Ts
        self.calls: list[tuple[float, Frame | None]] = []
        self.out: list[Command] = []

    def reset(self, path: PathLike) -> None:
        self.design.reset(path)

    def follow(self, path: PathLike) -> None:
        self.design.follow(path)

    def update(self, t: float, frame: Frame | None) -> Command:
        self.calls.append((t, frame))
        cmd = self.design.update(t, frame)
        self.out.append(cmd)
        return cmd


def _time_design(name: str, rec: _Recorder, cycles: int) -> np.ndarray:
    model, rig = WristParams(), rig_preset()
    design = make_controller(name, model, rig=rig)
    path = LinePath()
    times: list[int] = []
    for c in range(cycles + 1):
        design.reset(path)
        gc.disable()
        for t, frame in rec.calls:
            t0 = time.perf_counter_ns()
            design.update(t, frame)
            dt = time.perf_counter_ns() - t0
            if c:
                times.append(dt)
        gc.enable()
    return np.asarray(times, dtype=float) * 1e-3


def _time_gates(rec: _Recorder, cycles: int) -> np.ndarray:
    lim = rec.design.limits  # type: ignore[attr-defined]
    times: list[int] = []
    for c in range(cycles + 1):
        record = HealthRecord()
        clock, gate = Clock(lim, rec.Ts, record), FrameGate(lim, record)
        gc.disable()
        for (t, frame), cmd in zip(rec.calls, rec.out, strict=True):
            f, x = cmd.tensions, cmd.travel
            t0 = time.perf_counter_ns()
            record.begin(t)
            tau = clock.admit(t)
            if frame is not None and tau is not None:
                tau_e = clock.map(frame.t_exposure)
                if gate.check(frame, tau, tau_e):
                    gate.admits(0.0, tau_e)
                    gate.accept(tau_e)
            clamp_outputs(f, x, lim, record)
            dt = time.perf_counter_ns() - t0
            if c:
                times.append(dt)
        gc.enable()
        assert record.total == 0, record.counts
    return np.asarray(times, dtype=float) * 1e-3


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=3, help="replays of the recorded run")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()}")
    model, rig = WristParams(), rig_preset()
    print(f"{'design':8} {'part':8} {'calls':>7} {'median us':>10} {'p99 us':>9} {'share':>7}")
    for name in ("robust", "paper"):
        rec = _Recorder(make_controller(name, model, rig=rig))
        simulate_rig(model, rec, LinePath(), rig, 3.0)
        full = _time_design(name, rec, args.cycles)
        gates = _time_gates(rec, args.cycles)
        share = float(np.median(gates)) / float(np.median(full))
        for part, x in (("update", full), ("gates", gates)):
            med, p99 = float(np.median(x)), float(np.percentile(x, 99))
            tail = f"{share:7.1%}" if part == "gates" else ""
            print(f"{name:8} {part:8} {x.size:7d} {med:10.2f} {p99:9.2f} {tail:>7}")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
