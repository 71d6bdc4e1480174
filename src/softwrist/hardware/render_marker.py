"""The tip marker in a synthetic frame: its texture, its projected corners, the warp that draws it.

The marker image (with a white quiet zone) is warped by the homography that maps its outer
corners to their pinhole projections (:func:`projected_marker_corners`), ``q = s p + (s - 1) /
2`` in the pixels of a canvas super-sampled ``s`` times, for OpenCV pixel coordinates p (pixel
centres at integers). :mod:`.render` composes the frame; the public names are importable from
there too.
"""

from __future__ import annotations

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
from softwrist.model.kinematics import tip_pose_from_arc

__all__ = [
    "blit_marker",
    "marker_homography",
    "marker_in_camera",
    "marker_texture",
    "paste_texture",
    "projected_marker_corners",
]

UInt8Image = NDArray[np.uint8]
FloatArray = NDArray[np.float64]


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


def marker_in_camera(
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
    t = marker_in_camera(alpha, gamma, camera_T_base, marker, length)
    obj = marker_object_points(marker.length * scale)
    pc = obj @ t[:3, :3].T + t[:3, 3]
    if np.any(pc[:, 2] <= 1e-6):
        raise ConfigError("the marker is behind the camera for this pose and base transform")
    uvw = pc @ calib.camera_matrix.T
    return uvw[:, :2] / uvw[:, 2:3]


def marker_homography(src: FloatArray, dst: FloatArray) -> FloatArray:
    """The 3x3 homography H (float64, H[2, 2] = 1) with ``H [src_i, 1] ~ [dst_i, 1]``, i = 1..4.

    Solved directly (8x8 linear system) in double precision; OpenCV's
    ``getPerspectiveTransform`` rounds its points to float32 (1e-4 px at 2560 px).
    """
    a = np.zeros((8, 8))
    b = np.asarray(dst, dtype=float).reshape(8)
    for i, ((x, y), (u, v)) in enumerate(zip(src, dst, strict=True)):
        a[2 * i] = [x, y, 1, 0, 0, 0, -u * x, -u * y]
        a[2 * i + 1] = [0, 0, 0, x, y, 1, -v * x, -v * y]
    return np.append(np.linalg.solve(a, b), 1.0).reshape(3, 3)


def paste_texture(canvas: UInt8Image, texture: UInt8Image, q: FloatArray) -> None:
    """Warp ``texture`` so that its outer corners land on ``q`` (4, 2) [canvas px]."""
    n = texture.shape[0]
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]])
    h_img, w_img = canvas.shape
    x0, y0 = np.maximum(np.floor(q.min(0)).astype(int) - 2, 0)
    x1 = min(int(np.ceil(q[:, 0].max())) + 3, w_img)
    y1 = min(int(np.ceil(q[:, 1].max())) + 3, h_img)
    if x1 <= x0 or y1 <= y0:
        return
    hom = marker_homography(src, q - [x0, y0])
    size = (x1 - x0, y1 - y0)
    warped = cv2.warpPerspective(texture, hom, size, flags=cv2.INTER_LINEAR)
    mask = cv2.warpPerspective(np.full_like(texture, 255), hom, size, flags=cv2.INTER_LINEAR)
    roi = canvas[y0:y1, x0:x1].astype(np.float32)
    m = mask.astype(np.float32) / 255.0
    canvas[y0:y1, x0:x1] = np.round(roi * (1 - m) + warped.astype(np.float32) * m).astype(np.uint8)


def blit_marker(
    canvas: UInt8Image, texture: UInt8Image, corners_px: FloatArray, s: int, origin: FloatArray
) -> None:
    """Warp ``texture`` so that its outer corners land on ``corners_px`` (4, 2) [frame px];
    ``origin`` (2,) is the canvas's top-left pixel in the frame [px]."""
    paste_texture(canvas, texture, s * (corners_px - origin) + 0.5 * (s - 1))
