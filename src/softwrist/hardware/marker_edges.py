"""Marker corners from lines fitted to its four edges, with their covariance.

OpenCV's corner refinements place corners slightly inward (rig-notes "Markers": depth
over-estimated 0.5-3 %); fitting a line to each edge's sub-pixel gradient points along the
marker's sides and intersecting neighbouring lines does not, and the scatter of the edge points
gives each corner a covariance (:func:`refine_corners_edges`, :class:`EdgeFit`). Re-exported by
:mod:`.aruco`.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.camera_model import (
    CameraCalibration,
    distort_pixels,
    undistort_pixels,
)

__all__ = ["EdgeFit", "refine_corners_edges", "to_gray"]

FloatArray = NDArray[np.float64]


def to_gray(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """A grey uint8 image (H, W) from a grey (H, W), BGR (H, W, 3) or BGRA (H, W, 4) image."""
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), dtype=np.uint8)
    if image.ndim == 3 and image.shape[2] == 4:
        return np.asarray(cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY), dtype=np.uint8)
    raise ConfigError(f"image must be (H, W), (H, W, 3) or (H, W, 4), got shape {image.shape}")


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
