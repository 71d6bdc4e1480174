"""The paper's ID-MPC under each pose policy and rate estimator: simulation, rig, virtual rig.

Run:  .venv/bin/python benchmarks/bench_pose_policy.py [--workers 2] [--duration 10]

Each configuration is one ``pose`` of :class:`~softwrist.control.planar_adapter.PlanarSettings`
(where the travel x = B^T (a_pose e) + F / k_t is evaluated: the estimated angle, the outer
step's prediction, or the reference) with one rate estimator (``fd``: the finite difference of
the last two frames; ``kf``: the two-state Kalman filter,
:class:`~softwrist.control.angle_estimator.AngleEstimator`, ``EstimatorConfig()``, the rig
loop's filter). Sections:

* ``ideal``: the paper's study in the rig loop (``preset`` "ideal": ideal tension source, the
  exact state sampled at every 1 ms step): the 35 degree ulnar move, the 2 N push with the hand,
  the 30 degree, 0.5 Hz circle;
* ``rig``: the same motions on the rig preset (steppers on series-elastic tendons, 30 Hz
  camera with 33 ms latency, 1 mrad noise, 2 % dropped frames), the plant as the model, the
  move on a 30 % softer spring (kb x 0.7), and the move held for 20 s (the RMSE over its last
  5 s: does the wrist stay where it settled?);
* ``virtual``: ``softwrist run --virtual --fast --design paper`` (the device emulator on a
  pseudo-terminal, frames rendered at 30 Hz and tracked, the undamped wrist), 35 degree move, 4 s,
  on the model's wrist and ``--plant-set kb=0.35`` / ``kb=0.65``, and held for 12 s (the RMSE
  over its last 4 s).

Cells: RMSE [rad] / final error [rad] / 2 % settling [s] ("-": never settles), "div" when the
run diverged (with the RMSE up to the divergence). For the push: recovery [s] after the
pulse in place of settling. For the circle the planar design follows the projection of the
circle on its plane: RMSE and final value of the in-plane error e . (u_ref - u).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from softwrist.cli.main import main as softwrist
from softwrist.cli.run_controllers import loop_rig
from softwrist.control.angle_estimator import EstimatorConfig
from softwrist.control.command import Controller2D
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.paths import CirclePath
from softwrist.control.planar_adapter import POSE_POLICIES, PosePolicy
from softwrist.control.reference import Reference
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation import controllers
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.study import Case, run_case

ESTIMATORS = ("fd", "kf")
CONFIGS = [(p, e) for p in POSE_POLICIES for e in ESTIMATORS]
MOVE = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)


def estimator_for(kind: str) -> EstimatorConfig | None:
    """The rate estimator of a configuration (None: the finite difference)."""
    return None if kind == "fd" else EstimatorConfig()


def factory(
    pose: PosePolicy, kind: str
) -> Callable[[WristParams, float, RigSettings], Controller2D]:
    """A simulation case's controller: the paper's design with ``pose`` and ``kind``."""

    def make(model: WristParams, gamma: float, rig: RigSettings) -> Controller2D:
        return controllers.make_controller(
            "paper", model, gamma, rig, pose=pose, estimator=estimator_for(kind)
        )

    return make


def _sim_cases(duration: float) -> list[tuple[str, str, Case]]:
    """(section, label, case) of the simulated sections (a "hold" label: a 20 s case)."""
    bare = WristParams()
    hand = replace(bare, payload=PayloadParams())
    soft = replace(bare, stiffness=0.7 * bare.stiffness)
    s = IDMPCSettings()
    out = []
    for preset in ("ideal", "rig"):
        kw = {"preset": preset, "design": "paper", "duration": duration}
        out += [
            (preset, "move", Case("move", "ulnar", bare, bare, s, MOVE, **kw)),
            (
                preset,
                "push (hand)",
                Case("push", "ulnar", hand, hand, s, MOVE, disturbance=True, **kw),
            ),
            (preset, "circle", Case("circle", "ulnar", bare, bare, s, MOVE, circle=True, **kw)),
        ]
    out.append(("rig", "move, kb x 0.7", Case("soft", "ulnar", soft, bare, s, MOVE,
                                              preset="rig", design="paper", duration=duration)))  # fmt: skip
    out.append(("rig", "move, 20 s: hold", Case("hold", "ulnar", bare, bare, s, MOVE,
                                                preset="rig", design="paper", duration=20.0)))  # fmt: skip
    return out


def _late_rmse(t: np.ndarray, err: np.ndarray, last: float) -> str:
    """RMSE of ``err`` over the last ``last`` seconds."""
    late = t >= t[-1] - last
    return f"late {np.sqrt(np.mean(err[late] ** 2)):.1e}"


def _sim_cell(item: tuple[Case, PosePolicy, str]) -> str:
    """One simulated run's cell (in a worker process)."""
    case, pose, kind = item
    result, m = run_case(case, make=factory(pose, kind))
    div = " div" if m.diverged else ""
    if case.circle:
        e = np.array([1.0, 0.0])
        u = np.column_stack([result.ux, result.uy]) @ e
        err = CirclePath()(result.t)[0] @ e - u
        return f"{np.sqrt(np.mean(err**2)):.2e} / {abs(err[-1]):.1e}{div}"
    third = m.recovery_time_s if case.disturbance else m.settling_time_s
    t3 = "-" if third is None else f"{third:.2f}"
    if case.name == "hold":
        t3 = _late_rmse(result.t, result.error, 5.0)
    return f"{m.rmse_rad:.2e} / {m.steady_state_error_rad:.1e} / {t3}{div}"


