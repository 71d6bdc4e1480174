"""ArcTracker on rendered frames at known (alpha, gamma): the issue's accuracy targets."""

from __future__ import annotations

import numpy as np
import pytest

from softwrist.hardware.aruco import BaseMarkerEstimator, find_marker, make_detector
from softwrist.hardware.camera_effects import CameraEffects
from softwrist.hardware.camera_model import (
    RigidTransform,
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
    look_at,
    marker_object_points,
    project_points,
)
from softwrist.hardware.render import RenderSettings, projected_marker_corners, render_frame
from softwrist.hardware.tracking import ArcTracker
from softwrist.model.kinematics import tip_pose_from_arc

CALIB = load_calibration(default_camera_path())
BASE = load_transform(default_base_path())
MARKER = load_marker_config(default_marker_path())
L = 0.075


def _at_distance(d: float) -> RigidTransform:
    m = BASE.matrix.copy()
    m[2, 3] += d - 0.3
    return RigidTransform(m)


def _wrap(x: float) -> float:
    return abs(float(np.angle(np.exp(1j * x))))


def test_random_frames_meet_targets() -> None:
    rng = np.random.default_rng(7)
    ea, eg, rejected = [], [], 0
    for _ in range(40):
        alpha, gamma = rng.uniform(0, np.pi / 4), rng.uniform(-np.pi, np.pi)
        base = _at_distance(rng.uniform(0.2, 0.5))
        st = RenderSettings(blur_sigma_px=rng.uniform(0.3, 1.2), noise_std=rng.uniform(1, 4))
        img = render_frame(alpha, gamma, CALIB, base, MARKER, L, st, rng)
        res = ArcTracker(CALIB, base, MARKER).update(img)
        if not res.valid:  # a lost or refused frame is allowed, a bad valid one is not
            assert not res.detected or "chi2" in res.reason or "std" in res.reason, res.reason
            rejected += 1
            continue
        assert res.reproj_px < 0.5
        assert abs(res.alpha - alpha) < 4 * res.alpha_std
        ea.append(abs(res.alpha - alpha))
        if alpha > 0.2:
            eg.append(_wrap(res.gamma - gamma))
    assert rejected <= 2
    assert np.median(ea) <= 1e-3 and np.percentile(ea, 95) <= 3e-3
    assert np.degrees(np.median(eg)) <= 0.5


@pytest.mark.parametrize("gamma_deg", [0, 90, 180, 270])
def test_paper_motions_warm_started(gamma_deg: int) -> None:
    rng = np.random.default_rng(gamma_deg)
    tracker = ArcTracker(CALIB, BASE, MARKER)
    st = RenderSettings(blur_sigma_px=0.7, noise_std=2.0)
    for alpha in np.radians(np.linspace(0, 35, 8)):
        res = tracker.update(
            render_frame(alpha, np.radians(gamma_deg), CALIB, BASE, MARKER, L, st, rng), t=0.1
        )
        assert res.valid and abs(res.alpha - alpha) < 1e-3
        if alpha > 0.2:
            assert _wrap(res.gamma - np.radians(gamma_deg)) < np.radians(0.5)


def test_occluded_frames_flagged_then_recovered() -> None:
    tracker = ArcTracker(CALIB, BASE, MARKER)
    assert tracker.update(render_frame(0.3, 1.0, CALIB, BASE, MARKER, L)).valid
    lost = tracker.update(render_frame(0.3, 1.0, CALIB, BASE, MARKER, L, draw_marker=False), 1.0)
    assert not lost.detected and not lost.valid and np.isnan(lost.alpha) and lost.frame == 1
    back = tracker.update(render_frame(0.35, 1.1, CALIB, BASE, MARKER, L))
    assert back.valid and abs(back.alpha - 0.35) < 1e-3


def test_inconsistent_corners_rejected() -> None:
    tracker = ArcTracker(CALIB, BASE, MARKER)
    corners = projected_marker_corners(0.3, 1.0, CALIB, BASE, MARKER, L)
    good = tracker.estimate(corners)
    assert good.valid and good.reproj_px < 1e-6 and abs(good.alpha - 0.3) < 1e-9
    bad = corners.copy()
    bad[0] += [6.0, -4.0]  # no constant-curvature pose explains this
    res = tracker.estimate(bad)
    assert res.detected and not res.valid and np.isnan(res.gamma)
    assert "reprojection" in res.reason and res.reproj_px > 1.0


def test_base_marker_estimate() -> None:
    rng = np.random.default_rng(1)
    base_T_marker = RigidTransform(
        np.array([[1.0, 0, 0, 0.03], [0, 0, -1, -0.03], [0, 1, 0, 0.0], [0, 0, 0, 1]])
    )
    camera_T_base = look_at([0.05, -0.3, 0.1], [0.0, 0.0, 0.04])
    obj = marker_object_points(0.03)
    truth_px = project_points((camera_T_base @ base_T_marker).apply(obj), CALIB)
    est = BaseMarkerEstimator(CALIB, 0.03, base_T_marker)
    for _ in range(40):
        est.add(truth_px + rng.normal(0, 0.1, truth_px.shape))
    got = est.estimate()
    assert np.max(np.abs(got.translation - camera_T_base.translation)) < 2e-3
    angle = np.arccos(np.clip((np.trace(got.rotation.T @ camera_T_base.rotation) - 1) / 2, -1, 1))
    assert angle < np.radians(0.5)


