"""The default design on the MuJoCo twin over the imperfections it must survive.

Run:  .venv/bin/python benchmarks/bench_twin_grid.py [--workers 2] [--quick] [--kinds circle,push]
      [--scales 1] [--frictions 0.2] [--set friction=0.1 ...] [--length-map]

The rig (steppers on series-elastic tendons, the 30 Hz camera with latency, noise and dropped
frames), the default design, the twin with the paper-rig imperfections
(:func:`~softwrist.simulation.mjcf.twin_paper_rig`) and, over the grid, the twin's springs
0.7 / 1.0 / 1.3 times the model's, tendon friction mu 0 / 0.1 / 0.2 and spring-to-spring spread
0 / +-20 %, hand off and on. Per grid point: the 35 deg ulnar move (RMSE, final error, settling),
with the hand the 2 N push at t = 2 s (recovery), and with the hand and the +-20 % spread a
30 deg circle at 0.5 Hz (tip direction RMSE); then undamped (zeta = 0) with the hand, a 30 s
hold at 35 deg for three camera-noise seeds (the amplitude of alpha over the first and the last
5 s: a growing oscillation grows). Prints one table and the pass counts against the targets.
``--set NAME=VALUE`` changes a :class:`~softwrist.control.robust.RobustSettings` field of the
design (``--set friction=0`` is the design without its friction compensation, ``--set
friction_lead=0`` the compensation switched at the plan's own reversals), ``--length-map``
gives the controller's wrist the twin's tendon length map as ``softwrist identify
--fit-length-map`` reads it (the slack and the chords of the chain), and ``--kinds``,
``--scales``, ``--frictions`` run a part of the grid. ``--identified`` gives the controller's
wrist the tendon friction ``softwrist identify --fit-friction`` reads of the twin at that mu
(``tendons.friction``, which the design compensates by default).
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import fields, replace
from functools import partial
from typing import Any

import numpy as np

from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController, RobustSettings
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.mjcf import twin_paper_rig
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.study import Case, circle_direction_rmse, run_case, with_payload

TARGETS = {"rmse": 6e-3, "final": 2e-3, "settle": 1.5, "recover": 1.0, "circle_deg": 1.0}
SCALES, FRICTIONS, SPREADS = (0.7, 1.0, 1.3), (0.0, 0.1, 0.2), (0.0, 0.2)


#: The twin's taut travel as identify reads it (tests/io/test_identify_length_map.py): moment
#: arm as the CC map, the chords l / (8 N^2) a rad^2 in both hinge planes, the twin's slack.
TWIN_LENGTH_MAP = (1.0, 0.075 / (8 * 5**2), 0.075 / (8 * 5**2), 0.0, 2e-4)
#: The friction ``softwrist identify --fit-friction`` reads from logs of the twin with mu 0,
#: 0.1, 0.2 (tests/simulation/test_twin_identify.py; docs/twin.md): 0 (a fit of -4.6e-4),
#: 0.073, 0.149.
IDENTIFIED_FRICTION = {0.0: 0.0, 0.1: 0.073, 0.2: 0.149}


def _robust(overrides: dict[str, Any], model: WristParams, gamma: float,
            rig: RigSettings) -> RobustController:  # fmt: skip
    """The default design (the registry's settings for the rig) with ``overrides``."""
    del gamma
    return RobustController(model, replace(robust_settings(rig), **overrides))


def _case(kind: str, scale: float, mu: float, spread: float, hand: bool, seed: int = 0,
          duration: float = 5.0, damping: float | None = 0.1, length_map: bool = False,
          identified: bool = False) -> Case:  # fmt: skip
    cs = load_controller(None)
    ref = Reference(kind=cs.reference.kind, target=cs.reference.target,  # type: ignore[arg-type]
                    duration=cs.reference.move_time)  # fmt: skip
    wrist = with_payload(load_wrist(None), hand)
    if length_map:
        rows = (TWIN_LENGTH_MAP,) * wrist.tendons.count
        wrist = replace(wrist, tendons=replace(wrist.tendons, length_map=rows))
    if identified:
        wrist = replace(wrist, tendons=replace(wrist.tendons, friction=IDENTIFIED_FRICTION[mu]))
    twin = replace(twin_paper_rig(), stiffness_scale=scale, friction=mu, stiffness_spread=spread,
                   damping_ratio=damping, seed=seed)  # fmt: skip
    name = f"{kind} k{scale:g} mu{mu:g} s{spread:g} {'hand' if hand else 'bare'} seed{seed}"
    return Case(name, "ulnar", wrist, wrist, cs.controller, ref, duration,
                disturbance=kind == "push", preset="rig", circle=kind == "circle", seed=seed,
                twin=twin)  # fmt: skip


def _run(case: Case, overrides: dict[str, Any]) -> tuple[str, dict[str, float | None], float]:
    t0 = time.process_time()
    result, m = run_case(case, make=partial(_robust, overrides))
    out: dict[str, float | None] = {
        "rmse": m.rmse_rad, "final": m.steady_state_error_rad, "settle": m.settling_time_s,
        "recover": m.recovery_time_s, "diverged": float(m.diverged),
    }  # fmt: skip
    if case.circle:
        out["circle_deg"] = circle_direction_rmse(result, case)
    if case.name.startswith("hold"):
        a = result.alpha
        first, last = a[(result.t >= 3.0) & (result.t < 8.0)], a[result.t >= result.t[-1] - 5.0]
        out["amp_first"], out["amp_last"] = float(np.ptp(first)), float(np.ptp(last))
    return case.name, out, time.process_time() - t0


def cases(
    quick: bool,
    kinds: tuple[str, ...] = ("move", "push", "circle", "hold"),
    scales: tuple[float, ...] = SCALES,
    frictions: tuple[float, ...] = FRICTIONS,
    length_map: bool = False,
    identified: bool = False,
) -> list[Case]:
    """The grid's runs (``quick``: one point of it), of the ``kinds`` asked for."""
    spreads = SPREADS
    if quick:
        scales, frictions, spreads = (1.0,), (0.1,), (0.2,)
    lm = {"length_map": length_map, "identified": identified}
    out = []
    for k in scales:
        for mu in frictions:
            for s in spreads:
                if "move" in kinds:
                    out += [_case("move", k, mu, s, hand, **lm) for hand in (False, True)]
                if "push" in kinds:
                    out.append(_case("push", k, mu, s, True, duration=4.0, **lm))
            if "circle" in kinds:
                out.append(_case("circle", k, mu, spreads[-1], True, duration=6.0, **lm))
    if "hold" in kinds:
        for seed in (0, 1, 2) if not quick else (0,):
            out.append(_case("hold", 1.0, 0.1, 0.2, True, seed, 30.0, damping=0.0, **lm))
    return out


def _overrides(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` items as RobustSettings fields (numbers; true / false)."""
    names = {f.name for f in fields(RobustSettings)}
    out: dict[str, Any] = {}
    for item in items:
        name, _, value = item.partition("=")
        if name not in names or not value:
            raise SystemExit(f"--set {item!r}: not NAME=VALUE of a RobustSettings field")
        out[name] = {"true": True, "false": False}.get(value.lower()) if value.lower() in (
            "true", "false") else float(value)  # fmt: skip
    return out


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(x) for x in text.split(","))


def _f(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="one grid point (a smoke run)")
    ap.add_argument("--kinds", default="move,push,circle,hold", help="runs of these kinds")
    ap.add_argument("--scales", type=_floats, default=SCALES, help="springs x, e.g. 0.7,1")
    ap.add_argument("--frictions", type=_floats, default=FRICTIONS, help="twin mu, e.g. 0,0.2")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a RobustSettings field of the design")  # fmt: skip
    ap.add_argument("--length-map", action="store_true", help="the twin's length map")
    ap.add_argument("--identified", action="store_true",
                    help="the controller's wrist with the friction identify reads of the twin")  # fmt: skip
    args = ap.parse_args()
    overrides = _overrides(args.set)
    print(f"bench_twin_grid: {platform.node()} ({os.cpu_count()} CPUs), Python "
          f"{platform.python_version()}, load {os.getloadavg()[0]:.2f}; design settings "
          f"{overrides or 'default'}{', length map' if args.length_map else ''}"
          f"{', identified friction' if args.identified else ''}")  # fmt: skip
    todo = cases(args.quick, tuple(args.kinds.split(",")), args.scales, args.frictions,
                 args.length_map, args.identified)  # fmt: skip
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(partial(_run, overrides=overrides), todo))
    print(f"{len(rows)} runs, wall {time.perf_counter() - t0:.0f} s, "
          f"CPU {sum(r[2] for r in rows):.0f} s")  # fmt: skip
    print(f"{'run':38s} {'RMSE rad':>9s} {'final rad':>9s} {'settle s':>8s} {'recover s':>9s} "
          f"{'circle deg':>10s} {'amp 3-8 s':>9s} {'amp end':>9s}")  # fmt: skip
    fails: dict[str, int] = {k: 0 for k in TARGETS}
    counts: dict[str, int] = {k: 0 for k in TARGETS}
    for name, m, _ in rows:
        print(f"{name:38s} {m['rmse']:9.2e} {m['final']:9.2e} {_f(m['settle'], '8.3f')} "
              f"{_f(m['recover'], '9.3f')} {_f(m.get('circle_deg'), '10.3f')} "
              f"{_f(m.get('amp_first'), '9.2e')} {_f(m.get('amp_last'), '9.2e')}"
              f"{'  DIVERGED' if m['diverged'] else ''}")  # fmt: skip
        kind = name.split()[0]
        checks = {"move": ("rmse", "final", "settle"), "push": ("recover",),
                  "circle": ("circle_deg",)}.get(kind, ())  # fmt: skip
        for key in checks:
            counts[key] += 1
            v = m.get(key)
            if v is None or v > TARGETS[key]:
                fails[key] += 1
    print("targets: " + ", ".join(
        f"{k} <= {TARGETS[k]:g}: {counts[k] - fails[k]}/{counts[k]} pass" for k in TARGETS))  # fmt: skip


if __name__ == "__main__":
    main()
