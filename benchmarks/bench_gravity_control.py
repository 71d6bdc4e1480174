"""Control under gravity on a moving forearm: the default design against the feed-forward,
the two modes and the holdable clamp (docs/gravity-control.md).

Every run is the constant-curvature plant on a moving base (docs/model.md Section 12) with the
hand and, where said, a held object, on the rig preset (steppers, series-elastic tendons, the
30 Hz camera with 33 ms latency as feedback), the gravity read from the socket IMU (the
ICM-42688-P error model, seeded) and the held mass known (with the feed-forward, the design's
model holds it: its inertia in M, its weight in the feed-forward). The estimator is not in the
loop.

* hold: the wrist held at 20 deg of flexion relative to the forearm, 0.2 kg held (holdable to
  more than 50 deg over the sweep), the forearm sweeping +-60 deg at 0.5 Hz (and with walking
  on top): the bend's RMS error from 2 s on (the 1 s move and its transient before) [rad];
* level: the straight hand kept level in the world while the forearm sweeps +-30 deg at 0.5 Hz:
  the hand's tilt error (the angle between gravity in the hand frame and its starting
  direction) RMS over the times the level bend is holdable [deg], and how often it is not;
* clamp: 35 deg ulnar with the forearm horizontal (holdable to about 29.5 deg): where the
  wrist ends, the largest tension and how long a tendon sits at its 30 N limit.

Run: ``.venv/bin/python benchmarks/bench_gravity_control.py [--write-figures] [--duration S]``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

from softwrist.control.gravity_control import GravityControl
from softwrist.control.hand_level import hand_tilt, level_bend
from softwrist.control.holdable_clamp import HoldableClamp
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController
from softwrist.model.forearm import GRAVITY_WORLD, ForearmMotion, forearm_motion
from softwrist.model.kinematics import rotation_from_curvature
from softwrist.model.params import PayloadParams, WristParams, with_held_object
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.gravity_source import socket_gravity
from softwrist.simulation.plant import CCPlant
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig

HAND = WristParams(payload=PayloadParams())
DEG = math.pi / 180
MOVE = 1.0  # [s] the reference's move
SETTLE = 2.0  # [s] errors are measured from here on (the move and its transient before)
LIMIT_BAND = 0.05  # [N] a tension this close to the limit is at it
COLUMNS = ["case", "design", "held [kg]", "forearm", "RMS error", "final error", "F max [N]",
           "at limit [s]", "clamped [s]"]  # fmt: skip


def run(
    motion: ForearmMotion, mass: float, alpha: float, gamma: float, *, ff: bool, mode: str,
    clamp: bool, duration: float,
) -> tuple[SimResult, GravityControl]:  # fmt: skip
    """One run of the default design (``ff``: with the feed-forward, the held object in its
    model: its inertia in M and its gravity in the feed-forward) on the CC plant."""
    rig = rig_preset(0)
    plant = CCPlant(with_held_object(HAND, mass), motion)
    model = with_held_object(HAND, mass) if ff and mass > 0 else HAND
    ctrl = RobustController(model, replace(robust_settings(rig), gravity_feedforward=ff))
    gc = GravityControl(ctrl, socket_gravity(HAND, motion), mode,
                        HoldableClamp() if clamp else None,
                        held_mass=0.0 if model is not HAND else mass)  # fmt: skip
    path = LinePath(Reference(target=alpha, duration=MOVE), gamma)
    return simulate_rig(plant, gc, path, rig, duration), gc


def tension_stats(r: SimResult) -> tuple[float, float]:
    """The largest tendon tension [N] and the time a tendon is at the limit [s]."""
    top = np.max(r.tensions, axis=1)
    dt = float(r.t[1] - r.t[0])
    return float(top.max()), float(np.count_nonzero(top >= 30.0 - LIMIT_BAND) * dt)


def tilt_error(r: SimResult, motion: ForearmMotion) -> np.ndarray:
    """The hand's tilt error [rad] per sample: gravity's direction in the hand frame against
    its direction at t = 0 (the straight hand on the forearm's starting orientation)."""
    g = np.asarray(GRAVITY_WORLD)
    start = hand_tilt(np.zeros(2), motion.at(0.0).R.T @ g)
    out = np.empty(r.t.size)
    for i, (t, ux, uy) in enumerate(zip(r.t, r.ux, r.uy, strict=True)):
        rot = rotation_from_curvature(float(ux), float(uy))
        tilt = rot.T @ (motion.at(float(t)).R.T @ g) / np.linalg.norm(g)
        out[i] = math.acos(min(max(float(tilt @ start), -1.0), 1.0))
    return out


def hold_rows(duration: float) -> tuple[list[list[str]], dict[str, str]]:
    """Holding 20 deg of flexion relative to the forearm, 0.2 kg, the pitch sweeps."""
    rows, values = [], {}
    target = 20 * DEG * np.array([0.0, 1.0])
    for name in ("pitch", "pitch-walking"):
        for ff in (False, True):
            motion = forearm_motion(name)
            r, gc = run(motion, 0.2, 20 * DEG, 90 * DEG, ff=ff, mode="relative", clamp=ff,
                        duration=duration)  # fmt: skip
            after = r.t >= SETTLE
            e = np.hypot(r.ux - target[0], r.uy - target[1])
            rms = float(np.sqrt(np.mean(e[after] ** 2))) if r.diverged_at is None else math.inf
            fmax, at_limit = tension_stats(r)
            design = "feed-forward" if ff else "default"
            rows.append(["hold", design, "0.2", name, f"{rms:.2e} rad", f"{e[-1]:.2e} rad",
                         f"{fmax:.1f}", f"{at_limit:.2f}", f"{gc.report().clamped_time:.2f}"])  # fmt: skip
            values[f"hold_{name}_{'ff' if ff else 'default'}"] = f"{rms:.1e}"
    return rows, values


def level_holdable(motion: ForearmMotion, mass: float, margin: float, duration: float) -> float:
    """The share of the time from SETTLE on [1] the straight hand's exact level bend (at the
    true effective gravity, every 10 ms) is holdable with the tendons ``margin`` [N] below
    their limit: whether the clamp's clamping is the target's or the margin's."""
    wrist = with_held_object(HAND, mass) if mass > 0 else HAND
    g0 = motion.at(0.0).effective_gravity(GRAVITY_WORLD)
    tilt = hand_tilt(np.zeros(2), g0)
    clamp = HoldableClamp(margin=margin)
    held = []
    for t in np.arange(SETTLE, duration, 0.01):
        g = motion.at(float(t)).effective_gravity(GRAVITY_WORLD)
        clamp.clamp(replace(wrist, gravity=tuple(g), gravity_on=True), level_bend(tilt, g)[None])
        held.append(not clamp.clamped)
    return float(np.mean(held))


def level_rows(duration: float) -> tuple[list[list[str]], dict[str, str]]:
    """The straight hand kept level, the forearm sweeping +-30 deg at 0.5 Hz."""
    rows, values = [], {}
    motion = forearm_motion("pitch-30")
    for mass in (0.0, 0.2):
        for ff in (False, True):
            r, gc = run(motion, mass, 0.0, 0.0, ff=ff, mode="hand-level", clamp=True,
                        duration=duration)  # fmt: skip
            rep = gc.report()
            clamped = np.interp(r.t, rep.t, rep.clamped.astype(float)) > 0.0
            err = tilt_error(r, motion)
            after = r.t >= SETTLE
            ok = after & ~clamped
            rms = float(np.sqrt(np.mean(err[ok] ** 2))) / DEG if ok.any() else math.nan
            fmax, at_limit = tension_stats(r)
            design = "feed-forward" if ff else "default"
            rows.append(["level", design, f"{mass:g}", "pitch-30", f"{rms:.2f} deg",
                         f"{err[-1] / DEG:.2f} deg", f"{fmax:.1f}", f"{at_limit:.2f}",
                         f"{rep.clamped_time:.2f}"])  # fmt: skip
            key = f"level_{round(mass * 1000)}g"
            values[f"{key}_{'ff' if ff else 'default'}"] = f"{rms:.2f}"
            if ff:
                values[f"{key}_holdable"] = f"{100 * np.mean(~clamped[after]):.0f} %"
        for margin in (0.0, 1.0):
            share = level_holdable(motion, mass, margin, duration)
            values[f"level_{round(mass * 1000)}g_unholdable_margin{margin:g}"] = (
                f"{100 * (1 - share):.0f} %"
            )
    return rows, values


def clamp_rows(duration: float) -> tuple[list[list[str]], dict[str, str]]:
    """35 deg ulnar, the forearm horizontal: chased (no clamp) or clamped."""
    rows, values = [], {}
    motion = forearm_motion("horizontal")
    for ff, clamp in ((False, False), (True, False), (True, True)):
        r, gc = run(motion, 0.0, 35 * DEG, 0.0, ff=ff, mode="relative", clamp=clamp,
                    duration=duration)  # fmt: skip
        fmax, at_limit = tension_stats(r)
        end = math.hypot(float(r.ux[-1]), float(r.uy[-1])) / DEG
        design = ("feed-forward" if ff else "default") + (" + clamp" if clamp else "")
        rep = gc.report()
        rows.append(["35 deg ulnar", design, "0", "horizontal", "-", f"ends at {end:.1f} deg",
                     f"{fmax:.1f}", f"{at_limit:.2f}", f"{rep.clamped_time:.2f}"])  # fmt: skip
        key = "clamp" if clamp else ("ff" if ff else "default")
        values[f"ulnar_{key}_end_deg"] = f"{end:.1f}"
        values[f"ulnar_{key}_limit_s"] = f"{at_limit:.1f}"
        if clamp:
            values["ulnar_clamp_deg"] = f"{float(rep.u_ref[-1, 0]) / DEG:.1f}"
    return rows, values


def _part(
    part: Callable[[float], tuple[list[list[str]], dict[str, str]]], duration: float
) -> tuple[list[list[str]], dict[str, str]]:
    return part(duration)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="length of each run [s]")
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/gravity-control.json (the numbers the docs quote)")  # fmt: skip
    args = ap.parse_args()
    from figures import load, print_table, write_figure

    start = load()
    rows, values = [], {}
    parts = (hold_rows, level_rows, clamp_rows)
    with ProcessPoolExecutor(len(parts)) as pool:  # the three parts side by side
        for r, v in pool.map(_part, parts, [args.duration] * len(parts)):
            rows += r
            values |= v
            print_table(COLUMNS, r)
            print()
    if args.write_figures:
        note = ("CC plant on a moving base, the 0.4 kg hand, rig preset (camera feedback), "
                "gravity from the seeded socket IMU, the held mass known; "
                f"{args.duration:g} s runs, errors from {SETTLE:g} s on")  # fmt: skip
        path = write_figure("gravity-control",
                            f"benchmarks/bench_gravity_control.py --write-figures "
                            f"--duration {args.duration:g}",
                            values=values, columns=COLUMNS, rows=rows, note=note,
                            load_at_start=start)  # fmt: skip
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