def _camera_like(n: int, seed: int) -> list[tuple[float, float, RigidTransform, np.ndarray]]:
    """Camera-like frames (the benchmark's pipeline) at random poses, distances 0.2-0.5 m."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        alpha, gamma = rng.uniform(0, np.pi / 4), rng.uniform(-np.pi, np.pi)
        base = _at_distance(rng.uniform(0.2, 0.5))
        fx = CameraEffects(
            defocus_px=rng.uniform(0.5, 1.5), jpeg_quality=70, vignetting=0.3, gradient=0.15
        )
        st = RenderSettings(camera=fx, clutter_markers=8, clutter_seed=i)
        motion = (rng.uniform(-0.03, 0.03), rng.uniform(-0.03, 0.03))
        img = render_frame(alpha, gamma, CALIB, base, MARKER, L, st, rng, motion=motion)
        out.append((alpha, gamma, base, img))
    return out


@pytest.mark.slow
def test_uncertainty_is_calibrated_on_camera_like_frames() -> None:
    """The reported alpha_std is neither conservative nor overconfident: the errors against
    the true alpha fall within 1 and 2 sigma about as often as a normal error would (68 and
    95 %; the corner noise model before calibration gave 93 and 100 %)."""
    z = []
    for alpha, _, base, img in _camera_like(60, 11):
        res = ArcTracker(CALIB, base, MARKER).update(img)
        if res.valid:
            z.append(abs(res.alpha - alpha) / res.alpha_std)
    zs = np.array(z)
    assert len(zs) >= 56  # >= 93 % of the frames valid
    assert 0.5 <= np.mean(zs <= 1) <= 0.85
    assert 0.88 <= np.mean(zs <= 2) <= 0.995
    assert np.mean(zs <= 3) >= 0.95


def test_a_view_that_contradicts_the_others_is_left_out() -> None:
    base2 = RigidTransform(
        BASE.matrix @ np.array([[0.0, 1, 0, 0], [-1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    )
    tracker = ArcTracker.multi_view([(CALIB, BASE), (CALIB, base2)], MARKER)
    c1 = projected_marker_corners(0.3, 1.0, CALIB, BASE, MARKER, L)
    c2 = projected_marker_corners(0.3, 1.0, CALIB, base2, MARKER, L)
    both = tracker.estimate_views([c1, c2])
    assert both.valid and both.views == 2 and abs(both.alpha - 0.3) < 1e-9
    bad = c2.copy()
    bad[1] += [5.0, 3.0]
    res = tracker.estimate_views([c1, bad])
    assert res.valid and res.views == 1 and abs(res.alpha - 0.3) < 1e-9
    assert not ArcTracker(CALIB, base2, MARKER).estimate(bad).valid


def test_marker_searched_near_the_last_frame_then_everywhere() -> None:
    """find_marker tries the box around the previous corners first, then the whole image: a
    marker that jumped out of that box is still found, and the box's corners equal the whole
    image's to the detector's sub-pixel precision."""
    img = render_frame(0.3, 1.0, CALIB, BASE, MARKER, L)
    detectors = [make_detector(MARKER.dictionary, threshold_window=13), make_detector()]
    whole = find_marker(detectors, img, MARKER.marker_id)
    assert whole is not None
    near = find_marker(detectors, img, MARKER.marker_id, near=whole)
    assert near is not None and np.max(np.abs(near - whole)) < 0.05
    far = projected_marker_corners(0.7, -2.0, CALIB, BASE, MARKER, L)
    moved = find_marker(detectors, img, MARKER.marker_id, near=far)
    assert moved is not None and np.max(np.abs(moved - whole)) < 0.05
    blank = render_frame(0.3, 1.0, CALIB, BASE, MARKER, L, draw_marker=False)
    assert find_marker(detectors, blank, MARKER.marker_id, near=whole) is None


def test_depth_enters_the_fit() -> None:
    """Exact corners and the exact centre depth: the fit is exact and has 7 degrees of
    freedom; a depth 5 mm off with a 0.1 mm sigma contradicts the corners and is refused."""
    tracker = ArcTracker(CALIB, BASE, MARKER)
    corners = projected_marker_corners(0.3, 1.0, CALIB, BASE, MARKER, L)
    z = float((BASE.matrix @ tip_pose_from_arc(0.3, 1.0, L) @ MARKER.tip_T_marker.matrix)[2, 3])
    res = tracker.estimate(corners, depth=(z, 1e-8))
    assert res.valid and abs(res.alpha - 0.3) < 1e-9 and res.chi2 < 1e-6
    tracker.reset()
    bad = tracker.estimate(corners, depth=(z + 5e-3, 1e-8))
    assert not bad.valid and ("chi2" in bad.reason or "reprojection" in bad.reason)
