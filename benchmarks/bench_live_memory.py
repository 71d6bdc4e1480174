"""The live path's memory over a long session: bounded history against keeping every command.

Run:  .venv/bin/python benchmarks/bench_live_memory.py [--counts 1000,10000,100000]

For each N, N live commands (1-50 ms apart in simulated time, no real time; one in five a
target pose through the shaper, the rest velocity commands, uniform in +-0.5 rad or rad/s) are
pushed into the shaped live path of the rig preset with the hand
(:func:`~softwrist.control.live_command.shaped_commands`): once with its default bound
(``keep`` = :data:`~softwrist.control.target_shaper.HISTORY` segments and plans), once keeping
every command (``keep`` = N, the path before the bound). Table per N and path: the segments and
the Ruckig plans held, the Python memory the path holds after the N commands (``tracemalloc``,
current traced size less the size before the path was made [KiB]; the plans' own C++ storage is
not traced, their count is) and the wall-clock time per push [us] (load-dependent, for scale).
"""

from __future__ import annotations

import argparse
import gc
import time
import tracemalloc

import numpy as np

from figures import print_table
from softwrist.control.live_command import LiveCommand, LiveCommands, shaped_commands
from softwrist.control.target_shaper import HISTORY, SHAPER_BEND_MAX
from softwrist.model.params import WristParams
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.study import with_payload

WRIST = with_payload(WristParams(), True)


def commands(count: int, seed: int = 23) -> list[LiveCommand]:
    """The session's ``count`` commands (module docstring)."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 0.05, count))
    poses = rng.random(count) < 0.2
    u = rng.uniform(-0.5, 0.5, (count, 2))
    return [
        LiveCommand(
            float(t[k]), "pose" if poses[k] else "velocity", (float(u[k, 0]), float(u[k, 1]))
        )
        for k in range(count)
    ]


def measure(session: list[LiveCommand], keep: int) -> tuple[int, int, float, float]:
    """(segments held, plans held, traced memory held [KiB], time per push [us])."""
    act = rig_preset(0).actuation
    gc.collect()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    path: LiveCommands = shaped_commands(WRIST, act.stepper, act.spring, SHAPER_BEND_MAX, keep=keep)
    start = time.perf_counter()
    for command in session:
        path.push(command)
    wall = time.perf_counter() - start
    gc.collect()
    held = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert path.shaper is not None
    return path.held, path.shaper.held, held / 1024.0, 1e6 * wall / len(session)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--counts", default="1000,10000,100000", help="comma-separated N")
    args = ap.parse_args()
    columns = ["commands", "path", "segments held", "plans held", "memory held [KiB]",
               "per push [us]"]  # fmt: skip
    rows = []
    measure(commands(100), 100)  # a warm-up: the one-time allocations of a first path and plan
    for count in (int(c) for c in args.counts.split(",")):
        session = commands(count)
        for label, keep in ((f"bounded (keep {HISTORY})", HISTORY), ("every command", count)):
            seg, plans, kib, us = measure(session, max(keep, 2))
            rows.append([f"{count:,}", label, f"{seg:,}", f"{plans:,}", f"{kib:,.0f}", f"{us:.0f}"])
            print(" | ".join(rows[-1]), flush=True)
    print_table(columns, rows)


if __name__ == "__main__":
    main()
