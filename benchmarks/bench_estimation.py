"""Proprioception without a camera: the estimator against its two baselines (docs/estimation.md).

Run:  .venv/bin/python benchmarks/bench_estimation.py [--hold 600] [--seed 1] [--write-figures]

Records the scenarios of :mod:`softwrist.simulation.sensors.scoring` on the constant-curvature
plant with gravity, the hand and a 0.2 kg object picked up at 0.5 s, stepper-driven tendons
(whole microsteps) and both ICM-42688-P IMUs with their full error model (bias random walk on),
on the forearm pitched 45 degrees up in both conventions (palm up, palm down): the 35 degree
move (6 s) on the still forearm and walking (0.4 g vertical at 1.9 Hz), the circle (10 s)
walking, and a hold of ``--hold`` seconds after the move on the still forearm. The still rows
are the open-loop wrist (damping ratio 0.1); the walking rows are a wrist damped to a ratio of
``scoring.WALKING_DAMPING`` (0.7), the stand-in for the controlled wrist the issue scores on
(the open-loop wrist resonates near the walking frequency). The runs go on two worker
processes. Prints, per run and method (the estimator, the Mahony pair, the step-count
inverse), the alpha error RMS and maximum, the gamma error RMS where alpha > 0.2 rad, the error
at the end (for the hold, the drift), and for the estimator its held mass at the end and its
mean NEES (2 for a consistent filter). ``--write-figures`` writes docs/figures/estimation.json.
"""

from __future__ import annotations

import argparse
import math
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from figures import load, print_table, sci, write_figure
from softwrist.io.config import load_wrist
from softwrist.model.params import PayloadParams
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.scoring import (
    FOREARMS,
    HELD_MASS,
    METHODS,
    WALKING_DAMPING,
    estimate_all,
    nees,
    scenario_model,
    scenario_run,
    score,
)

LABELS = {"estimator": "estimator (EKF)", "mahony": "Mahony pair", "steps": "step-count inverse"}


def rows_for(
    name: str, duration: float, seed: int, palm: str, walking: bool, damping: float = 0.1
) -> list[list[str]]:
    """The table rows of one scenario, one per method."""
    model = scenario_model(replace(load_wrist(), payload=PayloadParams()), palm, damping)
    t0 = time.perf_counter()
    run = scenario_run(name, model, duration, SensorSet(seed=seed), palm, walking)
    index, est, track = estimate_all(run, model)
    label = f"{name} ({duration:g} s), {palm}, {'walking' if walking else 'still'}"
    if damping != 0.1:
        label += f", damping {damping:g}"
    print(f"{label}: recorded and estimated in {time.perf_counter() - t0:.0f} s")
    out = []
    for m in METHODS:
        s = score(est[m], run.u[index])
        gamma = "-" if math.isnan(s.gamma_rms) else f"{math.degrees(s.gamma_rms):.2f}"
        mass = f"{track.mass[-1]:.3f}" if m == "estimator" else "-"
        consistency = f"{np.mean(nees(track, run.u[index])):.1f}" if m == "estimator" else "-"
        out.append([label, LABELS[m], sci(s.alpha_rms), sci(s.alpha_max), gamma, sci(s.final),
                    mass, consistency])  # fmt: skip
    return out


def _rows(spec: tuple[str, float, int, str, bool, float]) -> list[list[str]]:
    name, duration, seed, palm, walking, damping = spec
    return rows_for(name, duration, seed, palm, walking, damping)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold", type=float, default=600.0, help="hold length [s]")
    ap.add_argument("--seed", type=int, default=1, help="seed of the sensors' errors")
    ap.add_argument("--write-figures", action="store_true", help="write docs/figures/*.json")
    args = ap.parse_args()
    start = load()
    runs = []
    for palm in FOREARMS:
        runs += [("hold", args.hold, args.seed, palm, False, 0.1),
                 ("move", 6.0, args.seed, palm, False, 0.1),
                 ("move", 6.0, args.seed, palm, True, WALKING_DAMPING),
                 ("circle", 10.0, args.seed, palm, True, WALKING_DAMPING)]  # fmt: skip
    with ProcessPoolExecutor(max_workers=2) as pool:
        done = list(pool.map(_rows, runs))
    order = [1, 2, 3, 0]  # per convention: the move, still and walking, the circle, the hold
    rows = [r for p in range(len(FOREARMS)) for i in order for r in done[4 * p + i]]
    cols = ["scenario", "method", "alpha RMS (rad)", "alpha max (rad)", "gamma RMS (deg)",
            "final error (rad)", f"held mass at the end (kg; true {HELD_MASS:g})",
            "mean NEES (2 if consistent)"]  # fmt: skip
    print_table(cols, rows)
    if args.write_figures:
        cmd = f"benchmarks/bench_estimation.py --hold {args.hold:g} --seed {args.seed}"
        write_figure("estimation", cmd + " --write-figures", columns=cols, rows=rows,
                     note="CC plant, gravity, hand + 0.2 kg, steppers, two ICM-42688-P",
                     load_at_start=start)  # fmt: skip


if __name__ == "__main__":
    main()
