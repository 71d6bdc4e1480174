"""``softwrist run`` on the hardware path with the real sketch under simavr as the board.

The camera replays frames rendered from a wrist that follows the commanded move; the board is
the compiled firmware (Uno) on a pty, opened by the same ``SerialLink`` as a real board. The
loop's estimate follows the replayed wrist, the motors are driven and the safe stop disables
them at the end; no step pulse ever reaches a disabled driver.
"""

from __future__ import annotations

import csv
from pathlib import Path

import cv2
import numpy as np
from conftest import MakeBoard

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
from softwrist.hardware.render import render_frame
from softwrist.io.rig_log import read_rig_log

REF = Reference(start=0.0, target=0.2, t0=0.3, duration=1.0)


def _frames(directory: Path, seconds: float, fps: float = 30.0) -> Path:
    calib, base = load_calibration(default_camera_path()), load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    rng = np.random.default_rng(5)
    directory.mkdir()
    for k in range(round(seconds * fps)):
        image = render_frame(float(REF(k / fps)[0]), 0.0, calib, base, marker, rng=rng)
        cv2.imwrite(str(directory / f"{k:04d}.png"), image)
    return directory


def test_run_with_the_firmware_as_the_board(make_board: MakeBoard, tmp_path: Path) -> None:
    frames = _frames(tmp_path / "frames", 2.5)
    board = make_board("uno")
    log = tmp_path / "run.csv"
    status = main(["run", "--port", board.port, "--source", str(frames),
                   "--target", f"{REF.target}rad", "--start", "0.3",
                   "--move-time", "1.0", "--duration", "2.0", "--reply-timeout", "1.0",
                   "--rate", "50", "--log", str(log)])  # fmt: skip
    assert status == 0
    r = read_rig_log(log)
    assert abs(r.alpha_est[-1] - REF.target) < 0.02 and abs(r.alpha[-1] - REF.target) < 0.02
    with log.open() as fh:
        rows = list(csv.DictReader(fh))  # plain CSV: the header row first
    replied = [row for row in rows if row["rx_errors"] != "-1"]  # -1: a note row, no reply
    assert len(replied) > 0.9 * len(rows)
    assert all(row["rx_errors"] == "0" for row in replied)  # every frame crossed the UART intact
    logged = {tuple(int(float(row[f"motor_F{k}_pos"])) for k in (1, 2, 4, 5)) for row in replied}
    assert max(abs(p) for pos in logged for p in pos) > 100  # the motors were driven
    pulses = board.pulses()
    assert pulses and all(p.enabled for p in pulses)
    assert board.enable_levels()[-1][1] == 1  # the safe stop disabled the drivers
