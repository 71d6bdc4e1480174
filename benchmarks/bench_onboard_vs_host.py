"""On-board control against the host-side controller on the virtual rig, in simulated time.

The board's side (:class:`~softwrist.hardware.emulated_controller.OnboardState`: the exported
library in single precision at 1 kHz, the travel at the reference pose, targets rounded to
microsteps) closes the loop on the simulated wrist (:class:`~softwrist.hardware.virtual.VirtualPlant`)
with the rendered 30 Hz camera and the tracker, each frame stamped at its exposure and handed to
the board 5 ms later; the host-side runs are ``softwrist run --virtual --fast --design paper`` at
100 Hz and at 1 kHz (``RigLoop``, the Python design). Both see the same wrist, camera and move.
Simulated time, so the figures do not depend on the machine's load (the pty runs in real time and
do: see ``tests/hardware/test_onboard_loop.py``).

    .venv/bin/python benchmarks/bench_onboard_vs_host.py
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from softwrist.control.reference import Reference
from softwrist.hardware import codec
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.emulated_controller import OnboardState, board_controller
from softwrist.hardware.onboard import microradians, microseconds
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant, VirtualRig
from softwrist.io.config import load_wrist
from softwrist.io.logs import read_columns
from softwrist.model.actuation import StepperConfig, TendonSpringConfig

TARGET, T0, MOVE, DURATION = math.radians(30.0), 0.5, 1.3, 4.0


def onboard_run() -> tuple[np.ndarray, np.ndarray]:
    """True alpha [rad] every 10 ms of the on-board closed loop in simulated time."""
    model = load_wrist()
    calib, base = load_calibration(default_camera_path()), load_transform(default_base_path())
    cam = VirtualCamera(calib, base, load_marker_config(default_marker_path()))
    tracker = ArcTracker(calib, base, cam.marker, TrackerConfig(length=model.length))
    plant = VirtualPlant(model, StepperConfig(), TendonSpringConfig())
    rig = VirtualRig(plant, cam, np.random.default_rng(0))  # its camera and plant only
    state = OnboardState(board_controller(model, 0.0), 0, 0.0, StepperConfig())
    state.max_lag = math.inf
    goal = microradians((TARGET, 0.0))
    state.receive(codec.PathSegment(1, microseconds(T0), round(MOVE * 1e6), (0, 0), goal))
    plant.command(None, True)
    pending: list[tuple[float, codec.CameraFrame]] = []
    ts, alpha = [], []
    for k in range(round(DURATION * 1000)):
        t = k * 1e-3
        plant.advance_to(t)
        if k % 10 == 0:
            frame = rig.frame(t)
            if frame is not None:
                res = tracker.update(frame[1], frame[0])
                if res.valid:
                    u = res.alpha * np.array([math.cos(res.gamma), math.sin(res.gamma)])
                    msg = codec.CameraFrame(k, microseconds(frame[0]), microradians(u))
                    pending.append((t + 0.005, msg))
            ts.append(t)
            alpha.append(plant.alpha * math.copysign(1.0, plant.x[0]))
        while pending and pending[0][0] <= t + 1e-12:
            state.receive(pending.pop(0)[1])
        for targets in state.run_until(t, lambda _: None):
            plant.command(targets, True)
    return np.array(ts), np.array(alpha)


def host_run(rate: float, out: Path) -> tuple[np.ndarray, np.ndarray]:
    softwrist = Path(sys.executable).with_name("softwrist")
    log = out / f"host-{rate:g}.csv"
    subprocess.run([str(softwrist), "run", "--virtual", "--fast", "--design", "paper",
                    "--rate", f"{rate:g}", "--duration", f"{DURATION:g}", "--target", "30deg",
                    "--start", f"{T0:g}", "--move-time", f"{MOVE:g}", "--log", str(log)],
                   check=True, capture_output=True)  # fmt: skip
    c = read_columns(log)
    keep = np.isfinite(c["alpha"]) & (c["flags"] < 16)  # not the safe stop's rows
    return c["t"][keep], c["alpha"][keep]


def main() -> None:
    t_ob, a_ob = onboard_run()
    ref = Reference(start=0.0, target=TARGET, t0=T0, duration=MOVE)
    # measured: on-board 0.0124 / 0.0022; host 100 Hz 0.0115 / 0.0023, 0.0114 apart; host
    # 1 kHz 0.0092 / 0.0030, 0.0138 apart (the host-side design filters the frames with the
    # loop's Kalman filter, the exported library differences them)
    print("run                          RMSE to ref   final error   max |alpha - on-board|")
    with tempfile.TemporaryDirectory() as tmp:
        rows = [("on-board (board side, 1 kHz)", t_ob, a_ob)]
        rows += [(f"host-side paper, {r:g} Hz", *host_run(r, Path(tmp))) for r in (100.0, 1000.0)]
    for name, t, a in rows:
        rmse = float(np.sqrt(np.mean((a - ref(t)[0]) ** 2)))
        final = float(abs(a[-1] - TARGET))
        diff = float(np.max(np.abs(a - np.interp(t, t_ob, a_ob))))
        print(f"{name:28s} {rmse:11.4f}   {final:11.4f}   {diff:11.4f}  [rad]")


if __name__ == "__main__":
    main()
