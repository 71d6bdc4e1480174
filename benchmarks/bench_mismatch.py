"""Every controller design against the paper's ID-MPC over the plant-mismatch grid (rig preset).

Run:  .venv/bin/python benchmarks/bench_mismatch.py [--quick] [--workers 2]

The controller's model is always the nominal wrist (kb 0.5 N m/rad, zeta 0, with or without
the nominal 0.4 kg hand); the plant's stiffness, inertia and damping ratio differ. Motion: the
35 deg ulnar move (10 s run). Then the robust controller on the 2 N pulse and the 30 deg,
0.5 Hz circle for plants kb x 0.7 and 1.3. Prints a Markdown table: RMSE, steady-state error (last sample),
2 % settling time, and "div" when the wrist diverged (RMSE > 0.1 rad or no settling).
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import platform
import time
from dataclasses import replace
from multiprocessing import Pool

import numpy as np

from softwrist.campaign.runs import scale_inertia
from softwrist.control.paths import CirclePath, LinePath, tip_direction_error
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.metrics import compute_metrics, recovery_time
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import Disturbance, paper_scenario


def run_case(case: tuple[str, float, float, float, bool]) -> tuple[tuple, str]:
    name, k, inertia, zeta, hand = case
    model = WristParams(payload=PayloadParams() if hand else None)
    plant = replace(
        scale_inertia(model, inertia), stiffness=model.stiffness * k, damping_ratio=zeta
    )
    sc = paper_scenario("ulnar")
    rig = rig_preset()
    r = simulate_rig(plant, make_controller(name, model, 0.0, rig), LinePath(sc.reference), rig,
                     sc.duration)  # fmt: skip
    m = compute_metrics(r)
    if not math.isfinite(m.rmse_rad) or m.rmse_rad > 0.1 or m.settling_time_s is None:
        return case, f"div ({m.rmse_rad:.2g})" if math.isfinite(m.rmse_rad) else "div"
    return case, f"{m.rmse_rad:.2e} / {m.steady_state_error_rad:.1e} / {m.settling_time_s:.2f}"


def run_extra(case: tuple[str, bool, float, float]) -> tuple[tuple, str]:
    kind, hand, zeta, k = case
    model = WristParams(payload=PayloadParams() if hand else None)
    plant = replace(model, stiffness=model.stiffness * k, damping_ratio=zeta)
    rig = rig_preset()
    if kind == "circle":
        path = CirclePath()
        r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), path, rig, 8.0)
        ur, _, _ = path(r.t)
        err = tip_direction_error(np.column_stack([r.ux, r.uy]), ur)[r.t >= path.steady_start]
        return case, f"tip-direction RMSE {math.degrees(float(np.sqrt(np.mean(err**2)))):.2f} deg"
    sc = paper_scenario("ulnar")
    d = Disturbance()
    r = simulate_rig(plant, make_controller("robust", model, 0.0, rig), LinePath(sc.reference),
                     rig, 6.0, disturbance=d)  # fmt: skip
    rec = recovery_time(r)
    peak = float(np.max(np.abs(r.error[r.t >= d.start])))
    return case, f"recovery {rec if rec is None else round(rec, 3)} s, peak error {peak:.3f} rad"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="stiffness x hand grid only")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    if args.quick:
        plants = [(k, 1.0, 0.0, h) for h in (False, True) for k in (0.7, 1.0, 1.3)]
    else:
        plants = [(k, i, z, h) for h in (False, True) for k, i, z in
                  itertools.product((0.7, 1.0, 1.3), (0.8, 1.2), (0.0, 0.2))]  # fmt: skip
    names = ["robust", "robust-no-stiffness", "robust-no-latency", "fast-offset-free", "paper"]
    cases = [(n, *p) for p in plants for n in names]
    with Pool(args.workers) as pool:
        res = dict(pool.map(run_case, cases))
        extra = dict(pool.map(run_extra, [(c, h, z, k) for c in ("pulse", "circle")
                                           for k in (0.7, 1.3) for h in (False, True)
                                           for z in (0.0, 0.1)]))  # fmt: skip
    print("RMSE [rad] / steady-state error [rad] / 2 % settling [s]; rig preset, ulnar 35 deg\n")
    print("| kb x | inertia x | zeta | hand | " + " | ".join(names) + " |")
    print("|" + "---|" * (4 + len(names)))
    for p in plants:
        cells = " | ".join(res[(n, *p)] for n in names)
        print(f"| {p[0]} | {p[1]} | {p[2]} | {'yes' if p[3] else 'no'} | {cells} |")
    print("\nrobust controller (pulse: 2 N tip pulse at the paper's time; circle: 30 deg, 0.5 Hz,")
    print("tip-direction RMSE after spin-up):")
    for (kind, hand, zeta, k), text in extra.items():
        print(f"- {kind}, kb x {k}, hand {'yes' if hand else 'no'}, zeta {zeta}: {text}")
    print(
        f"\n{platform.node()} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
