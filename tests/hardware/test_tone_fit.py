"""The tone curve measured from calibration views drawn with a known curve, stored with the
intrinsics, used by the tracker; frames off the tracker's curve are warned of.

Board views: the drawing of ``tests/hardware/test_calibration.py`` (the board warped with the true
homography, 4x supersampled) with a tone curve: in linear light between reflectances 0.05 and
0.9, blurred, then encoded with the curve (:func:`~softwrist.hardware.camera_effects.encode_tone`),
given grey-level noise and rounded to 8 bits, as a camera does. Marker frames: the project's renderer
(:mod:`softwrist.hardware.render`) with its ``tone``.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import test_calibration as D  # the board drawing (this folder is on the test path)

from softwrist.errors import MismatchWarning
from softwrist.hardware.calibration import Board, calibrate_intrinsics, image_files
from softwrist.hardware.camera_effects import linearising_lut
from softwrist.hardware.camera_model import (
    CameraCalibration,
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
    save_calibration,
)
from softwrist.hardware.render import RenderSettings, render_frame
from softwrist.hardware.tracking import ArcTracker, TrackerConfig


def _calibrate(tmp: Path, board: Board, tone: str, blur: float, seed: int, n: int = 6):  # type: ignore[no-untyped-def]
    """``calibrate_intrinsics`` on n views of ``board`` through ``tone``."""
    rng = np.random.default_rng(seed)
    folder = tmp / f"{tone}-{blur}-{seed}"
    folder.mkdir()
    for k, pose in enumerate(D.board_poses(board, rng, n)):
        cv2.imwrite(str(folder / f"view{k:02d}.png"), D.board_view(board, pose, rng, tone, blur))
    return calibrate_intrinsics(image_files(folder), board)


@pytest.mark.parametrize(("tone", "blur"), [("linear", 0.0), ("linear", 1.0), ("srgb", 0.0),
                                            ("srgb", 0.6)])  # fmt: skip
def test_named_curves_are_recovered(tmp_path: Path, tone: str, blur: float) -> None:
    """Sharp (pixel area only) or blurred views: the curve they were encoded with, whose
    decoding centres the edges (0 within 0.01 px), while the other named curve moves them by
    more than 0.1 px."""
    res = _calibrate(tmp_path, D.CHESS, tone, blur, seed=11)
    fit = res.tone
    assert fit.determined and fit.tone == tone and res.calibration.tone == tone
    other = "srgb" if tone == "linear" else "linear"
    assert abs(fit.offsets_px[tone]) < 0.01 and abs(fit.offsets_px[other]) > 0.1
    assert fit.edges > 300


def test_a_power_law_is_measured_and_decodes_like_the_true_one(tmp_path: Path) -> None:
    """gamma 1.8 (neither named curve): the fitted gamma within 0.05, and its decoding table
    within 1 % of full scale of the true one at every code."""
    fit = _calibrate(tmp_path, D.CHESS, "1.8", 0.7, seed=12).tone
    assert fit.determined and fit.gamma == pytest.approx(1.8, abs=0.05)
    error = np.abs(linearising_lut(fit.tone) - linearising_lut("1.8")).max() / 255.0
    assert error < 0.01


def test_charuco_edges_with_room_beside_them_measure_the_curve(tmp_path: Path) -> None:
    """ChArUco 15 mm markers in 20 mm squares: 2.5 mm of white beside each edge. Only the edges
    with a 2 px band clear of the markers count (23 edges here; a band into the markers
    read gamma 1.8 as 3 to 4); they give gamma within 0.1 and a decoding within 1.5 %."""
    fit = _calibrate(tmp_path, D.CHARUCO, "1.8", 0.7, seed=12).tone
    assert fit.determined and fit.gamma == pytest.approx(1.8, abs=0.1)
    error = np.abs(linearising_lut(fit.tone) - linearising_lut("1.8")).max() / 255.0
    assert error < 0.015


def test_the_curve_is_stored_with_the_intrinsics_and_used_by_the_tracker(tmp_path: Path) -> None:
    calib = _calibrate(tmp_path, D.CHESS, "linear", 0.6, seed=13).calibration
    path = tmp_path / "cam.yaml"
    save_calibration(path, calib)
    back = load_calibration(path)
    assert back.tone == "linear"
    assert np.allclose(back.camera_matrix, calib.camera_matrix)
    marker, base = load_marker_config(default_marker_path()), load_transform(default_base_path())
    assert ArcTracker(back, base, marker).tone == "linear"
    assert ArcTracker(back, base, marker, TrackerConfig(tone="srgb")).tone == "srgb"
    assert ArcTracker(load_calibration(default_camera_path()), base, marker).tone == "srgb"


def _track(calib: CameraCalibration, frames_tone: str, config: TrackerConfig, n: int = 14) -> int:
    """Frames rendered through ``frames_tone`` (blur 0.7 px, noise 2) tracked; valid count."""
    rng = np.random.default_rng(21)
    marker, base = load_marker_config(default_marker_path()), load_transform(default_base_path())
    tracker = ArcTracker(calib, base, marker, config)
    st = RenderSettings(blur_sigma_px=0.7, noise_std=2.0, tone=frames_tone)
    valid = 0
    for k in range(n):
        a, g = rng.uniform(0.0, 0.6), rng.uniform(-3.0, 3.0)
        valid += tracker.update(
            render_frame(a, g, calib, base, marker, 0.075, st, rng), k / 30
        ).valid
    return valid


@pytest.mark.parametrize("frames_tone", ["linear", "srgb"])
def test_frames_off_the_trackers_curve_warn_once(frames_tone: str) -> None:
    """The right curve: no warning and every frame valid. The other named curve: one warning
    that names the curve and what to do."""
    calib = load_calibration(default_camera_path())
    cfg = TrackerConfig(length=0.075)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MismatchWarning)
        assert _track(calib, frames_tone, cfg.__class__(length=0.075, tone=frames_tone)) == 14
    wrong = "srgb" if frames_tone == "linear" else "linear"
    with pytest.warns(MismatchWarning, match=f"tone curve '{wrong}'.*calibrate camera") as rec:
        _track(calib, frames_tone, TrackerConfig(length=0.075, tone=wrong))
    assert len([r for r in rec if r.category is MismatchWarning]) == 1
