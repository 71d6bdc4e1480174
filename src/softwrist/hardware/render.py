"""Synthetic camera frames of the tip marker on a bent wrist, at a known (alpha, gamma).

The frame is drawn at ``supersample`` times the resolution and box-averaged down (rig-notes
"Markers": this matches the analytic projected marker area to about 0.02 %):

1. a plain background and, optionally, the backbone P(s) (docs/model.md 2.2) as a thick dark line;
2. the marker image (with a white quiet zone) warped by the homography that maps its corners to
   their pinhole projections, ``q = s p + (s - 1) / 2`` in super-sampled pixels for OpenCV pixel
   coordinates p (pixel centres at integers);
3. box-average down (with motion, the average of ``motion_samples`` sub-frames spread across
   the exposure: motion blur from the motion itself); then lens distortion (by remapping, if
   the calibration has any);
4. either the plain path (Gaussian blur, the tone curve, additive Gaussian noise) or, with
   ``RenderSettings.camera``, a camera's pipeline (:mod:`~softwrist.hardware.camera_effects`:
   uneven lighting, defocus, Poisson and read noise, tone curve, JPEG).

The canvas holds linear reflectance (255 = white paper), so the anti-aliased edges and the
box average are averages of light, as on a sensor. An optional cluttered background (a smooth
random texture and other markers of the same dictionary) is static for a given ``clutter_seed``.

Used by the tests and the benchmark, and by users to check a setup (``softwrist render``). The
marker's texture, projection and warp are :mod:`.render_marker`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.hardware.camera_effects import CameraEffects, apply_camera, encode_tone
from softwrist.hardware.camera_model import (
    CameraCalibration,
    MarkerConfig,
    RigidTransform,
)
from softwrist.hardware.render_marker import (
    blit_marker,
    marker_homography,
    marker_in_camera,
    marker_texture,
    paste_texture,
    projected_marker_corners,
)
from softwrist.model.kinematics import backbone_points_from_arc

__all__ = [
    "RenderSettings",
    "marker_homography",
    "marker_texture",
    "projected_marker_corners",
    "render_depth",
    "render_frame",
]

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
    tone : str
        Tone curve of the plain path (``"srgb"``, ``"linear"`` or a gamma as text); the
        camera path uses ``camera.tone``.
    camera : CameraEffects, optional
        A camera's pipeline instead of the plain blur / noise / tone path.
    motion_samples : int
        Sub-frames averaged across the exposure when the pose moves (>= 1).
    clutter_markers : int
        Other markers of the dictionary drawn in the background (0: plain background).
    clutter_seed : int
        Seed of the background clutter (the same seed gives the same static background).
    """

    blur_sigma_px: float = 0.0
    noise_std: float = 0.0
    background: int = 150
    backbone_level: int = 60
    backbone_diameter: float = 0.008
    quiet_zone_bits: float = 1.0
    supersample: int = 4
    tone: str = "srgb"
    camera: CameraEffects | None = None
    motion_samples: int = 5
    clutter_markers: int = 0
    clutter_seed: int = 0

    def __post_init__(self) -> None:
        encode_tone(np.zeros(1), self.tone)  # validates the name
        if self.motion_samples < 1 or not 0 <= self.clutter_markers <= 40:
            raise ConfigError("motion_samples must be >= 1 and clutter_markers in 0..40")
        if self.blur_sigma_px < 0 or self.noise_std < 0 or self.backbone_diameter < 0:
            raise ConfigError("blur_sigma_px, noise_std and backbone_diameter must be >= 0")
        if not (0 <= self.background <= 255 and 0 <= self.backbone_level <= 255):
            raise ConfigError("grey levels must be in [0, 255]")
        if self.supersample < 1 or self.quiet_zone_bits < 0:
            raise ConfigError("supersample must be >= 1 and quiet_zone_bits >= 0")


def _draw_backbone(
    canvas: UInt8Image,
    alpha: float,
    gamma: float,
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    length: float,
    settings: RenderSettings,
    origin: FloatArray,
) -> None:
    """Draw the backbone; ``origin`` (2,) is the canvas's top-left pixel in the frame [px]."""
    s = settings.supersample
    pts = backbone_points_from_arc(alpha, gamma, np.linspace(0, length, 24), length)
    pc = camera_T_base.apply(pts)
    if np.any(pc[:, 2] <= 1e-3):
        return
    uvw = pc @ calib.camera_matrix.T
    q = s * (uvw[:, :2] / uvw[:, 2:3] - origin) + 0.5 * (s - 1)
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


