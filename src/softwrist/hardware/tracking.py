"""Bending angles (alpha, gamma) from the tip marker's four image corners.

The constant-curvature model (docs/model.md 2) predicts the marker corners for a curvature
``u = (ux, uy) = alpha (cos gamma, sin gamma)``:

    p_i(u) = pi( K (camera_T_base  T_tip(u)  tip_T_marker  c_i) ),   i = 1..4,

with pi the perspective division and c_i the marker corners in the marker frame. Per frame,
:class:`ArcTracker` fits u to the detected (undistorted) corners by Levenberg-Marquardt on the
eight pixel residuals, warm-started from the previous frame. On the first frame, after a lost or
rejected frame, or when the warm start fits badly, it starts from the straight pose and from
both IPPE branches of the marker pose and keeps the best fit. Fitting the corners directly is
about ten times more accurate than reading alpha from the marker pose, whose two-fold IPPE
ambiguity makes single frames jump by up to 0.7 rad (rig-notes "Markers";
:func:`arc_from_marker_pose` is that baseline).

The corners come from lines fitted to the marker's edges in linear light (the camera's tone curve
inverted, ``TrackerConfig.tone``, or the curve measured with the calibration; frames that do not
fit that curve are warned of once, :mod:`.tone_check`), with a covariance from the edge points'
scatter (:func:`~softwrist.hardware.marker_edges.refine_corners_edges`), scaled by
``edge_noise_scale`` squared (neighbouring edge points share blur, JPEG blocks and interpolation,
so their scatter understates the line's error), plus ``corner_sigma_px`` squared for what that
scatter cannot see. Both were calibrated on camera-like frames against the true corners and the
true curvature (docs/tracking.md): the errors of alpha then fall within 1, 2, 3 reported sigma in
about 68, 95 and 99.7 % of the frames. The fit is weighted by the inverse of that covariance, and
each frame carries the covariance of u (2x2), ``alpha_std`` and ``gamma_std``
(:mod:`~softwrist.hardware.corner_fit`). Several cameras (:meth:`ArcTracker.multi_view`) are fused
in one fit of u to all their corners.

Every frame yields a :class:`TrackResult` with ``valid`` False (and alpha, gamma NaN) when the
marker was not detected, the fit did not converge, the RMS reprojection error exceeds
``max_reproj_px``, the residuals are grossly inconsistent with the corner covariance (chi2
per degree of freedom above ``max_chi2_dof``), ``alpha_std`` exceeds ``max_alpha_std`` or
alpha exceeds ``max_alpha``. The settings and the result are :mod:`.tracking_types` (importable
from here).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.aruco import (
    FAST_THRESHOLD_WINDOW,
    EdgeFit,
    find_marker,
    make_detector,
    marker_pose_candidates,
    refine_corners_edges,
)
from softwrist.hardware.camera_effects import linearising_lut
from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
    distort_pixels,
    undistort_pixels,
)
from softwrist.hardware.corner_fit import (
    CornerModel,
    DepthModel,
    Model,
    StackedModel,
    arc_std,
    curvature_covariance,
    fit_curvature,
    plate_depth,
)
from softwrist.hardware.marker_edges import to_gray
from softwrist.hardware.tone_check import ToneCheck
from softwrist.hardware.tone_fit import marker_ring_samples
from softwrist.hardware.tracking_types import TrackerConfig, TrackResult
from softwrist.model.kinematics import (
    arc_from_curvature,
    arc_from_tip_pose,
)

__all__ = ["ArcTracker", "TrackResult", "TrackerConfig", "arc_from_marker_pose"]

FloatArray = NDArray[np.float64]


def arc_from_marker_pose(
    camera_T_marker: RigidTransform,
    camera_T_base: RigidTransform,
    marker: MarkerConfig,
    length: float,
) -> tuple[float, float]:
    """(alpha, gamma) [rad] read from a marker pose alone (the IPPE-only baseline).

    ``base_T_tip = camera_T_base^-1 camera_T_marker tip_T_marker^-1``, then
    :func:`~softwrist.model.kinematics.arc_from_tip_pose`.
    """
    base_T_tip = camera_T_base.inverse() @ camera_T_marker @ marker.tip_T_marker.inverse()
    a, g = arc_from_tip_pose(base_T_tip.matrix, length)
    return float(a), float(g)


def _tangent_start(pose: RigidTransform, cam_inv: FloatArray, tip_inv: FloatArray) -> FloatArray:
    """u0 from the tip tangent of a marker pose: alpha = angle(R e_z, e_z), gamma its azimuth."""
    r = cam_inv[:3, :3] @ pose.rotation @ tip_inv[:3, :3]
    a = float(np.arctan2(np.hypot(r[0, 2], r[1, 2]), r[2, 2]))
    g = float(np.arctan2(r[1, 2], r[0, 2]))
    return np.array([a * np.cos(g), a * np.sin(g)])


Observation = EdgeFit | FloatArray | None


@dataclass(frozen=True)
class _View:
    """One camera: intrinsics, its base transform, its corner model and the inverse."""

    calib: CameraCalibration
    pinhole: CameraCalibration  # the same intrinsics without distortion (for ideal corners)
    camera_T_base: RigidTransform
    model: CornerModel
    cam_inv: FloatArray


class ArcTracker:
    """Estimate (alpha, gamma) per frame from the tip marker (see the module docstring).

    Parameters
    ----------
    calib : CameraCalibration
        Intrinsics and distortion.
    camera_T_base : RigidTransform
        Base frame in the camera frame [m].
    marker : MarkerConfig
        Tip marker: dictionary, id, side length [m], tip_T_marker.
    config : TrackerConfig, optional
        Thresholds and wrist length.
    """

    def __init__(
        self,
        calib: CameraCalibration,
        camera_T_base: RigidTransform,
        marker: MarkerConfig,
        config: TrackerConfig | None = None,
    ) -> None:
        self.calib = calib
        self.camera_T_base = camera_T_base
        self.marker = marker
        self.config = config if config is not None else TrackerConfig()
        self.detector = make_detector(marker.dictionary)
        self._detectors = [make_detector(marker.dictionary, threshold_window=FAST_THRESHOLD_WINDOW),
                           self.detector]  # fmt: skip
        self._cells = int(self.detector.getDictionary().markerSize) + 2
        #: the tone curve undone before the edges are fitted (``TrackerConfig.tone``)
        self.tone = self.config.tone or calib.tone or "srgb"
        self._lut = linearising_lut(self.tone)
        #: warns once when the frames do not fit :attr:`tone` (:mod:`.tone_check`)
        self.tone_check = ToneCheck(self.tone, self._lut)
        self._tip_inv = marker.tip_T_marker.inverse().matrix
        self._views: list[_View] = []
        self._seen: list[FloatArray | None] = []  # each view's last detected corners [px]
        self.add_view(calib, camera_T_base)
        self._previous: FloatArray | None = None
        self._frame = 0

    @classmethod
    def multi_view(
        cls,
        views: list[tuple[CameraCalibration, RigidTransform]],
        marker: MarkerConfig,
        config: TrackerConfig | None = None,
    ) -> ArcTracker:
        """A tracker fusing several cameras ``[(calib, camera_T_base), ...]`` in one fit."""
        if not views:
            raise ConfigError("multi_view: give at least one (calibration, camera_T_base)")
        tracker = cls(views[0][0], views[0][1], marker, config)
        for calib, base in views[1:]:
            tracker.add_view(calib, base)
        return tracker

    def add_view(self, calib: CameraCalibration, camera_T_base: RigidTransform) -> None:
        """Add a camera; its frames go to :meth:`update_views` in the order added."""
        k = calib.camera_matrix
        pinhole = CameraCalibration(k, np.zeros(5), calib.image_size)
        model = CornerModel(k, camera_T_base, self.marker, self.config.length)
        self._views.append(
            _View(calib, pinhole, camera_T_base, model, camera_T_base.inverse().matrix)
        )
        self._seen.append(None)

    @property
    def n_views(self) -> int:
        """Number of cameras."""
        return len(self._views)

    def reset(self) -> None:
        """Forget the warm start (the next frame is initialised from IPPE and searched whole)."""
        self._previous = None
        self._seen = [None] * len(self._views)

    def detect(self, image: NDArray[np.uint8], view: int = 0) -> EdgeFit | None:
        """The tip marker's corners in ``image`` of camera ``view``, or None if not found.

        Corners come back undistorted with their covariance: edge-refined if the edges support
        it, else the detector's SUBPIX corners with ``raw_corner_sigma_px``.
        """
        v = self._views[view]
        corners = find_marker(self._detectors, image, self.marker.marker_id, self._seen[view])
        self._seen[view] = corners
        if corners is None:
            return None
        cfg = self.config
        fit = None
        if cfg.refine_edges:
            fit = refine_corners_edges(
                image,
                corners,
                self._cells,
                v.calib,
                self._lut,
                iterations=cfg.edge_iterations,
                max_shift_cells=cfg.max_edge_shift_cells,
            )
        if fit is None:
            ideal = undistort_pixels(corners, v.calib)
            return EdgeFit(ideal, cfg.raw_corner_sigma_px**2 * np.eye(8), float("nan"))
        if not self.tone_check.done:
            self._check_tone(image, fit.corners, v.calib)
        cov = cfg.edge_noise_scale**2 * fit.cov + cfg.corner_sigma_px**2 * np.eye(8)
        return EdgeFit(fit.corners, cov, fit.line_rms_px)

    def _check_tone(
        self, image: NDArray[np.uint8], ideal: FloatArray, calib: CameraCalibration
    ) -> None:
        """The ring edges of a frame whose corners the edges refined (``ideal``, pinhole px),
        to :attr:`tone_check`."""
        cells = self._cells
        square = np.array([[0, 0], [cells, 0], [cells, cells], [0, cells]], dtype=np.float32)
        h = cv2.getPerspectiveTransform(square, np.asarray(ideal, dtype=np.float32))
        lens = calib if calib.has_distortion else None

        def to_image(p: FloatArray) -> FloatArray:
            q = cv2.perspectiveTransform(np.asarray(p, dtype=np.float64).reshape(-1, 1, 2), h)
            q = np.asarray(q, dtype=float).reshape(-1, 2)
            return np.asarray(distort_pixels(q, lens) if lens is not None else q, dtype=float)

        self.tone_check.add(marker_ring_samples(to_gray(image), to_image, cells))

    def update(
        self,
        image: NDArray[np.uint8],
        t: float = np.nan,
        depth: NDArray[np.floating] | None = None,
    ) -> TrackResult:
        """Detect the marker in one frame (grey or BGR uint8) and estimate (alpha, gamma).

        ``depth`` (H, W) [m], optional: a depth image registered to this camera (NaN: no
        return); the marker centre's depth (:func:`~softwrist.hardware.corner_fit.plate_depth`)
        then enters the fit as one more residual.
        """
        obs = self.detect(image)
        plate = None
        if depth is not None and obs is not None and self._seen[0] is not None:
            v = self._views[0]
            plate = plate_depth(depth, self._seen[0], self._target(v, obs)[0], v.calib)
        return self.estimate_views([obs], t, plate)

    def update_views(
        self, images: list[NDArray[np.uint8] | None], t: float = np.nan
    ) -> TrackResult:
        """One frame from every camera (None: no frame from that camera) fused in one fit."""
        if len(images) != self.n_views:
            raise ConfigError(f"update_views: {len(images)} images for {self.n_views} cameras")
        return self.estimate_views(
            [None if im is None else self.detect(im, i) for i, im in enumerate(images)], t
        )

    def estimate(
        self, corners: Observation, t: float = np.nan, depth: tuple[float, float] | None = None
    ) -> TrackResult:
        """Estimate (alpha, gamma) from one camera's corners (None: not detected).

        ``corners`` is an :class:`~softwrist.hardware.marker_edges.EdgeFit` (from :meth:`detect`) or
        camera pixels (4, 2), which get ``corner_sigma_px`` as their noise; ``depth``: the
        marker centre's depth [m] and its variance [m^2] (see :meth:`estimate_views`).
        """
        return self.estimate_views([corners], t, depth)

    def _target(self, view: _View, obs: EdgeFit | FloatArray) -> tuple[FloatArray, FloatArray]:
        if isinstance(obs, EdgeFit):
            return obs.corners, obs.cov
        ideal = undistort_pixels(np.asarray(obs, dtype=float), view.calib)
        return ideal, self.config.corner_sigma_px**2 * np.eye(8)

    def _starts(self, seen: list[tuple[_View, FloatArray]]) -> list[FloatArray]:
        starts = [np.zeros(2)]
        for view, ideal in seen:
            for cand in marker_pose_candidates(ideal, self.marker.length, view.pinhole):
                starts.append(_tangent_start(cand.camera_T_marker, view.cam_inv, self._tip_inv))
        return starts

    def _fit(
        self, model: Model, target: FloatArray, sqrt_info: FloatArray,
        seen: list[tuple[_View, FloatArray]],
    ) -> tuple[FloatArray, float, bool, int]:  # fmt: skip
        cfg = self.config
        iters = 0
        max_chi2 = cfg.max_chi2_dof * max(len(target) - 2, 1)

        def run(u0: FloatArray) -> tuple[FloatArray, float, bool, int]:
            return fit_curvature(model, target, u0, cfg.max_iterations, cfg.tolerance, sqrt_info)

        def good(fit: tuple[FloatArray, float, bool, int]) -> bool:
            r = sqrt_info @ (model(fit[0][None])[0] - target)
            return fit[2] and fit[1] <= cfg.max_reproj_px and float(r @ r) <= max_chi2

        if self._previous is not None:
            warm = run(self._previous)
            if good(warm):
                return warm
            iters = warm[3]
        starts = np.array(self._starts(seen))
        res = (model(starts) - target) @ sqrt_info.T
        best: tuple[FloatArray, float, bool, int] | None = None
        best_cost = np.inf
        for i in np.argsort(np.sum(res**2, axis=1)):
            fit = run(starts[i])
            iters += fit[3]
            r = sqrt_info @ (model(fit[0][None])[0] - target)
            cost = float(r @ r) if fit[2] else np.inf
            if best is None or cost < best_cost:
                best, best_cost = fit, cost
            if good(best):
                break
        return (*best[:3], iters) if best is not None else (np.zeros(2), np.inf, False, iters)

    def estimate_views(
        self,
        observations: list[Observation],
        t: float = np.nan,
        depth: tuple[float, float] | None = None,
    ) -> TrackResult:
        """Estimate (alpha, gamma) from every camera's corners (None: not seen by that one).

        ``depth``: (z [m], variance [m^2]) of the marker's centre in the first camera's frame
        (a depth camera registered to it), fitted with the corners when that camera sees them.

        When the fused fit of several views fails a check, each view is left out in turn
        (a view can see the marker almost edge-on, its corners biased beyond their
        covariance) and the valid fit with the smallest ``alpha_std`` is kept.
        """
        frame = self._frame
        self._frame += 1
        nan = float("nan")
        seen = [
            (v, *self._target(v, o))
            for v, o in zip(self._views, observations, strict=True)
            if o is not None
        ]
        if not seen:
            self._previous = None
            return TrackResult(frame, t, False, False, nan, nan, nan, 0, "not detected")
        res, u = self._solve(seen, frame, t, depth)
        if not res.valid and len(seen) > 1:
            tries = [
                self._solve(seen[:i] + seen[i + 1 :], frame, t, depth) for i in range(len(seen))
            ]
            valid = [x for x in tries if x[0].valid]
            if valid:
                res, u = min(valid, key=lambda x: x[0].alpha_std)
        self._previous = u if res.valid else None
        return res

    def _solve(
        self,
        seen: list[tuple[_View, FloatArray, FloatArray]],
        frame: int,
        t: float,
        depth: tuple[float, float] | None = None,
    ) -> tuple[TrackResult, FloatArray]:
        """The fit of u to the views in ``seen`` (view, corners, covariance) and its checks;
        ``depth`` enters when the first camera is among them."""
        models = [s[0].model for s in seen]
        model: Model = models[0] if len(models) == 1 else StackedModel(models)
        target = np.concatenate([s[1].ravel() for s in seen])
        with_depth = depth is not None and seen[0][0] is self._views[0]
        if with_depth and depth is not None:
            model = DepthModel(model, seen[0][0].model)
            target = np.append(target, depth[0])
        cov = np.zeros((len(target), len(target)))
        for i, s in enumerate(seen):
            cov[8 * i : 8 * i + 8, 8 * i : 8 * i + 8] = s[2]
        if with_depth and depth is not None:
            cov[-1, -1] = depth[1]
        sqrt_info = np.linalg.cholesky(np.linalg.inv(cov)).T
        u, rms, converged, iters = self._fit(model, target, sqrt_info, [s[:2] for s in seen])
        a, g = (float(v) for v in arc_from_curvature(u[0], u[1]))
        cov_u, chi2 = curvature_covariance(model, target, u, cov)
        a_std, g_std = arc_std(u, cov_u)
        reason = self._check(converged, rms, chi2 / (len(target) - 2), a_std, a)
        corners = seen[0][1]
        if reason:
            nan = float("nan")
            a, g, a_std, g_std = nan, nan, nan, nan
        return TrackResult(
            frame, t, True, not reason, a, g, rms, iters, reason, corners, a_std, g_std, cov_u,
            chi2, len(seen),
        ), u  # fmt: skip

    def _check(self, converged: bool, rms: float, chi2_dof: float, a_std: float, a: float) -> str:
        """Why a fit is refused ("" if it is accepted)."""
        cfg = self.config
        if not converged:
            return "fit not converged"
        if not rms <= cfg.max_reproj_px:
            return f"reprojection error {rms:.2f} px > {cfg.max_reproj_px:.2f} px"
        if not chi2_dof <= cfg.max_chi2_dof:
            return f"corner residuals chi2/dof {chi2_dof:.1f} > {cfg.max_chi2_dof:.1f}"
        if not a_std <= cfg.max_alpha_std:
            return f"alpha std {a_std:.2e} rad > {cfg.max_alpha_std:.2e} rad"
        if a > cfg.max_alpha:
            return f"alpha {a:.3f} rad > {cfg.max_alpha:.3f} rad"
        return ""
