"""The baseline designs against the default design and the paper's ID-MPC (rig preset).

Run:  .venv/bin/python benchmarks/bench_baselines.py [--tune] [--nmpc] [--workers 2]

``--tune`` first runs the fair-tuning search: for each baseline a grid of its 1-2 gains on
the nominal plant (rig preset, 35 deg ulnar move, 10 s, bare wrist and with the hand), keeping
the gains of least mean RMSE over the two among those that neither diverge nor fail to settle
(RMSE > 0.1 rad or no 2 % settling) on either (if none does, the least mean RMSE). It prints the search and then uses the winners.
Without it the tuned defaults of ``softwrist.control.baselines`` run. The table: a few rows of
the mismatch grid (``bench_mismatch.py``), cells RMSE [rad] / final error [rad] / 2 % settling
[s], "div (x)" when diverged or unsettled (x: RMSE). ``--nmpc`` adds the CasADi NMPC (slow).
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

from softwrist.campaign.runs import scale_inertia
from softwrist.control.baselines import make_baseline
from softwrist.control.baselines.computed_torque import ComputedTorqueGains
from softwrist.control.baselines.mrac import MRACGains
from softwrist.control.baselines.pi_travel import PITravelGains
from softwrist.control.baselines.sliding_mode import SlidingModeGains
from softwrist.control.command import Controller2D
from softwrist.control.paths import LinePath
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import baseline_rig, make_controller
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.rig import RigSettings, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import paper_scenario

GRIDS: dict[str, list[object]] = {
    "pi-travel": [PITravelGains(kp=p, ki=i) for p in (0.0, 0.25, 0.5) for i in (1, 2, 5, 10)],
    "computed-torque": [
        ComputedTorqueGains(omega=w, zeta=z) for w in (2, 3, 5, 10) for z in (0.7, 1.0, 2.0)
    ],
    "sliding-mode": [SlidingModeGains(lam=a, k=k) for a in (2, 5, 10) for k in (2, 5, 20)],
    "mrac": [MRACGains(lam=a, gamma=g) for a in (2, 5, 10) for g in (0.0, 0.3, 1.0, 3.0)],
}


def controller(name: str, model: WristParams, rig: RigSettings, gains: object) -> Controller2D:
    if name in ("robust", "paper"):
        return make_controller(name, model, 0.0, rig)
    return make_baseline(name, model, baseline_rig(rig), gains)


def run(case: tuple) -> tuple[tuple, tuple[float, float, float | None, bool]]:
    name, gains, k, inertia, zeta, hand = case
    model = WristParams(payload=PayloadParams() if hand else None)
    plant = replace(scale_inertia(model, inertia), stiffness=model.stiffness * k,
                    damping_ratio=zeta)  # fmt: skip
    sc, rig = paper_scenario("ulnar"), rig_preset()
    r = simulate_rig(plant, controller(name, model, rig, gains), LinePath(sc.reference), rig,
                     sc.duration)  # fmt: skip
    m = compute_metrics(r)
    bad = not math.isfinite(m.rmse_rad) or m.rmse_rad > 0.1 or m.settling_time_s is None
    return case, (m.rmse_rad, m.steady_state_error_rad, m.settling_time_s, bad)


def cell(res: tuple[float, float, float | None, bool]) -> str:
    rmse, final, settle, bad = res
    if bad:
        return f"div ({rmse:.2g})" if math.isfinite(rmse) else "div"
    return f"{rmse:.2e} / {final:.1e} / {settle:.2f}"


def tune(pool: Pool) -> dict[str, object]:
    cases = [(n, g, 1.0, 1.0, 0.0, h) for n, grid in GRIDS.items() for g in grid
             for h in (False, True)]  # fmt: skip
    res = dict(pool.map(run, cases))
    best: dict[str, object] = {}
    print("Tuning on the nominal plant (rig, ulnar 35 deg, 10 s): RMSE bare | hand [rad]\n")
    for name, grid in GRIDS.items():
        scores = []
        for g in grid:
            bare, hand = res[(name, g, 1.0, 1.0, 0.0, False)], res[(name, g, 1.0, 1.0, 0.0, True)]
            ok = not (bare[3] or hand[3])
            score = (bare[0] + hand[0]) / 2 if ok else math.inf
            scores.append(score)
            print(f"- {name} {g}: {cell(bare)} | {cell(hand)}")
        i = min(range(len(grid)), key=scores.__getitem__)
        note = ""
        if not math.isfinite(scores[i]):  # nothing settles on both: least mean RMSE
            rm = [res[(name, g, 1.0, 1.0, 0.0, h)][0] for g in grid for h in (False, True)]
            i = min(range(len(grid)), key=lambda j: rm[2 * j] + rm[2 * j + 1])
            scores[i] = (rm[2 * i] + rm[2 * i + 1]) / 2
            note = "; no gains settle on both plants"
        best[name] = grid[i]
        print(f"  chosen: {grid[i]} (mean RMSE {scores[i]:.2e}{note})\n")
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tune", action="store_true", help="grid-search each baseline's gains first")
    ap.add_argument("--nmpc", action="store_true", help="add the CasADi NMPC (slow)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    t0 = time.perf_counter()
    names = [*GRIDS, *(["nmpc"] if args.nmpc else []), "robust", "paper"]
    plants = [(k, 1.0, 0.0, h) for h in (False, True) for k in (0.7, 1.0, 1.3)]
    plants += [(1.0, 1.0, 0.2, h) for h in (False, True)]
    with Pool(args.workers) as pool:
        gains: dict[str, object] = tune(pool) if args.tune else {}
        cases = [(n, gains.get(n), *p) for p, n in itertools.product(plants, names)]
        res = dict(pool.map(run, cases))
    print("RMSE [rad] / final error [rad] / 2 % settling [s]; rig preset, ulnar 35 deg, 10 s;")
    print("the controller's model is the nominal wrist\n")
    print("| kb x | inertia x | zeta | hand | " + " | ".join(names) + " |")
    print("|" + "---|" * (4 + len(names)))
    for p in plants:
        cells = " | ".join(cell(res[(n, gains.get(n), *p)]) for n in names)
        print(f"| {p[0]} | {p[1]} | {p[2]} | {'yes' if p[3] else 'no'} | {cells} |")
    print(
        f"\n{platform.node()} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, {time.perf_counter() - t0:.0f} s"
    )


if __name__ == "__main__":
    main()
