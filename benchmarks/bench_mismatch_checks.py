"""What the two mismatch checks read on data that fit their settings, and on data that do not.

Run:  .venv/bin/python benchmarks/bench_mismatch_checks.py [--duration 10] [--frames 15]

* ``observer``: :class:`~softwrist.control.frame_check.FrameCheck` of the robust design
  (``make_controller("robust", ...)``) over each block of 30 frames: the innovations' variance
  as a multiple of the assumed one (it warns above 25) and the frame interval times the design's
  rate (it warns outside 1/1.5 .. 1.5). Rig preset runs of ``--duration`` s (the 35 degree
  ulnar move on the model's wrist, on kb x 0.7 and x 1.4, with the hand on springs x 1.3, the
  30 degree circle), the ideal preset's exact frames, and the default design built without a
  rig on the plant stepped by hand with 1 mrad frames every period, every 33 periods, and
  designed for an exact sensor (``ideal_preset``, the design built without a rig before) fed
  1 mrad frames every period and every 33 (the 30 Hz of a camera).
* ``tone``: :class:`~softwrist.hardware.tone_check.ToneCheck` of the tracker: the mean offset
  [px] of the marker's inner ring edges from the outer edges' homography over ``--frames``
  rendered frames (blur 0.7 px, noise 2 levels, 0-0.6 rad at random azimuths), for each curve
  the frames are encoded with and the tracker undoes (it warns above 0.15 px and 4 standard
  errors), with the frames the tracker accepts.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from functools import partial

import numpy as np

from softwrist.control.command import Frame, PathLike
from softwrist.control.paths import CirclePath, LinePath
from softwrist.control.robust import RobustController
from softwrist.errors import MismatchWarning
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.render import RenderSettings, render_frame
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.plant import CCPlant, Drive
from softwrist.simulation.rig import RigSettings, ideal_preset, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import paper_scenario


def _by_hand(ctrl: RobustController, every: int, duration: float) -> float:
    """``ctrl`` on the nominal wrist stepped by hand with 1 mrad frames every ``every``
    periods; RMSE [rad]."""
    path = LinePath(paper_scenario("ulnar").reference)
    plant, rng = CCPlant(WristParams()), np.random.default_rng(0)
    ctrl.reset(path)
    sq, n = 0.0, round(duration / ctrl.Ts)
    for k in range(n):
        t = k * ctrl.Ts
        frame = Frame(t, plant.state()[:2] + rng.normal(0.0, 1e-3, 2)) if k % every == 0 else None
        plant.step(t, ctrl.Ts, Drive(tensions=list(ctrl.update(t, frame).tensions)))
        sq += float(np.sum((plant.state()[:2] - path(t + ctrl.Ts)[0][0]) ** 2))
    return math.sqrt(sq / n)


def _row(label: str, ctrl: RobustController, run: Callable[[], float]) -> None:
    """One run of ``ctrl`` (``run`` returns its RMSE) and its blocks' statistics."""
    with warnings.catch_warnings(record=True) as caught, np.errstate(all="ignore"):
        warnings.simplefilter("always")
        rmse = run()
    blocks = ctrl.observer.frame_check.history
    v = np.array(blocks) if blocks else np.full((1, 2), np.nan)
    kinds = sorted({"rate" if "arrive" in str(w.message) else "noise" for w in caught
                    if issubclass(w.category, MismatchWarning)})  # fmt: skip
    print(f"| {label} | {len(blocks)} | {np.nanmedian(v[:, 0]):.3g} / {np.nanmax(v[:, 0]):.3g} "
          f"| {np.nanmin(v[:, 1]):.3g} / {np.nanmax(v[:, 1]):.3g} | {', '.join(kinds) or '-'} "
          f"| {rmse:.2e} |", flush=True)  # fmt: skip


def _robust(model: WristParams, rig: RigSettings | None) -> RobustController:
    ctrl = make_controller("robust", model, 0.0, rig)
    assert isinstance(ctrl, RobustController)
    return ctrl