def _install_factories() -> None:
    """``paper_<pose>_<estimator>`` factories in this module for ``softwrist run --design
    bench_pose_policy:NAME`` (the CLI's user-factory interface, at its default hardware)."""
    for pose, kind in CONFIGS:

        def make(*, model: WristParams, gamma: float, ts: float | None, alpha_max: float,
                 pretension: float, rate_hz: float, _p: PosePolicy = pose,
                 _k: str = kind) -> Controller2D:  # fmt: skip
            rig = loop_rig(30.0, None, None)
            return controllers.make_controller(
                "paper", model, gamma, rig, rate_hz, ts=ts, alpha_max=alpha_max,
                pretension=pretension, pose=_p, estimator=estimator_for(_k),
            )  # fmt: skip

        globals()[f"paper_{pose}_{kind}"] = make


_install_factories()


def _virtual_cell(pose: str, kind: str, plant: str, duration: float) -> str:
    """One ``softwrist run --virtual --fast`` with the configuration's factory."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.csv"
        argv = ["run", "--virtual", "--fast", "--motion", "ulnar", "--duration", str(duration),
                "--design", f"bench_pose_policy:paper_{pose}_{kind}", "--log", str(log)]  # fmt: skip
        if plant:
            argv += ["--plant-set", plant]
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            status = softwrist(argv)
        s = json.loads(log.with_suffix(".timing.json").read_text())
        if duration > 10.0:
            t, ref, a = _log_columns(log)
    m = s["metrics"]
    t3 = "-" if m["settling_time_s"] is None else f"{m['settling_time_s']:.2f}"
    if duration > 10.0:
        t3 = _late_rmse(t, ref - a, 4.0)
    stop = "" if status == 0 else f" safe stop: {s['reason'].split(':')[0]}"  # no "|" in a cell
    return f"{m['rmse_rad']:.2e} / {m['steady_state_error_rad']:.1e} / {t3}{stop}"


def _log_columns(log: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], in-plane reference and true angle [rad] of a rig log."""
    from softwrist.io.rig_log import read_rig_log

    r = read_rig_log(log)
    return r.t, r.alpha_ref, r.alpha


def _table(title: str, rows: list[tuple[str, list[str]]]) -> None:
    header = [f"{p}, {k}" for p, k in CONFIGS]
    print(f"\n{title}\n\n| run | " + " | ".join(header) + " |")
    print("|---|" + "---|" * len(header))
    for label, cells in rows:
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2, help="processes of the simulated runs")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated run length [s]")
    ap.add_argument("--virtual-duration", type=float, default=4.0, help="virtual run [s]")
    ap.add_argument("--no-virtual", action="store_true", help="skip the virtual rig")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # the CLI imports the factories
    t0 = time.perf_counter()
    print(f"bench_pose_policy: {platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs), "
          f"Python {platform.python_version()}, load {os.getloadavg()[0]:.2f}")  # fmt: skip
    cases = _sim_cases(args.duration)
    items = [(c, p, k) for _, _, c in cases for p, k in CONFIGS]
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        cells = list(pool.map(_sim_cell, items))
    n = len(CONFIGS)
    for section in ("ideal", "rig"):
        rows = [(label, cells[i * n : (i + 1) * n])
                for i, (sec, label, _) in enumerate(cases) if sec == section]  # fmt: skip
        _table(f"{section} preset, {args.duration:g} s runs "
               "(RMSE / final error / settling or recovery)", rows)  # fmt: skip
    print(f"\nsimulated sections: {time.perf_counter() - t0:.0f} s")
    if not args.no_virtual:
        t1 = time.perf_counter()
        rows = []
        for plant in ("", "kb=0.35", "kb=0.65"):
            row = [_virtual_cell(p, k, plant, args.virtual_duration) for p, k in CONFIGS]
            rows.append((f"`--plant-set {plant}`" if plant else "as the model", row))
        row = [_virtual_cell(p, k, "", 12.0) for p, k in CONFIGS]
        rows.append(("as the model, 12 s: hold", row))
        _table(f"virtual rig, 35 deg move, {args.virtual_duration:g} s "
               "(RMSE / final error / settling)", rows)  # fmt: skip
        print(f"\nvirtual rig: {time.perf_counter() - t1:.0f} s")
    print(f"load {os.getloadavg()[0]:.2f}; {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
