"""Synthetic camera frames of the tip marker on a bent wrist, at a known (alpha, gamma).

The frame is drawn at ``supersample`` times the resolution and box-averaged down (rig-notes
"Markers": this matches the analytic projected marker area to about 0.02 %):

1. a plain background and, optionally, the backbone P(s) (docs/model.md 2.2) as a thick dark line;
2. the marker image (with a white quiet zone) warped by the homography that maps its corners to
   their pinhole projections, ``q = s p + (s - 1) / 2`` in super-sampled pixels for OpenCV pixel
   coordinates p (pixel centres at integers);
3. box-average down; then lens distortion (by remapping, if the calibration has any), Gaussian
   blur and Gaussian noise from a generator the caller passes in.

Used by the tests and the benchmark, and by users to check a setup (``softwrist render``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
    marker_object_points,
)
from softwrist.model.kinematics import backbone_points_from_arc, tip_pose_from_arc

__all__ = ["RenderSettings", "marker_texture", "projected_marker_corners", "render_frame"]

UInt8Image = NDArray[np.uint8]
FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RenderSettings:
    """Appearance of a synthetic frame.

    Parameters
    ----------
    blur_sigma_px : float
        Gaussian blur standard deviation [px] (0: none).
    noise_std : float
        Additive Gaussian noise standard deviation [grey levels of 255] (0: none).
    background : int
        Background grey level [0, 255].
    backbone_level : int
        Grey level of the backbone line [0, 255].
    backbone_diameter : float
        Drawn backbone thickness [m] (0: no backbone).
    quiet_zone_bits : float
        Width of the white margin around the marker, in marker cells.
    supersample : int
        Super-sampling factor (>= 1).
    """

    blur_sigma_px: float = 0.0
    noise_std: float = 0.0
    background: int = 150
    backbone_level: int = 60
    backbone_diameter: float = 0.008
    quiet_zone_bits: float = 1.0
    supersample: int = 4

    def __post_init__(self) -> None:
        if self.blur_sigma_px < 0 or self.noise_std < 0 or self.backbone_diameter < 0:
            raise ConfigError("blur_sigma_px, noise_std and backbone_diameter must be >= 0")
        if not (0 <= self.background <= 255 and 0 <= self.backbone_level <= 255):
            raise ConfigError("grey levels must be in [0, 255]")
        if self.supersample < 1 or self.quiet_zone_bits < 0:
            raise ConfigError("supersample must be >= 1 and quiet_zone_bits >= 0")


def marker_texture(
    marker: MarkerConfig, cell_px: int = 40, quiet_zone_bits: float = 1.0
) -> UInt8Image:
    """The marker image with a white quiet zone, shape (S, S) uint8; S = cells * cell_px."""
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, marker.dictionary))
    cells = dictionary.markerSize + 2
    img = cv2.aruco.generateImageMarker(dictionary, int(marker.marker_id), cells * cell_px, None, 1)
    pad = round(quiet_zone_bits * cell_px)
    out = cv2.copyMakeBorder(img, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=255)
    return np.asarray(out, dtype=np.uint8)


def _marker_in_camera(
    alpha: float, gamma: float, camera_T_base: RigidTransform, marker: MarkerConfig, length: float
) -> FloatArray:
    """camera_T_marker (4, 4) for the wrist bent to (alpha, gamma)."""
    base_T_tip = tip_pose_from_arc(alpha, gamma, length)
    return camera_T_base.matrix @ base_T_tip @ marker.tip_T_marker.matrix


def projected_marker_corners(
    alpha: float,
    gamma: float,
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    marker: MarkerConfig,
    length: float,
    scale: float = 1.0,
) -> FloatArray:
    """Ideal pinhole pixels (4, 2) of the marker corners (TL, TR, BR, BL), no distortion.

    ``scale`` enlarges the square about its centre (e.g. to include the quiet zone).
    """
    t = _marker_in_camera(alpha, gamma, camera_T_base, marker, length)
    obj = marker_object_points(marker.length * scale)
    pc = obj @ t[:3, :3].T + t[:3, 3]
    if np.any(pc[:, 2] <= 1e-6):
        raise ConfigError("the marker is behind the camera for this pose and base transform")
    uvw = pc @ calib.camera_matrix.T
    return uvw[:, :2] / uvw[:, 2:3]


def _draw_backbone(
    canvas: UInt8Image,
    alpha: float,
    gamma: float,
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    length: float,
    settings: RenderSettings,
) -> None:
    s = settings.supersample
    pts = backbone_points_from_arc(alpha, gamma, np.linspace(0, length, 24), length)
    pc = camera_T_base.apply(pts)
    if np.any(pc[:, 2] <= 1e-3):
        return
    uvw = pc @ calib.camera_matrix.T
    q = s * uvw[:, :2] / uvw[:, 2:3] + 0.5 * (s - 1)
    thick = settings.backbone_diameter * calib.camera_matrix[0, 0] * s / float(np.mean(pc[:, 2]))
    shift = 4  # fixed-point bits for sub-pixel line drawing
    poly = np.round(q * (1 << shift)).astype(np.int32).reshape(-1, 1, 2)
    cv2.polylines(
        canvas,
        [poly],
        False,
        int(settings.backbone_level),
        max(1, round(thick)),
        cv2.LINE_AA,
        shift,
    )


def _draw_marker(canvas: UInt8Image, texture: UInt8Image, corners_px: FloatArray, s: int) -> None:
    """Warp ``texture`` so that its outer corners land on ``corners_px`` (4, 2) [low-res px]."""
    q = s * corners_px + 0.5 * (s - 1)
    n = texture.shape[0]
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
    h_img, w_img = canvas.shape
    x0, y0 = np.maximum(np.floor(q.min(0)).astype(int) - 2, 0)
    x1 = min(int(np.ceil(q[:, 0].max())) + 3, w_img)
    y1 = min(int(np.ceil(q[:, 1].max())) + 3, h_img)
    if x1 <= x0 or y1 <= y0:
        return
    hom = cv2.getPerspectiveTransform(src.astype(np.float32), (q - [x0, y0]).astype(np.float32))
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(texture, hom, size, flags=cv2.INTER_LINEAR)
    mask = cv2.warpPerspective(np.full_like(texture, 255), hom, size, flags=cv2.INTER_LINEAR)
    roi = canvas[y0:y1, x0:x1].astype(np.float32)
    m = mask.astype(np.float32) / 255.0
    canvas[y0:y1, x0:x1] = np.round(roi * (1 - m) + warped.astype(np.float32) * m).astype(np.uint8)


def _distort(image: NDArray[np.float32], calib: CameraCalibration) -> NDArray[np.float32]:
    """Resample an ideal pinhole image into the distorted camera image."""
    w, h = calib.image_size
    grid = np.stack(np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)), -1)
    k = calib.camera_matrix
    ideal = cv2.undistortPoints(grid.reshape(-1, 1, 2), k, calib.dist_coeffs, P=k)
    maps = ideal.reshape(h, w, 2).astype(np.float32)
    out = cv2.remap(image, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderValue=0)
    return np.asarray(out, dtype=np.float32)


def render_frame(
    alpha: float,
    gamma: float,
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    marker: MarkerConfig,
    length: float = 0.075,
    settings: RenderSettings | None = None,
    rng: np.random.Generator | None = None,
    *,
    draw_marker: bool = True,
    texture: UInt8Image | None = None,
) -> UInt8Image:
    """Render one grey camera frame of the tip marker with the wrist bent to (alpha, gamma).

    Parameters
    ----------
    alpha, gamma : float
        Bending angle and bending-plane azimuth [rad].
    calib : CameraCalibration
        Intrinsics; the image has shape (height, width).
    camera_T_base : RigidTransform
        Base frame in the camera frame [m].
    marker : MarkerConfig
        Marker dictionary, id, side length [m] and tip_T_marker.
    length : float
        Wrist section length l [m].
    settings : RenderSettings, optional
        Blur, noise and appearance (default: sharp and noise-free).
    rng : numpy.random.Generator, optional
        Required when ``settings.noise_std > 0``.
    draw_marker : bool
        False renders an occluded marker (background and backbone only).
    texture : ndarray (S, S) uint8, optional
        A replacement marker image covering exactly the marker's black square (no quiet zone).

    Returns
    -------
    ndarray, shape (height, width), uint8
    """
    st = settings if settings is not None else RenderSettings()
    if st.noise_std > 0 and rng is None:
        raise ConfigError("render_frame: noise_std > 0 needs a numpy Generator (rng)")
    s = st.supersample
    w, h = calib.image_size
    canvas = np.full((h * s, w * s), st.background, dtype=np.uint8)
    if st.backbone_diameter > 0:
        _draw_backbone(canvas, alpha, gamma, calib, camera_T_base, length, st)
    if draw_marker:
        tex = texture if texture is not None else marker_texture(marker, 40, st.quiet_zone_bits)
        cells = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, marker.dictionary)).markerSize
        scale = 1.0 if texture is not None else 1.0 + 2 * st.quiet_zone_bits / (cells + 2)
        t = _marker_in_camera(alpha, gamma, camera_T_base, marker, length)
        if t[:3, 2] @ t[:3, 3] < 0:  # the printed face points towards the camera
            corners = projected_marker_corners(
                alpha, gamma, calib, camera_T_base, marker, length, scale
            )
            _draw_marker(canvas, tex, corners, s)
    image = canvas.astype(np.float32)
    if s > 1:
        image = np.asarray(cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA), np.float32)
    if calib.has_distortion:
        image = _distort(image, calib)
    out = image.astype(np.float64)
    if st.blur_sigma_px > 0:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), st.blur_sigma_px), dtype=np.float64)
    if st.noise_std > 0 and rng is not None:
        out = out + rng.normal(0.0, st.noise_std, out.shape)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)