def observer_table(duration: float) -> None:
    model, hand = WristParams(), WristParams(payload=PayloadParams())
    line = LinePath(paper_scenario("ulnar").reference)
    soft, stiff = replace(model, stiffness=0.35), replace(model, stiffness=0.7)
    hand_stiff = replace(hand, stiffness=hand.stiffness * 1.3)
    sims: list[tuple[str, WristParams, WristParams, RigSettings, PathLike]] = [
        ("rig, nominal", model, model, rig_preset(), line),
        ("rig, kb x 0.7", model, soft, rig_preset(), line),
        ("rig, kb x 1.4", model, stiff, rig_preset(), line),
        ("rig, hand, springs x 1.3", hand, hand_stiff, rig_preset(), line),
        ("rig, circle", model, model, rig_preset(), CirclePath()),
        ("ideal, kb x 0.7", model, soft, ideal_preset(), line),
    ]
    print("\nobserver: FrameCheck per block of 30 frames\n")
    print("| run | blocks | variance ratio median / max | interval ratio min / max | "
          "warnings | RMSE [rad] |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for label, m, plant, rig, path in sims:
        ctrl = _robust(m, rig)

        def sim(c: RobustController = ctrl, p: WristParams = plant, r: RigSettings = rig,
                q: PathLike = path) -> float:  # fmt: skip
            res = simulate_rig(p, c, q, r, duration)
            return float(np.sqrt(np.mean(res.error**2)))

        _row(label, ctrl, sim)
    hand_runs: list[tuple[str, RigSettings | None, int]] = [
        ("no rig, 1 mrad every period", None, 1),
        ("no rig, 1 mrad every 33 periods", None, 33),
        ("ideal_preset, 1 mrad every period", ideal_preset(), 1),
        ("ideal_preset, 1 mrad every 33 periods", ideal_preset(), 33),
    ]
    for label, rig_or_none, every in hand_runs:
        ctrl = _robust(model, rig_or_none)
        _row(label, ctrl, partial(_by_hand, ctrl, every, min(duration, 3.0)))


def tone_table(frames: int) -> None:
    calib = load_calibration(default_camera_path())
    base, marker = load_transform(default_base_path()), load_marker_config(default_marker_path())
    print(f"\ntone: ToneCheck over {frames} rendered frames\n")
    print("| frames' curve | tracker's curve | frames with ring edges | mean offset [px] | "
          "valid | warned |")  # fmt: skip
    print("|---|---|---|---|---|---|")
    for frames_tone in ("linear", "srgb", "1.8"):
        for given in ("linear", "srgb", "1.8"):
            rng = np.random.default_rng(1)
            tracker = ArcTracker(calib, base, marker, TrackerConfig(length=0.075, tone=given))
            st = RenderSettings(blur_sigma_px=0.7, noise_std=2.0, tone=frames_tone)
            valid = 0
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                for k in range(frames):
                    a, g = rng.uniform(0.0, 0.6), rng.uniform(-3.0, 3.0)
                    img = render_frame(a, g, calib, base, marker, 0.075, st, rng)
                    valid += tracker.update(img, k / 30.0).valid
            tc = tracker.tone_check
            print(
                f"| {frames_tone} | {given} | {tc.frames} | {tc.mean_px:+.3f} | "
                f"{valid}/{frames} | {'yes' if tc.warned else 'no'} |",
                flush=True,
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=10.0, help="rig runs [s]")
    ap.add_argument("--frames", type=int, default=15, help="rendered frames per tone pair")
    args = ap.parse_args()
    load = os.getloadavg()[0]
    print(f"bench_mismatch_checks: {platform.node()} ({os.cpu_count()} CPUs), load {load:.1f}, "
          f"{time.strftime('%Y-%m-%d')}")  # fmt: skip
    observer_table(args.duration)
    tone_table(args.frames)


if __name__ == "__main__":
    main()
