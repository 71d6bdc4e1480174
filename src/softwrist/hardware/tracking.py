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

Every frame yields a :class:`TrackResult` with ``valid`` False (and alpha, gamma NaN) when the
marker was not detected, the fit did not converge, the RMS reprojection error exceeds
``TrackerConfig.max_reproj_px`` or alpha exceeds ``TrackerConfig.max_alpha``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.aruco import (
    detect_markers,
    make_detector,
    marker_pose_candidates,
    refine_corners_edges,
)
from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
    marker_object_points,
    undistort_pixels,
)
from softwrist.model.kinematics import (
    arc_from_curvature,
    arc_from_tip_pose,
)

__all__ = ["ArcTracker", "TrackResult", "TrackerConfig", "arc_from_marker_pose", "fit_curvature"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TrackerConfig:
    """Settings of :class:`ArcTracker`.

    Parameters
    ----------
    length : float
        Wrist section length l [m] (default wrist: 0.075).
    max_reproj_px : float
        Largest accepted RMS corner reprojection error [px].
    max_alpha : float
        Largest accepted bending angle [rad].
    max_iterations : int
        Levenberg-Marquardt iteration limit per start.
    tolerance : float
        Convergence threshold on the step |du| [rad].
    refine_edges : bool
        Refine the detected (SUBPIX) corners by edge-line fitting
        (:func:`~softwrist.hardware.aruco.refine_corners_edges`); needs a white margin.
    """

    length: float = 0.075
    max_reproj_px: float = 1.0
    max_alpha: float = np.pi / 2
    max_iterations: int = 30
    tolerance: float = 1e-8
    refine_edges: bool = True

    def __post_init__(self) -> None:
        if not 0 < self.length < 1.0:
            raise ConfigError(f"wrist length must be in (0, 1) m, got {self.length}")
        if self.max_reproj_px <= 0 or self.max_alpha <= 0:
            raise ConfigError("max_reproj_px and max_alpha must be > 0")
        if self.max_iterations < 1 or self.tolerance <= 0:
            raise ConfigError("max_iterations must be >= 1 and tolerance > 0")


@dataclass(frozen=True)
class TrackResult:
    """The estimate for one frame.

    Attributes
    ----------
    frame : int
        Frame index.
    t : float
        Frame time [s].
    detected : bool
        The tip marker was found.
    valid : bool
        The estimate passed every check; if False, alpha and gamma are NaN.
    alpha, gamma : float
        Bending angle and bending-plane azimuth in (-pi, pi] [rad].
    reproj_px : float
        RMS corner reprojection error of the fit [px] (NaN if not detected).
    iterations : int
        Levenberg-Marquardt iterations used (all starts).
    reason : str
        Why the frame is invalid ("" if valid).
    corners : ndarray (4, 2) or None
        Detected corners [px].
    """

    frame: int
    t: float
    detected: bool
    valid: bool
    alpha: float
    gamma: float
    reproj_px: float
    iterations: int = 0
    reason: str = ""
    corners: FloatArray | None = None


class _CornerModel:
    """Pinhole corner prediction p(u) for batches of curvatures u (n, 2) -> (n, 8) [px].

    Closed form of docs/model.md 2 in (ux, uy): with a = |u|, s = sinc(a),
    c = cosc(a) = sinc(a / 2)^2 / 2, and for a corner q in the tip frame d = ux qx + uy qy,
    e = l - d, f = s qz + c e, the corner in the base frame is
    ``T_tip(u) q = (qx + ux f, qy + uy f, qz (1 - c a^2) + s e)``; then
    ``uvw = K R_cb (T_tip q) + K t_cb`` and p = (u / w, v / w).
    """

    def __init__(
        self, k: FloatArray, camera_T_base: RigidTransform, marker: MarkerConfig, length: float
    ) -> None:
        self.a = k @ camera_T_base.rotation
        self.b = k @ camera_T_base.translation
        q = marker.tip_T_marker.apply(marker_object_points(marker.length))  # (4, 3)
        self.qx, self.qy, self.qz = q[:, 0], q[:, 1], q[:, 2]
        self.length = length

    def __call__(self, u: FloatArray) -> FloatArray:
        ux, uy = u[:, 0:1], u[:, 1:2]
        a2 = ux * ux + uy * uy
        a = np.sqrt(a2) + 1e-300  # sin(a) / a is exact to rounding for tiny a; no 0 / 0
        s = np.sin(a) / a
        c = 0.5 * (np.sin(0.5 * a) / (0.5 * a)) ** 2
        e = self.length - (ux * self.qx + uy * self.qy)  # (n, 4)
        f = s * self.qz + c * e
        pts = np.stack([self.qx + ux * f, self.qy + uy * f, self.qz * (1.0 - c * a2) + s * e], -1)
        uvw = pts @ self.a.T + self.b  # (n, 4, 3)
        return (uvw[..., :2] / uvw[..., 2:3]).reshape(len(u), 8)


def fit_curvature(
    model: _CornerModel, target: FloatArray, u0: FloatArray, config: TrackerConfig
) -> tuple[FloatArray, float, bool, int]:
    """Levenberg-Marquardt fit of u = (ux, uy) [rad] to undistorted corners (8,) [px].

    Returns ``(u, rms_px, converged, iterations)``. The Jacobian is a forward difference with
    step 1e-7 rad, evaluated with the residual in one batched model call.
    """
    h = 1e-7
    steps = np.array([[0.0, 0.0], [h, 0.0], [0.0, h]])
    u = np.asarray(u0, dtype=float).copy()
    lam, converged, it = 1e-3, False, 0
    p = model(u + steps)
    r = p[0] - target
    cost = float(r @ r)
    for it in range(1, config.max_iterations + 1):  # noqa: B007
        jac = ((p[1:] - p[0]) / h).T
        jtj, jtr = jac.T @ jac, jac.T @ r
        du = -np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), jtr)
        p_new = model(u + du + steps)
        r_new = p_new[0] - target
        cost_new = float(r_new @ r_new)
        if cost_new <= cost:
            u, p, r, cost, lam = u + du, p_new, r_new, cost_new, max(lam / 5, 1e-9)
            if float(np.max(np.abs(du))) < config.tolerance:
                converged = True
                break
        else:
            lam *= 8
            if lam > 1e8:
                converged = float(np.max(np.abs(du))) < 1e3 * config.tolerance
                break
    return u, float(np.sqrt(cost / 4.0)), converged, it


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
        self._cells = int(self.detector.getDictionary().markerSize) + 2
        self._model = _CornerModel(calib.camera_matrix, camera_T_base, marker, self.config.length)
        self._cam_inv = camera_T_base.inverse().matrix
        self._tip_inv = marker.tip_T_marker.inverse().matrix
        self._previous: FloatArray | None = None
        self._frame = 0

    def reset(self) -> None:
        """Forget the warm start (the next frame is initialised from IPPE)."""
        self._previous = None

    def detect(self, image: NDArray[np.uint8]) -> FloatArray | None:
        """Corners (4, 2) [px] of the tip marker in ``image`` (refined), or None."""
        corners = detect_markers(self.detector, image).get(int(self.marker.marker_id))
        if corners is not None and self.config.refine_edges:
            corners = refine_corners_edges(image, corners, self._cells)
        return corners

    def update(self, image: NDArray[np.uint8], t: float = np.nan) -> TrackResult:
        """Detect the marker in one frame (grey or BGR uint8) and estimate (alpha, gamma)."""
        return self.estimate(self.detect(image), t)

    def _starts(self, corners: FloatArray) -> list[FloatArray]:
        starts = [np.zeros(2)]
        for cand in marker_pose_candidates(corners, self.marker.length, self.calib):
            starts.append(_tangent_start(cand.camera_T_marker, self._cam_inv, self._tip_inv))
        return starts

    def _fit(self, corners: FloatArray) -> tuple[FloatArray, float, bool, int]:
        target = undistort_pixels(corners, self.calib).ravel()
        cfg = self.config
        iters = 0
        if self._previous is not None:
            warm = fit_curvature(self._model, target, self._previous, cfg)
            if warm[2] and warm[1] <= cfg.max_reproj_px:
                return warm
            iters = warm[3]
        starts = np.array(self._starts(corners))
        costs = np.sum((self._model(starts) - target) ** 2, axis=1)
        best: tuple[FloatArray, float, bool, int] | None = None
        for i in np.argsort(costs):
            fit = fit_curvature(self._model, target, starts[i], cfg)
            iters += fit[3]
            if best is None or (fit[2], -fit[1]) > (best[2], -best[1]):
                best = fit
            if best[2] and best[1] <= cfg.max_reproj_px:
                break
        return (*best[:3], iters) if best is not None else (np.zeros(2), np.inf, False, iters)

    def estimate(self, corners: FloatArray | None, t: float = np.nan) -> TrackResult:
        """Estimate (alpha, gamma) from detected corners (4, 2) [px] (None: not detected)."""
        frame = self._frame
        self._frame += 1
        nan = float("nan")
        if corners is None:
            self._previous = None
            return TrackResult(frame, t, False, False, nan, nan, nan, 0, "not detected")
        u, rms, converged, iters = self._fit(np.asarray(corners, dtype=float))
        a, g = (float(v) for v in arc_from_curvature(u[0], u[1]))
        reason = ""
        if not converged:
            reason = "fit not converged"
        elif not rms <= self.config.max_reproj_px:
            reason = f"reprojection error {rms:.2f} px > {self.config.max_reproj_px:.2f} px"
        elif a > self.config.max_alpha:
            reason = f"alpha {a:.3f} rad > {self.config.max_alpha:.3f} rad"
        if reason:
            self._previous = None
            return TrackResult(frame, t, True, False, nan, nan, rms, iters, reason, corners)
        self._previous = u
        return TrackResult(frame, t, True, True, a, g, rms, iters, "", corners)
