"""The paper's hardware experiment on the virtual rig: each plausible rig setting and its figures.

Run:  .venv/bin/python benchmarks/bench_paper_rig.py [--workers 2] [--quick]

The paper ran its ID-MPC (Ts 0.1 s, p 10, m 5) on the wrist with the hand, four steppers on an
Arduino and an ArUco marker seen by a depth camera through ROS: the 35 deg move reached RMSE
6e-2 rad, settling 1.35 s (to the response's own final value), steady-state error 6e-2 rad,
and after a 2 N push at t = 2 s it stabilised again at t = 5 to 8.6 s (3 to 6.6 s after it).

Every row is the paper's design (``design`` "paper") with the hand on the MuJoCo twin in the
rig loop (steppers on series-elastic tendons, the 30 Hz camera with latency, noise and dropped
frames), 10 s, ulnar; one setting changed at a time from the row it names, then combined.
Per row: the move's RMSE, settling to the final value and to the target, steady-state error,
final angle; the same run with the push: recovery to the final value. The last row is
``softwrist reproduce``'s own case (:func:`~softwrist.simulation.study.paper_rig_cases`),
which must equal the preset row.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace

from softwrist.control.paths import LinePath
from softwrist.control.planar_adapter import PosePolicy
from softwrist.control.reference import Reference
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.mjcf import TwinSettings, twin_paper_rig
from softwrist.simulation.rig import RigSettings, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import Disturbance
from softwrist.simulation.study import (
    PAPER_HARDWARE,
    paper_rig_cases,
    run_case,
    with_payload,
)
from softwrist.simulation.twin import WristTwin

DURATION = 10.0  # [s]
#: The paper-rig preset before this study (friction 0.05, damping 0.1, spread 0.1, springs as
#: the model's): the scan's starting point.
BEFORE = TwinSettings(friction=0.05, damping_ratio=0.1, stiffness_spread=0.1)


@dataclass(frozen=True)
class Trial:
    """One rig setting: the twin, the camera, the motors and the design's own settings."""

    name: str
    twin: dict[str, object] = field(default_factory=dict)  # TwinSettings fields changed
    pose: PosePolicy = "estimated"
    latency_s: float = 0.033
    accel_steps_s2: float | None = None
    ts: float = 0.1
    pretension: float = 1.0
    push_n: float = 2.0
    push_s: float = 0.01
    k_t: float | None = None
    base: TwinSettings = BEFORE


def _rig(trial: Trial) -> RigSettings:
    rig = rig_preset(0)
    act = rig.actuation
    if trial.accel_steps_s2 is not None:
        act = replace(act, stepper=replace(act.stepper, max_accel_steps_s2=trial.accel_steps_s2))
    if trial.k_t is not None:
        act = replace(act, spring=replace(act.spring, k_t_n_per_m=trial.k_t))
    return replace(rig, actuation=act, sensor=replace(rig.sensor, latency_s=trial.latency_s))


def _reference() -> Reference:
    cs = load_controller(None)
    return Reference(kind=cs.reference.kind, target=cs.reference.target,  # type: ignore[arg-type]
                     duration=cs.reference.move_time)  # fmt: skip


def _run(trial: Trial, push: bool) -> dict[str, float | None]:
    hand: WristParams = with_payload(load_wrist(None), True)
    twin = replace(trial.base, **trial.twin)  # type: ignore[arg-type]
    rig = _rig(trial)
    ctrl = make_controller("paper", hand, 0.0, rig, ts=trial.ts, pretension=trial.pretension,
                           pose=trial.pose)  # fmt: skip
    ref = _reference()
    d = Disturbance(magnitude=trial.push_n, duration=trial.push_s) if push else None
    r = simulate_rig(WristTwin(hand, twin), ctrl, LinePath(ref, 0.0), rig, DURATION, d,
                     motion_start=ref.t0)  # fmt: skip
    m = compute_metrics(r)
    if push:
        return {"rec_final": m.recovery_time_to_final_s, "rec": m.recovery_time_s}
    return {"rmse": m.rmse_rad, "settle_final": m.settling_time_to_final_s,
            "settle": m.settling_time_s, "sse": m.steady_state_error_rad,
            "final": float(r.alpha[-1])}  # fmt: skip


def _work(item: tuple[int, Trial]) -> tuple[int, dict[str, float | None], float]:
    t0 = time.process_time()
    i, trial = item
    out = {**_run(trial, False), **_run(trial, True)}
    return i, out, time.process_time() - t0


