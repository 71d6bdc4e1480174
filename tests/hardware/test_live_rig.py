"""``softwrist run`` on the hardware path: a recorded camera and the device on a pseudo-terminal.

The frames are rendered from a wrist that follows the commanded move exactly, written to a
directory and replayed at 30 fps by the camera thread; the device is the emulator on a pty,
opened by the same ``SerialLink`` as a real board. This is the path a user points at the bench.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from softwrist.cli.main import main
from softwrist.control.reference import Reference
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.clock import RealTimeClock
from softwrist.hardware.codec import StatusFlag
from softwrist.hardware.emulator import DeviceEmulator, EmulatorConfig
from softwrist.hardware.live import CameraThread
from softwrist.hardware.render import render_frame
from softwrist.hardware.video import ImageDirSource
from softwrist.io.rig_log import read_rig_log

REF = Reference(start=0.0, target=0.2, t0=0.3, duration=1.0)


def _frames(directory: Path, seconds: float, fps: float = 30.0) -> Path:
    calib, base = load_calibration(default_camera_path()), load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    rng = np.random.default_rng(4)
    directory.mkdir()
    for k in range(round(seconds * fps)):
        alpha = float(REF(k / fps)[0])
        image = render_frame(alpha, 0.0, calib, base, marker, rng=rng)
        cv2.imwrite(str(directory / f"{k:04d}.png"), image)
    return directory


def test_recorded_frames_are_replayed_at_their_rate(tmp_path: Path) -> None:
    frames = _frames(tmp_path / "frames", 0.5)
    cam = CameraThread(ImageDirSource(frames, fps=30.0), RealTimeClock())
    try:
        time.sleep(0.3)
        assert cam.latest() is None  # nothing is played before the loop asks
        got: list[float] = []
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.8:
            if cam.latest() is not None:
                got.append(time.monotonic() - t0)
            time.sleep(0.002)
    finally:
        cam.close()
    assert 12 <= len(got) <= 15  # 15 frames at 30 fps, none dropped at this polling rate
    assert got[-1] == pytest.approx(14 / 30, abs=0.1)


def test_run_on_the_hardware_path_with_a_pty_device(tmp_path: Path) -> None:
    frames = _frames(tmp_path / "frames", 2.5)
    emulator = DeviceEmulator(
        EmulatorConfig(boot_delay_s=0.05, watchdog_s=2.0), np.random.default_rng(0)
    ).start()
    log = tmp_path / "run.csv"
    try:
        status = main(["run", "--port", emulator.port, "--camera", str(frames),
                       "--target", f"{REF.target}rad", "--start", "0.3",
                       "--move-time", "1.0", "--duration", "2.0", "--reply-timeout", "0.5",
                       "--log", str(log)])  # fmt: skip
        board = emulator.status()
    finally:
        emulator.stop()
    assert status == 0
    r = read_rig_log(log)
    # no truth on hardware: the log's alpha is the loop's estimate
    meas = r.alpha_meas[np.isfinite(r.alpha_meas)]
    assert 50 <= meas.size <= 66  # 2 s of the 30 fps replay, one measurement per frame
    assert abs(meas[-1] - REF.target) < 5e-3  # the tracker read the replayed wrist
    assert abs(r.alpha_est[-1] - REF.target) < 0.02 and abs(r.alpha[-1] - REF.target) < 0.02
    assert not board.flags & StatusFlag.ENABLED  # disabled at the end
    assert max(abs(p) for p in board.positions) > 100  # the motors were driven
