"""The tone curve on the command line: ``calibrate camera`` measures and stores it, ``track``
undoes it, warns when the frames do not fit it and counts its refusals by reason."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
from test_calibrate_cli import D, softwrist  # the board drawing and the in-process CLI

from softwrist.cli.track import refusal_kind
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.render import RenderSettings, render_frame


def test_calibrate_camera_measures_and_stores_the_curve(tmp_path: Path) -> None:
    views = tmp_path / "views"
    views.mkdir()
    rng = np.random.default_rng(31)
    for k, pose in enumerate(D.board_poses(D.CHESS, rng, 6)):
        cv2.imwrite(str(views / f"v{k}.png"), D.board_view(D.CHESS, pose, rng, "srgb", 0.6))
    out = tmp_path / "cam.yaml"
    code, text, err = softwrist("calibrate", "camera", "--images", str(views), "--board", "9x6",
                                "--square", "0.02", "--out", str(out))  # fmt: skip
    assert code == 0, err
    assert "tone curve srgb (stored" in text
    assert load_calibration(out).tone == "srgb"


def test_track_warns_of_frames_off_its_curve_and_counts_refusals(tmp_path: Path) -> None:
    """Linear frames tracked as sRGB (the packaged camera file stores no curve): refused, the
    summary says why, and one warning names the curve; with --tone linear every frame is
    valid and nothing is warned of."""
    calib = load_calibration(default_camera_path())
    base = load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    frames = tmp_path / "frames"
    frames.mkdir()
    rng = np.random.default_rng(32)
    st = RenderSettings(blur_sigma_px=0.7, noise_std=2.0, tone="linear")
    for k in range(14):
        a, g = rng.uniform(0.0, 0.6), rng.uniform(-3.0, 3.0)
        img = render_frame(a, g, calib, base, marker, 0.075, st, rng)
        cv2.imwrite(str(frames / f"f{k:03d}.png"), img)
    code, _, err = softwrist("track", "--source", str(frames), "--out", str(tmp_path / "a.csv"))
    assert code == 0, err
    assert "softwrist track: warning: the frames do not fit the tone curve 'srgb'" in err
    assert err.count("warning:") == 1 and "Traceback" not in err
    refused = next(line for line in err.splitlines() if "refused:" in line)
    counts = [
        int(part.split()[0]) for part in refused.split("refused: ")[1].split(" (")[0].split(", ")
    ]
    valid = int(err.split(" valid")[0].split()[-1])
    assert sum(counts) + valid == 14 and valid < 14 and "(tone curve srgb)" in refused
    code, _, err = softwrist("track", "--source", str(frames), "--out", str(tmp_path / "b.csv"),
                             "--tone", "linear")  # fmt: skip
    assert (
        code == 0 and "14 frames, 14 valid" in err and "warning" not in err and "refused" not in err
    )


def test_refusal_kinds_drop_the_numbers() -> None:
    assert refusal_kind("alpha std 3.10e-03 rad > 2.00e-03 rad") == "alpha std"
    assert refusal_kind("corner residuals chi2/dof 412.3 > 100.0") == "corner residuals chi2/dof"
    assert refusal_kind("reprojection error 1.52 px > 1.00 px") == "reprojection error"
    assert refusal_kind("not detected") == "not detected"
