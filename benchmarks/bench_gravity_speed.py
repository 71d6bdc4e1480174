"""Where a gravity-control run's CPU time goes: the holdable clamp, the moving-base force and
the rest (docs/gravity-control.md, Section 3).

Two runs of bench_gravity_control.py's setting (the CC plant on a moving base, the rig preset,
0.2 kg held, the feed-forward and the clamp): the straight hand kept level on the +-30 deg pitch
sweep, and 20 deg of flexion held relative to the +-60 deg sweep. The process's CPU time
(``time.process_time``, not the wall clock: the machine's load changes little of it) of the
whole run, of :meth:`HoldableClamp.clamp` and of
:func:`~softwrist.model.noninertial.base_generalised_force` (the plant's and the
feed-forward's calls).

Run: ``.venv/bin/python benchmarks/bench_gravity_speed.py [--duration S]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

from bench_gravity_control import DEG, run
from softwrist.control import gravity_feedforward
from softwrist.control.holdable_clamp import HoldableClamp
from softwrist.model.forearm import forearm_motion
from softwrist.simulation import plant

COLUMNS = ["run", "simulated [s]", "MPC steps", "total [CPU s]", "clamp [CPU s]",
           "moving-base force [CPU s]", "force calls"]  # fmt: skip


class _Meter:
    """CPU seconds and calls of the functions it wraps."""

    def __init__(self) -> None:
        self.cpu: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def wrap(self, key: str, f: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            t = time.process_time()
            try:
                return f(*args, **kwargs)
            finally:
                self.cpu[key] = self.cpu.get(key, 0.0) + time.process_time() - t
                self.calls[key] = self.calls.get(key, 0) + 1

        return timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=0.5, help="length of each run [s]")
    args = ap.parse_args()
    from figures import print_table

    meter = _Meter()
    force = plant.base_generalised_force
    plant.base_generalised_force = meter.wrap("force", force)  # type: ignore[assignment]
    gravity_feedforward.base_generalised_force = meter.wrap("force", force)  # type: ignore[assignment]
    HoldableClamp.clamp = meter.wrap("clamp", HoldableClamp.clamp)  # type: ignore[method-assign]
    rows = []
    cases = (("hand level, pitch +-30 deg", "pitch-30", 0.0, "hand-level"),
             ("relative hold, pitch +-60 deg", "pitch", 20 * DEG, "relative"))  # fmt: skip
    for name, motion, alpha, mode in cases:
        meter.cpu, meter.calls = {}, {}
        t = time.process_time()
        _, gc = run(forearm_motion(motion), 0.2, alpha, 90 * DEG, ff=True, mode=mode, clamp=True,
                    duration=args.duration)  # fmt: skip
        total = time.process_time() - t
        rows.append([name, f"{args.duration:g}", str(gc.report().t.size), f"{total:.2f}",
                     f"{meter.cpu.get('clamp', 0.0):.2f}", f"{meter.cpu.get('force', 0.0):.2f}",
                     str(meter.calls.get("force", 0))])  # fmt: skip
    print_table(COLUMNS, rows)


if __name__ == "__main__":
    main()