def _reproduce_case() -> tuple[int, dict[str, float | None], float]:
    t0 = time.process_time()
    cs = load_controller(None)
    cases = paper_rig_cases(load_wrist(None), cs.controller, _reference())
    _, move = run_case(replace(cases[0], duration=DURATION))
    _, pushed = run_case(replace(cases[-1], duration=DURATION))
    out = {"rmse": move.rmse_rad, "settle_final": move.settling_time_to_final_s,
           "settle": move.settling_time_s, "sse": move.steady_state_error_rad,
           "final": math.nan, "rec_final": pushed.recovery_time_to_final_s,
           "rec": pushed.recovery_time_s}  # fmt: skip
    return -1, out, time.process_time() - t0


def trials(quick: bool) -> list[Trial]:
    """The rows (module docstring)."""
    ref: PosePolicy = "reference"
    rows = [
        Trial("before: paper-rig preset, pose estimated"),
        Trial("springs 0.8 x model", twin={"stiffness_scale": 0.8}),
        Trial("springs 1.3 x model", twin={"stiffness_scale": 1.3}),
        Trial("pretension 3 N", pretension=3.0),
        Trial("friction mu 0", twin={"friction": 0.0}),
        Trial("friction mu 0.2", twin={"friction": 0.2}),
        Trial("camera latency 0.1 s", latency_s=0.1),
        Trial("camera latency 0", latency_s=0.0),
        Trial("MPC at 100 Hz (Ts 0.01 s)", ts=0.01),
        Trial("steppers 5x acceleration", accel_steps_s2=1e5),
        Trial("pose: predicted", pose="predicted"),
        Trial("pose: reference", pose=ref),
        Trial("reference, springs 0.9", pose=ref, twin={"stiffness_scale": 0.9}),
        Trial("reference, springs 0.8", pose=ref, twin={"stiffness_scale": 0.8}),
        Trial("reference, friction 0.2", pose=ref, twin={"friction": 0.2}),
        Trial("reference, latency 0.1 s", pose=ref, latency_s=0.1),
        Trial("reference, pretension 3 N", pose=ref, pretension=3.0),
        Trial("reference, push 2 N for 0.1 s", pose=ref, push_s=0.1),
        Trial(
            "reference, springs 0.9, mu 0.1",
            pose=ref,
            twin={"stiffness_scale": 0.9, "friction": 0.1},
        ),
        Trial("after: paper-rig preset, pose reference", pose=ref, base=twin_paper_rig()),
        Trial("after, latency 0.1 s", pose=ref, base=twin_paper_rig(), latency_s=0.1),
        Trial("after, springs 0.8", pose=ref, base=twin_paper_rig(), twin={"stiffness_scale": 0.8}),
        Trial("after, push 2 N for 0.5 s", pose=ref, base=twin_paper_rig(), push_s=0.5),
    ]
    return [rows[0], rows[11], rows[-4]] if quick else rows


def _fmt(x: float | None, spec: str) -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def _row(name: str, o: dict[str, float | None]) -> str:
    return (f"| {name} | {_fmt(o['rmse'], '.3f')} | {_fmt(o['settle_final'], '.2f')} | "
            f"{_fmt(o['settle'], '.2f')} | {_fmt(o['sse'], '.3f')} | {_fmt(o['final'], '.3f')} | "
            f"{_fmt(o['rec_final'], '.2f')} |")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--quick", action="store_true", help="three rows only")
    ap.add_argument("--only", metavar="TEXT", help="only the rows whose name contains TEXT")
    args = ap.parse_args()
    rows = [t for t in trials(args.quick) if args.only is None or args.only in t.name]
    t0 = time.perf_counter()
    results: dict[int, tuple[dict[str, float | None], float]] = {}
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(_work, (i, t)) for i, t in enumerate(rows)]
        futures.append(pool.submit(_reproduce_case))
        for fut in futures:
            i, out, cpu = fut.result()
            results[i] = (out, cpu)
    hw = PAPER_HARDWARE
    print(f"# paper's rig on the virtual rig ({platform.node()}, {DURATION:g} s runs)\n")
    print(
        "| setting | RMSE [rad] | settling to final [s] | settling to target [s] "
        "| steady-state error [rad] | final alpha [rad] | push: recovery to final [s] |"
    )
    print("|---|---|---|---|---|---|---|")
    print(f"| **paper (hardware)** | {hw['rmse_rad']:.2f} | {hw['settling_time_s']:.2f} | - | "
          f"{hw['steady_state_error_rad']:.2f} | - | {hw['recovery_min_s']:g} to "
          f"{hw['recovery_max_s']:g} |")  # fmt: skip
    for i, t in enumerate(rows):
        print(_row(t.name, results[i][0]))
    print(_row("softwrist reproduce's case", results[-1][0]))
    cpu = sum(c for _, c in results.values())
    print(f"\n{len(rows) + 1} settings, {2 * (len(rows) + 1)} runs: "
          f"{time.perf_counter() - t0:.0f} s wall, {cpu:.0f} s CPU on {args.workers} workers, "
          f"load {os.getloadavg()[0]:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
