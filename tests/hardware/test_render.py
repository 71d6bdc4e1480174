"""The synthetic renderer against analytic projections."""

from __future__ import annotations

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.hardware.aruco import detect_markers, make_detector, refine_corners_edges
from softwrist.hardware.camera_effects import linearising_lut
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.corner_fit import plate_depth
from softwrist.hardware.render import (
    RenderSettings,
    marker_homography,
    projected_marker_corners,
    render_depth,
    render_frame,
)
from softwrist.hardware.render_marker import marker_in_camera

CALIB = load_calibration(default_camera_path())
BASE = load_transform(default_base_path())
MARKER = load_marker_config(default_marker_path())


def _shoelace(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


@pytest.mark.parametrize(("alpha", "gamma"), [(0.0, 0.0), (0.4, 1.0), (0.7, -2.5)])
def test_marker_area_matches_projection(alpha: float, gamma: float) -> None:
    st = RenderSettings(background=255, backbone_diameter=0.0, tone="linear")
    black = np.zeros((64, 64), dtype=np.uint8)
    img = render_frame(alpha, gamma, CALIB, BASE, MARKER, 0.075, st, texture=black)
    area = float(np.sum(255.0 - img) / 255.0)
    exact = _shoelace(projected_marker_corners(alpha, gamma, CALIB, BASE, MARKER, 0.075))
    assert abs(area / exact - 1) < 2e-3


def test_detected_corners_match_projection() -> None:
    det = make_detector()
    for alpha, gamma in [(0.1, 0.3), (0.6, 2.0)]:
        img = render_frame(alpha, gamma, CALIB, BASE, MARKER, 0.075, RenderSettings(0.6))
        corners = detect_markers(det, img)[0]
        fit = refine_corners_edges(img, corners, 6, lut=linearising_lut("srgb"))
        truth = projected_marker_corners(alpha, gamma, CALIB, BASE, MARKER, 0.075)
        assert fit is not None and np.max(np.abs(fit.corners - truth)) < 0.05
        assert np.max(np.abs(corners - truth)) < 1.0


def test_noise_needs_generator_and_is_seeded() -> None:
    st = RenderSettings(blur_sigma_px=0.8, noise_std=3.0)
    with pytest.raises(ConfigError, match="Generator"):
        render_frame(0.2, 0.0, CALIB, BASE, MARKER, 0.075, st)
    a = render_frame(0.2, 0.0, CALIB, BASE, MARKER, 0.075, st, np.random.default_rng(3))
    b = render_frame(0.2, 0.0, CALIB, BASE, MARKER, 0.075, st, np.random.default_rng(3))
    assert a.dtype == np.uint8 and a.shape == (480, 640)
    np.testing.assert_array_equal(a, b)


def test_occluded_marker_not_drawn() -> None:
    st = RenderSettings(tone="linear")
    img = render_frame(0.3, 1.0, CALIB, BASE, MARKER, 0.075, st, draw_marker=False)
    assert detect_markers(make_detector(), img) == {}
    assert img.min() < 100  # the backbone (grey level 60) is still drawn


@pytest.mark.parametrize(("alpha", "gamma"), [(0.0, 0.0), (0.5, -2.0), (0.7, 1.2)])
def test_homography_maps_the_marker_plane_like_the_pinhole(alpha: float, gamma: float) -> None:
    """The warp's homography, built from the four corners only, sends every point of the
    printed square (a 7x7 grid, corners excluded) where the pinhole camera projects it."""
    corners = projected_marker_corners(alpha, gamma, CALIB, BASE, MARKER, 0.075)
    half = 0.5 * MARKER.length
    unit = np.array(
        [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
    )  # texture (x right, y down)
    hom = marker_homography(unit, corners)
    g = np.linspace(-0.9, 0.9, 7)
    xy = np.array([(x, y) for x in g for y in g])
    mapped = np.c_[xy, np.ones(len(xy))] @ hom.T
    mapped = mapped[:, :2] / mapped[:, 2:]
    # the same points, analytically: marker frame (x right, y up) -> camera -> pinhole
    t = marker_in_camera(alpha, gamma, BASE, MARKER, 0.075)
    obj = np.c_[half * xy[:, 0], -half * xy[:, 1], np.zeros(len(xy))]
    pc = obj @ t[:3, :3].T + t[:3, 3]
    k = CALIB.camera_matrix
    truth = np.c_[k[0, 0] * pc[:, 0] / pc[:, 2] + k[0, 2], k[1, 1] * pc[:, 1] / pc[:, 2] + k[1, 2]]
    assert np.max(np.abs(mapped - truth)) < 1e-6


def test_depth_image_is_the_marker_plane() -> None:
    """Noise-free depth at the projected marker centre equals the centre's camera z; the
    plane fit in inverse depth recovers it exactly, and with stereo noise sigma = c z^2 its
    reported variance matches the scatter over seeds."""
    alpha, gamma = 0.4, 2.0
    t = marker_in_camera(alpha, gamma, BASE, MARKER, 0.075)
    z0 = float(t[2, 3])
    corners = projected_marker_corners(alpha, gamma, CALIB, BASE, MARKER, 0.075)
    clean = render_depth(alpha, gamma, CALIB, BASE, MARKER, 0.075, noise_per_m=0.0, unit_m=0.0)
    centre = CALIB.camera_matrix @ (t[:3, 3] / z0)
    x, y = (round(float(v)) for v in centre[:2])
    pc = np.linalg.inv(CALIB.camera_matrix) @ [x, y, 1.0]
    n = t[:3, 2]
    assert abs(float(clean[y, x]) - float(n @ t[:3, 3]) / float(n @ pc)) < 1e-6
    got = plate_depth(clean, corners, corners, CALIB)
    assert got is not None and abs(got[0] - z0) < 1e-6
    rng = np.random.default_rng(3)
    err, sd = [], []
    for _ in range(40):
        noisy = render_depth(alpha, gamma, CALIB, BASE, MARKER, 0.075, rng, unit_m=0.0)
        z, var = plate_depth(noisy, corners, corners, CALIB) or (np.nan, np.nan)
        err.append(z - z0)
        sd.append(np.sqrt(var))
    ratio = float(np.std(err) / np.mean(sd))
    assert 0.75 < ratio < 1.3 and abs(np.mean(err)) < 3 * np.mean(sd)
    assert np.mean(sd) < 0.005 * z0**2  # the plane averages the pixels' noise
