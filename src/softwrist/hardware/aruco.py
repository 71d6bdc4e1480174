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

The corners refined from the marker's edges are :mod:`.marker_edges` (importable from here).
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
    marker_object_points,
)
from softwrist.hardware.marker_edges import EdgeFit, refine_corners_edges, to_gray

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