def _moving_box(
    poses: list[tuple[float, float]],
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    marker: MarkerConfig,
    length: float,
    scale: float,
) -> tuple[int, int, int, int]:
    """Frame pixels (x0, y0, x1, y1) that the backbone and marker touch at any of ``poses``."""
    pts = []
    for a, g in poses:
        bb = camera_T_base.apply(backbone_points_from_arc(a, g, np.linspace(0, length, 24), length))
        bb = bb[bb[:, 2] > 1e-3]
        uvw = bb @ calib.camera_matrix.T
        pts.append(uvw[:, :2] / uvw[:, 2:3])
        try:
            pts.append(projected_marker_corners(a, g, calib, camera_T_base, marker, length, scale))
        except ConfigError:  # behind the camera: not drawn
            pass
    q = np.concatenate(pts) if pts else np.zeros((1, 2))
    w, h = calib.image_size
    margin = 12
    x0, y0 = (int(v) for v in np.clip(np.floor(q.min(0)) - margin, 0, [w, h]))
    x1, y1 = (int(v) for v in np.clip(np.ceil(q.max(0)) + margin, 0, [w, h]))
    return x0, y0, max(x1, x0), max(y1, y0)


def _background(
    shape: tuple[int, int], st: RenderSettings, marker: MarkerConfig, keep_out: FloatArray | None
) -> UInt8Image:
    """The super-sampled background: plain, or a static clutter of texture and other markers.

    Clutter markers whose bounding box meets the box ``keep_out`` (corners (n, 2), canvas px,
    enlarged by a quarter) are left out: the hand carrying the tip marker hides them.
    """
    canvas = np.full(shape, st.background, dtype=np.uint8)
    if st.clutter_markers == 0:
        return canvas
    rng = np.random.default_rng(st.clutter_seed)
    h, w = shape
    coarse = rng.uniform(-60.0, 60.0, (12, 16)).astype(np.float32) + st.background
    texture = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    canvas = np.asarray(np.clip(texture, 10, 245), dtype=np.uint8)
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, marker.dictionary))
    n_ids = int(dictionary.bytesList.shape[0])
    others = [i for i in range(n_ids) if i != marker.marker_id]
    for k in range(st.clutter_markers):
        side = rng.uniform(0.04, 0.12) * w
        centre = rng.uniform([0, 0], [w, h])
        angle = rng.uniform(0, 2 * np.pi)
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        sq = 0.5 * side * np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])
        q = centre + sq @ rot.T * rng.uniform(0.8, 1.0, (4, 1))  # slightly in perspective
        if keep_out is not None:
            lo, hi = keep_out.min(0), keep_out.max(0)
            pad = 0.25 * (hi - lo)
            if np.all(q.max(0) >= lo - pad) and np.all(q.min(0) <= hi + pad):
                continue
        tex = marker_texture(replace(marker, marker_id=others[k % len(others)]), 20, 0.5)
        paste_texture(canvas, tex, q)
    return canvas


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
    motion: tuple[float, float] = (0.0, 0.0),
) -> UInt8Image:
    """Render one grey camera frame of the tip marker with the wrist bent to (alpha, gamma).

    Parameters
    ----------
    alpha, gamma : float
        Bending angle and bending-plane azimuth at mid-exposure [rad].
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
        Required when the frame has noise.
    draw_marker : bool
        False renders an occluded marker (background and backbone only).
    texture : ndarray (S, S) uint8, optional
        A replacement marker image covering exactly the marker's black square (no quiet zone).
    motion : tuple of float
        Change (d_alpha, d_gamma) [rad] of the pose during the exposure: the frame is the
        mean of ``settings.motion_samples`` sub-frames from (alpha, gamma) - motion / 2 to
        (alpha, gamma) + motion / 2.

    Returns
    -------
    ndarray, shape (height, width), uint8
    """
    st = settings if settings is not None else RenderSettings()
    noisy = st.noise_std > 0 if st.camera is None else st.camera.full_well > 0
    if noisy and rng is None:
        raise ConfigError("render_frame: a frame with noise needs a numpy Generator (rng)")
    s = st.supersample
    w, h = calib.image_size
    cells = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, marker.dictionary)).markerSize
    scale = 1.0 if texture is not None else 1.0 + 2 * st.quiet_zone_bits / (cells + 2)
    tex = texture
    if tex is None:
        # a texture at the canvas's own scale: a bilinear warp of a hard edge by about 1:1 is
        # area coverage; downscaled, it point-samples the edge (0.13 px bias at supersample 2)
        try:
            q = projected_marker_corners(alpha, gamma, calib, camera_T_base, marker, length)
            side = float(np.max(np.hypot(*(np.roll(q, -1, axis=0) - q).T)))
            cell_px = int(np.clip(round(s * side / (cells + 2)), 4, 80))
        except ConfigError:
            cell_px = 40
        tex = marker_texture(marker, cell_px, st.quiet_zone_bits)
    keep_out = None
    if st.clutter_markers > 0 and draw_marker:
        ends = [(alpha + f * motion[0], gamma + f * motion[1]) for f in (-0.5, 0.5)]
        keep_out = s * np.concatenate(
            [projected_marker_corners(a, g, calib, camera_T_base, marker, length, scale)
             for a, g in ends]
        )  # fmt: skip
    background = _background((h * s, w * s), st, marker, keep_out)
    moving = motion[0] != 0 or motion[1] != 0
    n_sub = st.motion_samples if moving else 1
    fracs = [(k + 0.5) / n_sub - 0.5 if n_sub > 1 else 0.0 for k in range(n_sub)]
    poses = [(alpha + f * motion[0], gamma + f * motion[1]) for f in fracs]
    image = np.asarray(
        cv2.resize(background.astype(np.float32), (w, h), interpolation=cv2.INTER_AREA)
        if s > 1
        else background.astype(np.float32),
        dtype=np.float32,
    )
    # only the box the moving parts touch is drawn per sub-frame and box-averaged down
    x0, y0, x1, y1 = _moving_box(poses, calib, camera_T_base, marker, length, scale)
    origin = np.array([x0, y0], dtype=float)
    acc = np.zeros((y1 - y0, x1 - x0), dtype=np.float32)
    for a, g in poses if acc.size else []:
        canvas = background[y0 * s : y1 * s, x0 * s : x1 * s].copy()
        if st.backbone_diameter > 0:
            _draw_backbone(canvas, a, g, calib, camera_T_base, length, st, origin)
        t = marker_in_camera(a, g, camera_T_base, marker, length)
        if draw_marker and t[:3, 2] @ t[:3, 3] < 0:  # the printed face points towards the camera
            corners = projected_marker_corners(a, g, calib, camera_T_base, marker, length, scale)
            blit_marker(canvas, tex, corners, s, origin)
        sub = canvas.astype(np.float32)
        if s > 1:
            sub = np.asarray(cv2.resize(sub, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA))
        acc += np.asarray(sub, dtype=np.float32) / n_sub
    if acc.size:
        image[y0:y1, x0:x1] = acc
    if calib.has_distortion:
        image = _distort(image, calib)
    out = image.astype(np.float64)
    if st.camera is not None:
        return apply_camera(0.04 + 0.9 * out / 255.0, st.camera, rng)  # ink 4 %, paper 94 %
    if st.blur_sigma_px > 0:
        out = np.asarray(cv2.GaussianBlur(out, (0, 0), st.blur_sigma_px), dtype=np.float64)
    out = 255.0 * encode_tone(out / 255.0, st.tone)
    if st.noise_std > 0 and rng is not None:  # in grey levels of the output
        out = out + rng.normal(0.0, st.noise_std, out.shape)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def render_depth(
    alpha: float,
    gamma: float,
    calib: CameraCalibration,
    camera_T_base: RigidTransform,
    marker: MarkerConfig,
    length: float = 0.075,
    rng: np.random.Generator | None = None,
    *,
    noise_per_m: float = 0.005,
    unit_m: float = 1e-4,
    scale: float = 8 / 6,
) -> NDArray[np.float32]:
    """A depth image registered to the camera (same K and distortion) of the marker's plate.

    Each pixel's ray (the ideal pinhole ray of its undistorted position) meets the plane of
    the marker; pixels whose hit lies on the printed square enlarged by ``scale`` (the quiet
    zone) get its depth z [m], the rest NaN (no return). Noise of a stereo depth camera:
    ``z + Normal(0, (noise_per_m z^2)^2)`` (RealSense-like: 0.005 /m gives 0.45 mm at
    0.3 m), independent per pixel, then quantised to ``unit_m``.

    Returns
    -------
    ndarray, shape (height, width), float32
    """
    if noise_per_m > 0 and rng is None:
        raise ConfigError("render_depth: depth noise needs a numpy Generator (rng)")
    w, h = calib.image_size
    t = marker_in_camera(alpha, gamma, camera_T_base, marker, length)
    q = projected_marker_corners(alpha, gamma, calib, camera_T_base, marker, length, scale)
    out = np.full((h, w), np.nan, dtype=np.float32)
    lo = np.clip(np.floor(q.min(0)) - 4, 0, [w, h]).astype(int)
    hi = np.clip(np.ceil(q.max(0)) + 5, 0, [w, h]).astype(int)
    if np.any(hi <= lo):
        return out
    ys, xs = np.mgrid[lo[1] : hi[1], lo[0] : hi[0]]
    pix = np.column_stack([xs.ravel(), ys.ravel()]).astype(float)
    if calib.has_distortion:
        k = calib.camera_matrix
        pix = cv2.undistortPoints(pix.reshape(-1, 1, 2), k, calib.dist_coeffs, P=k).reshape(-1, 2)
    rays = np.column_stack([pix, np.ones(len(pix))]) @ np.linalg.inv(calib.camera_matrix).T
    normal, centre = t[:3, 2], t[:3, 3]
    z = (normal @ centre) / (rays @ normal)  # the ray's z component is 1
    local = (rays * z[:, None] - centre) @ t[:3, :2]  # marker-frame (x, y) of the hit [m]
    inside = np.all(np.abs(local) <= 0.5 * marker.length * scale, axis=1) & (z > 0)
    if noise_per_m > 0 and rng is not None:
        z = z + rng.normal(0.0, 1.0, z.shape) * noise_per_m * z**2
    if unit_m > 0:
        z = np.round(z / unit_m) * unit_m
    block = np.where(inside, z, np.nan).reshape(ys.shape).astype(np.float32)
    out[lo[1] : hi[1], lo[0] : hi[0]] = block
    return out
