"""ArUco marker detection, IPPE marker poses and the base frame from a fixed marker.

Facts this follows (rig-notes "Markers", OpenCV 5.1):

* ``cv2.aruco.ArucoDetector(dictionary, DetectorParameters())``; with no detection ``ids`` is an
  empty array (OpenCV 4.10 returned None): both are handled.
* Corner refinement defaults to NONE (3x worse rotation); SUBPIX is used here.
* ``estimatePoseSingleMarkers`` is gone: poses come from ``cv2.solvePnPGeneric`` with
  ``SOLVEPNP_IPPE_SQUARE`` and the object points in the detector's corner order. It returns both
  branches of IPPE's two-fold ambiguity, sorted by reprojection error; the wrong one wins in a
  few percent of frames of small or face-on markers, so callers get both.
* Calibrating the base once from a fixed marker averaged over many frames is about ten times
  more accurate than estimating it in every frame: :class:`BaseMarkerEstimator`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError, SolverError
from softwrist.hardware.camera_model import (
    CameraCalibration,
    RigidTransform,
    distort_pixels,
    marker_object_points,
    undistort_pixels,
)

__all__ = [
    "FAST_THRESHOLD_WINDOW",
    "BaseMarkerEstimator",
    "EdgeFit",
    "MarkerPose",
    "average_transforms",
    "detect_markers",
    "find_marker",
    "make_detector",
    "marker_pose_candidates",
    "refine_corners_edges",
    "to_gray",
]

FloatArray = NDArray[np.float64]


#: The adaptive-threshold window of the fast detector [px]: one threshold instead of OpenCV's
#: three (3, 13, 23) finds 598 of 600 camera-like frames' markers in 0.8 ms instead of 2.0 ms
#: (benchmarks/bench_tracking.py); :func:`find_marker` falls back to all three.
FAST_THRESHOLD_WINDOW = 13


def make_detector(
    dictionary: str = "DICT_4X4_50", win_size: int = 5, threshold_window: int | None = None
) -> cv2.aruco.ArucoDetector:
    """An ArucoDetector for a predefined dictionary with SUBPIX corner refinement.

    Parameters
    ----------
    dictionary : str
        cv2.aruco predefined dictionary name, e.g. ``"DICT_4X4_50"``.
    win_size : int
        Half size of the cornerSubPix search window [px].
    threshold_window : int, optional
        One adaptive-threshold window [px, odd, >= 3] instead of OpenCV's three.
    """
    code = getattr(cv2.aruco, dictionary, None) if dictionary.startswith("DICT_") else None
    if not isinstance(code, int):
        raise ConfigError(f"marker dictionary {dictionary!r} is not a cv2.aruco DICT_* name")
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    params.cornerRefinementWinSize = int(win_size)
    params.cornerRefinementMaxIterations = 50
    params.cornerRefinementMinAccuracy = 0.005
    # 8 samples per cell instead of 4: small (25-35 px), defocused, JPEG-compressed markers
    # are read reliably (5 of 5 missed camera-like frames found, benchmarks/bench_tracking.py)
    params.perspectiveRemovePixelPerCell = 8
    if threshold_window is not None:
        if threshold_window < 3 or threshold_window % 2 == 0:
            raise ConfigError(f"threshold_window must be odd and >= 3, got {threshold_window}")
        params.adaptiveThreshWinSizeMin = int(threshold_window)
        params.adaptiveThreshWinSizeMax = int(threshold_window)
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(code), params)


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A grey uint8 image (H, W) from a grey (H, W), BGR (H, W, 3) or BGRA (H, W, 4) image."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)
    if image.ndim == 3 and image.shape[2] == 4:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY), dtype=np.uint8)
    raise ConfigError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got shape {image.shape}")


def detect_markers(
    detector: cv2.aruco.ArucoDetector, image: NDArray[np.uint8]
) -> dict[int, FloatArray]:
    """Detect markers: ``{id: corners}`` with corners (4, 2) [px] in the order TL, TR, BR, BL.

    If an id is seen more than once, the largest detection (in image area) is kept.
    """
    corners, ids, _ = detector.detectMarkers(to_gray(image))
    found: dict[int, FloatArray] = {}
    if ids is None or len(ids) == 0:
        return found
    for c, i in zip(corners, np.asarray(ids).ravel(), strict=True):
        pts = np.asarray(c, dtype=float).reshape(4, 2)
        key = int(i)
        if key not in found or _area(pts) > _area(found[key]):
            found[key] = pts
    return found


def find_marker(
    detectors: list[cv2.aruco.ArucoDetector],
    image: NDArray[np.uint8],
    marker_id: int,
    near: FloatArray | None = None,
) -> FloatArray | None:
    """One marker's corners (4, 2) [px] (TL, TR, BR, BL), or None if no detector finds it.

    If ``near`` (4, 2) (e.g. the last frame's corners) is given, the box around it, enlarged
    by the marker's size on every side, is searched first; then the whole image. Each region
    is tried with the ``detectors`` in order (the fast one first).
    """
    gray = to_gray(image)
    boxes: list[tuple[int, int, int, int] | None] = [None]
    if near is not None:
        lo, hi = near.min(0), near.max(0)
        pad = max(float(np.max(hi - lo)), 16.0)
        h, w = gray.shape
        x0, y0 = (int(v) for v in np.clip(np.floor(lo - pad), 0, [w, h]))
        x1, y1 = (int(v) for v in np.clip(np.ceil(hi + pad), 0, [w, h]))
        if x1 - x0 >= 16 and y1 - y0 >= 16:
            boxes.insert(0, (x0, y0, x1, y1))
    for box in boxes:
        sub = gray if box is None else np.ascontiguousarray(gray[box[1] : box[3], box[0] : box[2]])
        for det in detectors:
            corners = detect_markers(det, sub).get(int(marker_id))
            if corners is not None:
                return corners if box is None else corners + np.array(box[:2], dtype=float)
    return None


def _area(pts: FloatArray) -> float:
    x, y = pts[:, 0], pts[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


_STATIONS = np.linspace(0.15, 0.85, 15)


@dataclass(frozen=True)
class EdgeFit:
    """Marker corners from lines fitted to the four edges of the black square.

    Attributes
    ----------
    corners : ndarray, shape (4, 2)
        Corners TL, TR, BR, BL in ideal pinhole pixels (lens distortion removed) [px].
    cov : ndarray, shape (8, 8)
        Covariance of ``corners.ravel()`` from the scatter of the edge points about their
        lines [px^2].
    line_rms_px : float
        Largest of the four edges' RMS point-to-line distances [px].
    """

    corners: FloatArray
    cov: FloatArray
    line_rms_px: float


def _edge_points(
    gray: NDArray[np.uint8], lut: NDArray[np.float32] | None, c: FloatArray, cells: int
) -> FloatArray | None:
    """Sub-pixel points (4, k, 2) on the four straight edges c_i -> c_i+1 of the black square.

    Only the box around the edges is turned into linear light (``lut`` of the grey levels,
    None: the grey levels are linear). Along the outward normals at k stations per edge,
    the step edge is located by its first moment, ``e = integral (1 - f) do - w`` with f the
    profile normalised from the inner (black) to the outer (white) level: exact in linear light
    for any symmetric blur (defocus, motion at constant speed) that fits in +-w.
    """
    edge = np.roll(c, -1, axis=0) - c  # (4, 2)
    lengths = np.hypot(edge[:, 0], edge[:, 1])
    normal = np.column_stack([edge[:, 1], -edge[:, 0]]) / lengths[:, None]
    normal *= np.sign(np.sum(normal * (c - c.mean(0)), axis=1))[:, None]
    w = float(np.clip(0.45 * lengths.min() / cells, 1.0, 4.0))
    offsets = np.arange(-w, w + 1e-9, 0.25)
    stations = c[:, None, :] + _STATIONS[None, :, None] * edge[:, None, :]  # (4, k, 2)
    pts = stations[:, :, None, :] + offsets[None, None, :, None] * normal[:, None, None, :]
    lo = np.maximum(np.floor(pts.reshape(-1, 2).min(0)).astype(int) - 2, 0)
    hi = np.ceil(pts.reshape(-1, 2).max(0)).astype(int) + 3
    crop = gray[lo[1] : hi[1], lo[0] : hi[0]]
    if crop.size == 0:
        return None
    roi = lut[crop] if lut is not None else crop.astype(np.float32)
    xy = (pts.reshape(1, -1, 2) - lo).astype(np.float32)
    prof = cv2.remap(roi, xy[..., 0], xy[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    prof = prof.reshape(pts.shape[:3]).astype(np.float64)  # (4, k, m)
    dark = prof[..., :2].mean(axis=(1, 2))[:, None, None]
    bright = prof[..., -2:].mean(axis=(1, 2))[:, None, None]
    if np.any(bright - dark < 10.0):
        return None
    f = np.clip((prof - dark) / (bright - dark), 0.0, 1.0)
    e = np.sum(1.0 - 0.5 * (f[..., :-1] + f[..., 1:]), axis=2) * 0.25 - w  # trapezoid rule
    return stations + e[..., None] * normal[:, None, :]


def _fit_lines(pts: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Total-least-squares lines through (4, k, 2) points: mean, direction, normal (4, 2), and
    the along-line coordinates (4, k) and residual standard deviations (4,) are returned as
    ``(mean, direction, t, sigma)``."""
    mean = pts.mean(axis=1)
    d = pts - mean[:, None]
    cov = np.einsum("eki,ekj->eij", d, d)
    direction = np.linalg.eigh(cov)[1][..., -1]
    normal = np.column_stack([-direction[:, 1], direction[:, 0]])
    t = np.einsum("eki,ei->ek", d, direction)
    r = np.einsum("eki,ei->ek", d, normal)
    sigma = np.sqrt(np.sum(r**2, axis=1) / max(pts.shape[1] - 2, 1))
    return mean, direction, t, sigma


def _intersect(mean: FloatArray, direction: FloatArray) -> FloatArray | None:
    """Corner i (4, 2) = edge i-1 meets edge i; None if two adjacent edges are parallel."""
    m0, d0 = np.roll(mean, 1, axis=0), np.roll(direction, 1, axis=0)
    det = d0[:, 0] * (-direction[:, 1]) + direction[:, 0] * d0[:, 1]
    if np.any(np.abs(det) < 1e-6):
        return None
    rhs = mean - m0
    t0 = (rhs[:, 0] * (-direction[:, 1]) + direction[:, 0] * rhs[:, 1]) / det
    return np.asarray(m0 + t0[:, None] * d0, dtype=float)


def _corner_covariance(
    corners: FloatArray, mean: FloatArray, direction: FloatArray, t: FloatArray, sigma: FloatArray
) -> FloatArray:
    """Covariance (8, 8) of the corners from the line parameters' (offset, angle) variances.

    A line j moved by d_o along its normal and turned by d_th about its mean point moves by
    d_o + s d_th at along-line coordinate s; corner i moves by N_i^-1 (shift of line i-1,
    shift of line i), N_i the two lines' normals as rows.
    """
    normal = np.column_stack([-direction[:, 1], direction[:, 0]])
    k = t.shape[1]
    var = np.column_stack([sigma**2 / k, sigma**2 / np.sum(t**2, axis=1)]).ravel()  # (8,)
    prev = (np.arange(4) - 1) % 4
    n0, n1 = normal[prev], normal  # (4, 2): the rows of N_i
    det = n0[:, 0] * n1[:, 1] - n0[:, 1] * n1[:, 0]
    col0 = np.column_stack([n1[:, 1], -n1[:, 0]]) / det[:, None]  # N_i^-1 [:, 0]
    col1 = np.column_stack([-n0[:, 1], n0[:, 0]]) / det[:, None]  # N_i^-1 [:, 1]
    s0 = np.einsum("ij,ij->i", direction[prev], corners - mean[prev])
    s1 = np.einsum("ij,ij->i", direction, corners - mean)
    g = np.zeros((4, 2, 4, 2))  # corner i, x/y; line j, offset/angle
    rows = np.arange(4)
    g[rows, :, prev, 0], g[rows, :, prev, 1] = col0, col0 * s0[:, None]
    g[rows, :, rows, 0], g[rows, :, rows, 1] = col1, col1 * s1[:, None]
    jac = g.reshape(8, 8)
    return np.asarray((jac * var) @ jac.T, dtype=float)


def refine_corners_edges(
    image: NDArray[np.uint8],
    corners: FloatArray,
    cells: int,
    calib: CameraCalibration | None = None,
    lut: NDArray[np.float32] | None = None,
    *,
    iterations: int = 2,
    max_line_rms: float = 0.5,
    max_shift_cells: float = 0.5,
) -> EdgeFit | None:
    """Marker corners as intersections of lines fitted to the four edges, with covariance.

    The detector's corner refinements all place corners slightly inwards (rig-notes: depth over-
    estimated by 0.5-3 %). Edge-line fitting in linear light is unbiased under symmetric blur;
    the grey levels are linearised first with ``lut`` (the camera's tone curve inverted,
    :func:`~softwrist.hardware.camera_effects.linearising_lut`), because a tone curve after
    blur makes the edge profile lopsided and moves every edge inwards. Edge points are
    undistorted with ``calib`` before the lines are fitted (straight lines in the pinhole
    image), and the fit is repeated from its own corners ``iterations`` times. A correction is
    kept whenever the edges support it: all four lines fit their points to ``max_line_rms``
    [px] RMS and no corner moves by more than ``max_shift_cells`` marker cells.

    Parameters
    ----------
    image : ndarray (H, W) or (H, W, 3), uint8
    corners : ndarray, shape (4, 2)
        Detected corners TL, TR, BR, BL [px, camera image].
    cells : int
        Marker cells across the black square including the border (markerSize + 2).
    calib : CameraCalibration, optional
        Lens distortion to remove (default: none).
    lut : ndarray (256,) float32, optional
        Linear light of every grey level (default: the grey levels are linear).

    Returns
    -------
    EdgeFit or None
        None if the edges are not clear or do not support a correction.
    """
    c0 = np.asarray(corners, dtype=float).reshape(4, 2)
    gray = to_gray(image)
    lens = calib if calib is not None and calib.has_distortion else None
    c = c0
    for _ in range(max(1, iterations)):
        pts = _edge_points(gray, lut, c, cells)
        if pts is None:
            return None
        if lens is not None:
            pts = undistort_pixels(pts.reshape(-1, 2), lens).reshape(pts.shape)
        mean, direction, t, sigma = _fit_lines(pts)
        ideal = _intersect(mean, direction)
        if ideal is None or not np.all(np.isfinite(ideal)):
            return None
        c = distort_pixels(ideal, lens) if lens is not None else ideal
    cell = float(np.min(np.hypot(*(np.roll(c0, -1, axis=0) - c0).T))) / cells
    shift = float(np.max(np.hypot(*(c - c0).T)))
    if ideal is None or float(sigma.max()) > max_line_rms or shift > max_shift_cells * cell:
        return None
    return EdgeFit(ideal, _corner_covariance(ideal, mean, direction, t, sigma), float(sigma.max()))


@dataclass(frozen=True)
class MarkerPose:
    """One IPPE solution: ``camera_T_marker`` and its RMS reprojection error [px]."""

    camera_T_marker: RigidTransform
    reproj_px: float


def marker_pose_candidates(
    corners: FloatArray, length: float, calib: CameraCalibration
) -> list[MarkerPose]:
    """Both IPPE branches for a square marker, best (lowest reprojection error) first.

    Parameters
    ----------
    corners : ndarray, shape (4, 2)
        Detected corners TL, TR, BR, BL [px].
    length : float
        Marker side length [m].
    calib : CameraCalibration
        Intrinsics and distortion.

    Returns
    -------
    list of MarkerPose
        One or two solutions (empty if solvePnP failed).
    """
    obj = marker_object_points(length).reshape(4, 1, 3)
    img = np.asarray(corners, dtype=float).reshape(4, 1, 2)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(
        obj, img, calib.camera_matrix, calib.dist_coeffs, flags=cv2.SOLVEPNP_IPPE_SQUARE
    )
    out = [
        MarkerPose(RigidTransform.from_rvec_tvec(rvecs[i], tvecs[i]), float(np.ravel(errs)[i]))
        for i in range(int(n))
        if np.all(np.isfinite(rvecs[i])) and float(np.ravel(tvecs[i])[2]) > 0
    ]
    return sorted(out, key=lambda p: p.reproj_px)


def average_transforms(transforms: list[RigidTransform]) -> RigidTransform:
    """Chordal mean: the rotation nearest to the mean of R (SVD), the mean of t.

    Parameters
    ----------
    transforms : list of RigidTransform
        At least one transform.
    """
    if not transforms:
        raise SolverError("average_transforms: no transforms to average")
    rs = np.stack([t.rotation for t in transforms])
    u, _, vt = np.linalg.svd(rs.mean(0))
    r = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = np.mean([t.translation for t in transforms], axis=0)
    return RigidTransform(m)


def _angle_between(a: RigidTransform, b: RigidTransform) -> float:
    """Rotation angle of a^-1 b [rad]."""
    c = (np.trace(a.rotation.T @ b.rotation) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


class BaseMarkerEstimator:
    """Calibrate ``camera_T_base`` from a fixed base marker seen over many frames.

    Each frame contributes both IPPE branches; :meth:`estimate` picks, per frame, the branch that
    agrees with the consensus rotation, rejects outliers and averages (chordal mean).

    Parameters
    ----------
    calib : CameraCalibration
        Intrinsics.
    length : float
        Side length of the base marker [m].
    base_T_marker : RigidTransform
        Pose of the base marker in the wrist base frame [m].
    max_angle : float
        Frames whose rotation differs from the consensus by more than this are rejected [rad].
    """

    def __init__(
        self,
        calib: CameraCalibration,
        length: float,
        base_T_marker: RigidTransform,
        max_angle: float = np.radians(3.0),
    ) -> None:
        self._calib = calib
        self._length = float(length)
        self._marker_T_base = base_T_marker.inverse()
        self._max_angle = float(max_angle)
        self._frames: list[list[MarkerPose]] = []

    @property
    def count(self) -> int:
        """Number of frames added so far."""
        return len(self._frames)

    def add(self, corners: FloatArray) -> None:
        """Add one detection of the base marker (corners (4, 2) [px])."""
        cands = marker_pose_candidates(corners, self._length, self._calib)
        if cands:
            self._frames.append(cands)

    def estimate(self) -> RigidTransform:
        """The averaged ``camera_T_base``; SolverError if fewer than 3 frames agree."""
        if not self._frames:
            raise SolverError("base marker: no detections to estimate the base from")
        chosen = [f[0].camera_T_marker for f in self._frames]
        for _ in range(3):
            mean = average_transforms(chosen)
            chosen = [
                min((c.camera_T_marker for c in f), key=lambda t: _angle_between(mean, t))
                for f in self._frames
            ]
        kept = [t for t in chosen if _angle_between(mean, t) <= self._max_angle]
        if len(kept) < 3:
            raise SolverError(
                f"base marker: only {len(kept)} of {len(chosen)} frames agree within "
                f"{np.degrees(self._max_angle):.1f} deg"
            )
        return average_transforms(kept) @ self._marker_T_base
