"""Camera intrinsics, rigid transforms and marker settings, with their file loaders.

Conventions (units m, rad, px):

* Pixel coordinates follow OpenCV: the centre of pixel (column u, row v) is at (u, v).
* The camera frame has +x right, +y down, +z along the optical axis.
* ``camera_T_base`` maps base-frame points to camera-frame points, ``p_c = T p_b``; likewise
  ``tip_T_marker`` maps marker-frame points to tip-frame points.
* The marker frame has its origin at the marker centre, +z out of the printed face, and the
  detector's first corner at (-L/2, +L/2, 0) (corner order: top-left, top-right, bottom-right,
  bottom-left; rig-notes "Markers").

Files are OpenCV ``FileStorage`` YAML/XML (as ``cv2.FileStorage`` writes them, so real OpenCV
calibration files load) or JSON with the same keys. Every problem raises
:class:`~softwrist.errors.ConfigError` with a one-line message naming the file.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.camera_effects import linearising_lut

__all__ = [
    "CameraCalibration",
    "MarkerConfig",
    "RigidTransform",
    "default_base_path",
    "default_camera_path",
    "default_marker_path",
    "distort_pixels",
    "load_calibration",
    "load_marker_config",
    "load_transform",
    "look_at",
    "marker_object_points",
    "project_points",
    "read_config_file",
    "save_calibration",
    "undistort_pixels",
]

FloatArray = NDArray[np.float64]
_DIST_LENGTHS = (4, 5, 8, 12, 14)
#: Largest image side [px] (8K video) and focal length [px] a calibration may give.
MAX_IMAGE_PX = 8192
MAX_FOCAL_PX = 1e6
#: Farthest a transform of a bench rig may reach [m].
MAX_DISTANCE_M = 100.0
_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_EYE3 = np.eye(3)


def _frozen_array(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """A read-only float copy of ``value`` with the given shape, all finite, or ConfigError."""
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr.sum()):
        raise ConfigError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class CameraCalibration:
    """Pinhole camera with OpenCV distortion.

    Parameters
    ----------
    camera_matrix : ndarray, shape (3, 3)
        ``K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` [px]; fx, fy > 0.
    dist_coeffs : ndarray, shape (n,)
        OpenCV distortion ``(k1, k2, p1, p2[, k3, ...])`` with n in {4, 5, 8, 12, 14} [-].
    image_size : tuple of int
        ``(width, height)`` [px].
    tone : str or None
        The camera's tone curve as ``softwrist calibrate camera`` measured it (``"srgb"``,
        ``"linear"`` or a gamma as text; :mod:`~softwrist.hardware.tone_fit`), which the
        tracker undoes; None: not measured.
    """

    camera_matrix: FloatArray
    dist_coeffs: FloatArray
    image_size: tuple[int, int]
    tone: str | None = None

    def __post_init__(self) -> None:
        if self.tone is not None:
            linearising_lut(self.tone)  # validates the curve
        k = _frozen_array(self.camera_matrix, (3, 3), "camera_matrix")
        d = np.array(self.dist_coeffs, dtype=float).ravel()
        if d.size not in _DIST_LENGTHS or not np.all(np.isfinite(d)):
            raise ConfigError(
                f"distortion_coefficients must be {_DIST_LENGTHS} finite values, got {d.tolist()}"
            )
        d.setflags(write=False)
        if k[0, 0] <= 0 or k[1, 1] <= 0 or not np.allclose(k[2], [0, 0, 1]) or k[1, 0] != 0:
            raise ConfigError(
                f"camera_matrix must be [[fx,s,cx],[0,fy,cy],[0,0,1]], fx,fy > 0, got {k.tolist()}"
            )
        if max(k[0, 0], k[1, 1]) > MAX_FOCAL_PX or np.max(np.abs(k[:2, 1:])) > MAX_FOCAL_PX:
            raise ConfigError(
                f"camera_matrix entries must be at most {MAX_FOCAL_PX:g} px, got {k.tolist()}"
            )
        w, h = (int(v) for v in self.image_size)
        if w <= 0 or h <= 0 or (w, h) != tuple(self.image_size):
            raise ConfigError(f"image size must be two positive integers, got {self.image_size}")
        if max(w, h) > MAX_IMAGE_PX:
            raise ConfigError(
                f"image_width x image_height = {w} x {h} px is out of range; allowed up to "
                f"{MAX_IMAGE_PX} x {MAX_IMAGE_PX} px"
            )
        object.__setattr__(self, "camera_matrix", k)
        object.__setattr__(self, "dist_coeffs", d)
        object.__setattr__(self, "image_size", (w, h))

    @property
    def has_distortion(self) -> bool:
        """True if any distortion coefficient is non-zero."""
        return bool(np.any(self.dist_coeffs != 0))


@dataclass(frozen=True)
class RigidTransform:
    """A proper rigid transform ``T = [[R, t], [0, 1]]`` (R orthonormal, det R = +1; t in m).

    Parameters
    ----------
    matrix : ndarray, shape (4, 4)
        Homogeneous matrix; validated to 1e-6.
    """

    matrix: FloatArray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        m = _frozen_array(self.matrix, (4, 4), "transform")
        r = m[:3, :3]
        if float(np.max(np.abs(m[3] - _LAST_ROW))) > 1e-9:
            raise ConfigError(f"transform last row must be [0, 0, 0, 1], got {m[3].tolist()}")
        if float(np.max(np.abs(r.T @ r - _EYE3))) > 1e-6 or np.linalg.det(r) < 0:
            raise ConfigError(
                f"transform rotation must be orthonormal with det +1, got {r.tolist()}"
            )
        object.__setattr__(self, "matrix", m)

    @classmethod
    def from_rvec_tvec(cls, rvec: ArrayLike, tvec: ArrayLike) -> RigidTransform:
        """From an OpenCV rotation vector (3,) [rad] and translation (3,) [m]."""
        m = np.eye(4)
        m[:3, :3] = cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))[0]
        m[:3, 3] = np.asarray(tvec, dtype=float).ravel()
        return cls(m)

    @property
    def rotation(self) -> FloatArray:
        """R, shape (3, 3)."""
        return self.matrix[:3, :3]

    @property
    def translation(self) -> FloatArray:
        """t [m], shape (3,)."""
        return self.matrix[:3, 3]

    def inverse(self) -> RigidTransform:
        """``T^-1 = [[R^T, -R^T t], [0, 1]]``."""
        m = np.eye(4)
        m[:3, :3] = self.rotation.T
        m[:3, 3] = -self.rotation.T @ self.translation
        return RigidTransform(m)

    def __matmul__(self, other: RigidTransform) -> RigidTransform:
        return RigidTransform(self.matrix @ other.matrix)

    def apply(self, points: ArrayLike) -> FloatArray:
        """Transform points, shape (..., 3) -> (..., 3) [m]."""
        p = np.asarray(points, dtype=float)
        return p @ self.rotation.T + self.translation


def _check_dictionary(name: str) -> int:
    """Number of markers in the predefined ArUco dictionary ``name`` (ConfigError if unknown)."""
    code = getattr(cv2.aruco, name, None) if name.startswith("DICT_") else None
    if not isinstance(code, int):
        raise ConfigError(f"marker dictionary {name!r} is not a cv2.aruco DICT_* name")
    return int(cv2.aruco.getPredefinedDictionary(code).bytesList.shape[0])


@dataclass(frozen=True)
class MarkerConfig:
    """The tracked ArUco marker.

    Parameters
    ----------
    dictionary : str
        Predefined dictionary name, e.g. ``"DICT_4X4_50"``.
    marker_id : int
        Marker id, 0 <= id < dictionary size.
    length : float
        Side length of the black square [m], in (0, 1].
    tip_T_marker : RigidTransform
        Pose of the marker frame in the wrist tip frame [m].
    """

    dictionary: str = "DICT_4X4_50"
    marker_id: int = 0
    length: float = 0.025
    tip_T_marker: RigidTransform = field(default_factory=RigidTransform)

    def __post_init__(self) -> None:
        size = _check_dictionary(self.dictionary)
        if not 0 <= int(self.marker_id) < size or int(self.marker_id) != self.marker_id:
            raise ConfigError(f"marker id must be an integer in [0, {size}), got {self.marker_id}")
        if not 0 < float(self.length) <= 1.0:
            raise ConfigError(f"marker length must be in (0, 1] m, got {self.length}")


def look_at(eye: ArrayLike, target: ArrayLike, up: ArrayLike = (0.0, 0.0, 1.0)) -> RigidTransform:
    """``camera_T_world`` of a camera at ``eye`` looking at ``target`` (both (3,) [m], world).

    The optical axis (+z) points from eye to target; ``up`` (world, (3,)) appears upwards in the
    image (camera -y). ConfigError if up is parallel to the optical axis.
    """
    e = np.asarray(eye, dtype=float)
    z = np.asarray(target, dtype=float) - e
    z = z / np.linalg.norm(z)
    u = np.asarray(up, dtype=float)
    y = -(u - (u @ z) * z)
    if np.linalg.norm(y) < 1e-9:
        raise ConfigError("look_at: up is parallel to the viewing direction")
    y = y / np.linalg.norm(y)
    r = np.stack([np.cross(y, z), y, z])
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = -r @ e
    return RigidTransform(m)


def marker_object_points(length: float) -> FloatArray:
    """Marker corners in the marker frame, detector order (TL, TR, BR, BL) [m], shape (4, 3)."""
    h = 0.5 * length
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def project_points(points_camera: ArrayLike, calib: CameraCalibration) -> FloatArray:
    """Project camera-frame points (N, 3) [m] to pixels (N, 2) with distortion (cv2)."""
    p = np.asarray(points_camera, dtype=float).reshape(-1, 1, 3)
    zero = np.zeros(3)
    px, _ = cv2.projectPoints(p, zero, zero, calib.camera_matrix, calib.dist_coeffs)
    return np.asarray(px, dtype=float).reshape(-1, 2)


def undistort_pixels(pixels: ArrayLike, calib: CameraCalibration) -> FloatArray:
    """Remove lens distortion: pixels (N, 2) -> ideal pinhole pixels (N, 2) of the same K."""
    p = np.asarray(pixels, dtype=float).reshape(-1, 2)
    if not calib.has_distortion:
        return p.copy()
    k = calib.camera_matrix
    out = cv2.undistortPoints(p.reshape(-1, 1, 2), k, calib.dist_coeffs, P=k)
    return np.asarray(out, dtype=float).reshape(-1, 2)


def distort_pixels(pixels: ArrayLike, calib: CameraCalibration) -> FloatArray:
    """Add lens distortion: ideal pinhole pixels (N, 2) -> camera pixels (N, 2)."""
    p = np.asarray(pixels, dtype=float).reshape(-1, 2)
    if not calib.has_distortion:
        return p.copy()
    k = calib.camera_matrix
    y = (p[:, 1] - k[1, 2]) / k[1, 1]
    x = (p[:, 0] - k[0, 2] - k[0, 1] * y) / k[0, 0]
    return project_points(np.column_stack([x, y, np.ones_like(x)]), calib)


# --------------------------------------------------------------------------------- file I/O


def read_config_file(path: str | Path) -> dict[str, Any]:
    """Read a FileStorage YAML/XML or JSON file into a dict of numbers / arrays / strings.

    Top-level keys map to floats, strings, lists, nested dicts or ndarrays (opencv-matrix).
    ConfigError (one line, naming the file) if it is missing or unreadable.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: file not found")
    if p.suffix.lower() == ".json":
        try:
            data = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"{p}: not valid JSON ({str(exc).splitlines()[0]})") from None
        if not isinstance(data, dict):
            raise ConfigError(f"{p}: top level must be an object")
        return data
    try:
        fs = cv2.FileStorage(str(p), cv2.FileStorage_READ)
    except (cv2.error, SystemError):  # OpenCV raises SystemError for some parse errors
        raise ConfigError(f"{p}: not a valid OpenCV FileStorage YAML/XML file") from None
    try:
        if not fs.isOpened():
            raise ConfigError(f"{p}: cannot be opened as an OpenCV FileStorage file")
        return {key: _read_node(fs.getNode(key)) for key in fs.root().keys()}
    except (cv2.error, SystemError):
        raise ConfigError(f"{p}: unreadable OpenCV FileStorage content") from None
    finally:
        fs.release()


def _read_node(node: cv2.FileNode) -> Any:
    """A FileStorage node as a Python value (matrices as ndarrays)."""
    if node.isMap():
        if "data" in node.keys():
            return node.mat()
        return {key: _read_node(node.getNode(key)) for key in node.keys()}
    if node.isString():
        return node.string()
    if node.isSeq():
        return [_read_node(node.at(i)) for i in range(node.size())]
    if node.isInt() or node.isReal():
        return node.real()
    return None


def _field(data: dict[str, Any], key: str, path: str | Path) -> Any:
    if key not in data:
        raise ConfigError(f"{path}: missing field {key!r}")
    return data[key]


def _as_array(value: Any, shape: tuple[int, ...], key: str, path: str | Path) -> FloatArray:
    try:
        arr = np.asarray(value, dtype=float)
        return arr.reshape(shape) if shape != (-1,) else arr.ravel()
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: field {key!r} must be numbers of shape {shape}") from None


def _pixels(data: dict[str, Any], key: str, path: str | Path) -> int:
    """An image size field: a whole number of pixels, 1..MAX_IMAGE_PX."""
    v = _field(data, key, path)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v != int(v):
        raise ConfigError(f"{path}: {key} = {v!r} must be a whole number of pixels")
    if not 1 <= v <= MAX_IMAGE_PX:
        raise ConfigError(f"{path}: {key} = {v:g} px is out of range 1..{MAX_IMAGE_PX} px")
    return int(v)


def load_calibration(path: str | Path) -> CameraCalibration:
    """Load an OpenCV-style calibration (camera_matrix, distortion_coefficients, image_width,
    image_height, optionally the measured tone_curve) from FileStorage YAML/XML or JSON;
    ConfigError with a one-line message."""
    data = read_config_file(path)
    k = _as_array(_field(data, "camera_matrix", path), (3, 3), "camera_matrix", path)
    d = _as_array(_field(data, "distortion_coefficients", path), (-1,), "dist", path)
    size = [_pixels(data, key, path) for key in ("image_width", "image_height")]
    tone = data.get("tone_curve")
    try:
        return CameraCalibration(k, d, (size[0], size[1]), None if tone is None else str(tone))
    except (ConfigError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None


def save_calibration(path: str | Path, calib: CameraCalibration) -> None:
    """Write ``calib`` with cv2.FileStorage (YAML or XML by suffix) in the OpenCV layout."""
    fs = cv2.FileStorage(str(path), cv2.FileStorage_WRITE)
    try:
        fs.write("image_width", int(calib.image_size[0]))
        fs.write("image_height", int(calib.image_size[1]))
        fs.write("camera_matrix", np.array(calib.camera_matrix))
        fs.write("distortion_coefficients", np.array(calib.dist_coeffs).reshape(1, -1))
        if calib.tone is not None:
            fs.write("tone_curve", calib.tone)
    finally:
        fs.release()


def _transform(data: dict[str, Any], key: str, path: str | Path) -> RigidTransform:
    m = _as_array(_field(data, key, path), (4, 4), key, path)
    try:
        t = RigidTransform(m)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {key}: {exc}") from None
    if float(np.max(np.abs(t.translation))) > MAX_DISTANCE_M:
        raise ConfigError(
            f"{path}: {key}: the translation {t.translation.tolist()} m is out of range; "
            f"allowed up to {MAX_DISTANCE_M:g} m along each axis"
        )
    return t


def load_transform(path: str | Path, key: str = "camera_T_base") -> RigidTransform:
    """Load the 4x4 transform ``key`` from a YAML/XML/JSON file.

    If ``key`` is absent but its inverse is stored (``base_T_camera`` for ``camera_T_base``:
    names read ``target_T_source``), the inverse is returned. A ``camera_T_*`` transform must
    put its origin in front of the camera (z > 0 in the camera frame).
    """
    data = read_config_file(path)
    if key not in data and "_T_" in key:
        a, b = key.split("_T_", 1)
        if f"{b}_T_{a}" in data:
            return _in_front(_transform(data, f"{b}_T_{a}", path).inverse(), key, path)
    return _in_front(_transform(data, key, path), key, path)


def _in_front(t: RigidTransform, key: str, path: str | Path) -> RigidTransform:
    """``t``; a ``camera_T_*`` whose origin is not in front of the camera (z <= 0: behind it,
    where no marker on the wrist can ever be seen) raises ConfigError."""
    if key.startswith("camera_T_") and not t.translation[2] > 0.0:
        raise ConfigError(
            f"{path}: {key} puts the {key[9:]} origin at z = {t.translation[2]:.4g} m, behind "
            "the camera (its optical axis is +z: z must be > 0)"
        )
    return t


def load_marker_config(path: str | Path) -> MarkerConfig:
    """Load a marker config (dictionary, marker_id, marker_length [m], tip_T_marker 4x4)."""
    data = read_config_file(path)
    marker_id = data.get("marker_id", 0)
    if (
        isinstance(marker_id, bool)
        or not isinstance(marker_id, int | float)
        or not (math.isfinite(marker_id) and marker_id == int(marker_id))
    ):
        raise ConfigError(f"{path}: marker id = {marker_id!r} must be an integer")
    try:
        return MarkerConfig(
            dictionary=str(data.get("dictionary", "DICT_4X4_50")),
            marker_id=int(marker_id),
            length=float(data.get("marker_length", 0.025)),
            tip_T_marker=_transform(data, "tip_T_marker", path),
        )
    except (ConfigError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _data_path(name: str) -> Path:
    return Path(str(resources.files("softwrist").joinpath("data", name)))


def default_camera_path() -> Path:
    """The packaged example calibration: 640x480, fx = fy = 615 px, no distortion."""
    return _data_path("camera_640x480.yaml")


def default_base_path() -> Path:
    """The packaged example camera-to-base transform: a side view at 0.3 m."""
    return _data_path("base_side_0p3m.yaml")


def default_marker_path() -> Path:
    """The packaged example marker: DICT_4X4_50 id 0, 25 mm, on the hand beyond the tip."""
    return _data_path("marker_hand.yaml")
