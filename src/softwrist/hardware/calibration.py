"""Camera and base calibration from image folders (OpenCV), in the formats the rig reads.

* Intrinsics: a chessboard of ``cols x rows`` inner corners and square side ``square`` [m] seen
  from several poses; corners found with ``cv2.findChessboardCornersSB`` (sub-pixel accurate),
  then ``cv2.calibrateCamera``. Written with
  :func:`~softwrist.hardware.camera_model.save_calibration` (the ``--calib`` format).
* Base transform: a fixed ArUco marker at a known pose ``base_T_marker`` in the wrist base frame,
  detected in every frame and averaged by
  :class:`~softwrist.hardware.aruco.BaseMarkerEstimator`. Written as ``camera_T_base`` (the
  ``--base`` format, :func:`~softwrist.hardware.camera_model.load_transform`).

Every user error (no images, unreadable file, no board found, too few views, unwritable output)
is a one-line :class:`~softwrist.errors.ConfigError`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError, SolverError
from softwrist.hardware.aruco import BaseMarkerEstimator, detect_markers, make_detector
from softwrist.hardware.camera_model import CameraCalibration, RigidTransform

__all__ = [
    "IMAGE_SUFFIXES",
    "IntrinsicsResult",
    "calibrate_intrinsics",
    "chessboard_points",
    "estimate_base",
    "image_files",
    "read_gray",
    "save_transform",
]

FloatArray = NDArray[np.float64]

#: Image file suffixes read from a folder (lower case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")

#: Fewest chessboard views accepted for an intrinsic calibration.
MIN_VIEWS = 3


def image_files(folder: str | Path) -> list[Path]:
    """The image files of ``folder``, sorted by name; ConfigError if there are none."""
    p = Path(folder)
    if not p.is_dir():
        raise ConfigError(f"{p}: not a folder of images")
    files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise ConfigError(f"{p}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def read_gray(path: Path) -> NDArray[np.uint8]:
    """A grey image; ConfigError if the file cannot be decoded."""
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ConfigError(f"{path}: cannot read as an image")
    return np.asarray(img, dtype=np.uint8)


def chessboard_points(pattern: tuple[int, int], square: float) -> FloatArray:
    """Board coordinates of the inner corners [m], shape (cols * rows, 3), z = 0, in OpenCV's
    row-major detection order."""
    cols, rows = pattern
    grid = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square
    return np.column_stack([grid, np.zeros(len(grid))]).astype(np.float64)


@dataclass(frozen=True)
class IntrinsicsResult:
    """Outcome of :func:`calibrate_intrinsics`.

    Attributes
    ----------
    calibration : CameraCalibration
        Camera matrix [px], distortion (k1 k2 p1 p2 k3), image size.
    rms_px : float
        RMS reprojection error over all used corners [px].
    used, skipped : tuple of Path
        Images whose board was found, and those where it was not.
    """

    calibration: CameraCalibration
    rms_px: float
    used: tuple[Path, ...]
    skipped: tuple[Path, ...]


def calibrate_intrinsics(
    files: Sequence[Path], pattern: tuple[int, int], square: float, fix_k3: bool = True
) -> IntrinsicsResult:
    """Calibrate a camera from chessboard images (module docstring).

    Parameters
    ----------
    files : sequence of Path
        Images of the board, all of one size.
    pattern : (int, int)
        Inner corners per row and per column (cols, rows), each >= 2.
    square : float
        Side of one square [m] (> 0).
    fix_k3 : bool
        Keep k3 = 0 (recommended for ordinary lenses and few views).
    """
    if min(pattern) < 2:
        raise ConfigError(f"chessboard pattern {pattern[0]}x{pattern[1]}: need >= 2x2 corners")
    if not square > 0:
        raise ConfigError(f"chessboard square = {square:g} m must be > 0")
    obj = chessboard_points(pattern, square).astype(np.float32)
    size: tuple[int, int] | None = None
    views, used, skipped = [], [], []
    for f in files:
        gray = read_gray(f)
        if size is None:
            size = (gray.shape[1], gray.shape[0])
        elif (gray.shape[1], gray.shape[0]) != size:
            raise ConfigError(
                f"{f}: image size {gray.shape[1]}x{gray.shape[0]} differs from {size}"
            )
        ok, corners = cv2.findChessboardCornersSB(gray, pattern, flags=cv2.CALIB_CB_ACCURACY)
        if ok:
            views.append(np.asarray(corners, dtype=np.float32).reshape(-1, 1, 2))
            used.append(f)
        else:
            skipped.append(f)
    if len(views) < MIN_VIEWS or size is None:
        raise ConfigError(
            f"chessboard {pattern[0]}x{pattern[1]} found in {len(views)} of {len(files)} images; "
            f"need >= {MIN_VIEWS}"
        )
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, k, dist, _, _ = cv2.calibrateCamera(
        [obj] * len(views), views, size, None, None, flags=flags
    )
    calib = CameraCalibration(
        np.asarray(k, dtype=float), np.asarray(dist, dtype=np.float64).ravel()[:5], size
    )
    return IntrinsicsResult(calib, float(rms), tuple(used), tuple(skipped))


def estimate_base(
    files: Sequence[Path],
    calib: CameraCalibration,
    dictionary: str,
    marker_id: int,
    marker_length: float,
    base_T_marker: RigidTransform,
) -> tuple[RigidTransform, int]:
    """``camera_T_base`` averaged over the frames that show the base marker, and their count.

    Raises
    ------
    ConfigError
        If the marker is seen in fewer than 3 frames, or the frames do not agree.
    """
    if not marker_length > 0:
        raise ConfigError(f"marker length = {marker_length:g} m must be > 0")
    detector = make_detector(dictionary)
    est = BaseMarkerEstimator(calib, marker_length, base_T_marker)
    for f in files:
        corners = detect_markers(detector, read_gray(f)).get(int(marker_id))
        if corners is not None:
            est.add(corners)
    if est.count < 3:
        raise ConfigError(
            f"base marker {dictionary} id {marker_id} found in {est.count} of {len(files)} "
            "images; need >= 3"
        )
    try:
        return est.estimate(), est.count
    except SolverError as exc:
        raise ConfigError(str(exc)) from None


def save_transform(path: str | Path, transform: RigidTransform, key: str = "camera_T_base") -> None:
    """Write a 4x4 transform as an OpenCV FileStorage YAML/XML file (read by ``load_transform``)."""
    p = Path(path)
    if not p.parent.is_dir():
        raise ConfigError(f"{p}: cannot write: directory {p.parent} does not exist")
    fs = cv2.FileStorage(str(p), cv2.FileStorage_WRITE)
    if not fs.isOpened():
        raise ConfigError(f"{p}: cannot write")
    try:
        fs.write(key, np.array(transform.matrix))
    finally:
        fs.release()
