"""What a real camera does to the light between the scene and the 8-bit frame.

The synthetic renderer (:mod:`~softwrist.hardware.render`) draws the scene as linear
reflectance; these functions turn it into a camera frame, in the order a camera applies them:

1. uneven lighting: the irradiance is ``exposure * (1 - vignetting r^2) * (1 + gradient x)``,
   r the distance from the image centre over the half diagonal, x the column from the centre
   over the half width;
2. defocus: a uniform disc (pillbox) point-spread function of radius ``defocus_px`` [px];
3. the sensor: ``electrons ~ Poisson(full_well * irradiance) + Normal(0, read_noise_e)``,
   digitised as electrons / full_well, clipped to [0, 1];
4. the tone curve: sRGB (IEC 61966-2-1) or a plain power law ``v = x^(1/gamma)``, then 8 bits;
5. lossy compression: JPEG at ``jpeg_quality`` through OpenCV's encoder and decoder, or
   H.264 at constant rate factor ``h264_crf`` (libx264 through PyAV, the optional extra
   ``softwrist[video]``; this OpenCV build has no H.264 encoder). One frame is coded as an
   intra frame; :func:`h264_roundtrip` codes a sequence as one stream (inter frames).

Motion blur comes from the motion (the renderer averages sub-frames across the exposure).
The tracker undoes step 4 with :func:`linearising_lut` before it fits edges.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError

__all__ = [
    "TONE_CURVES",
    "CameraEffects",
    "apply_camera",
    "encode_tone",
    "h264_roundtrip",
    "linearising_lut",
    "pillbox_kernel",
    "sensor_readout",
]

FloatArray = NDArray[np.float64]
#: Tone curve names; a number ("2.2") is a power law with that gamma.
TONE_CURVES = ("srgb", "linear")


def _check_tone(tone: str) -> float | None:
    """None for a named curve, the gamma of a power law, or ConfigError."""
    if tone in TONE_CURVES:
        return None
    try:
        g = float(tone)
    except ValueError:
        raise ConfigError(f"tone curve must be 'srgb', 'linear' or a gamma, got {tone!r}") from None
    if not 0.2 <= g <= 5.0:
        raise ConfigError(f"tone curve gamma must be in [0.2, 5], got {g:g}")
    return g


def encode_tone(x: FloatArray, tone: str = "srgb") -> FloatArray:
    """Linear light x in [0, 1] -> encoded value in [0, 1] (same shape).

    ``"srgb"``: 12.92 x for x <= 0.0031308, else 1.055 x^(1/2.4) - 0.055; ``"linear"``: x;
    a number g: x^(1/g).
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    g = _check_tone(tone)
    if tone == "linear":
        return x
    if g is not None:
        return np.asarray(x ** (1.0 / g), dtype=float)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)


def linearising_lut(tone: str = "srgb") -> NDArray[np.float32]:
    """The linear light (scaled to [0, 255]) of every 8-bit code under ``tone``, shape (256,).

    Exact inverse of :func:`encode_tone` at the code values (decoded in closed form).
    """
    v = np.arange(256) / 255.0
    g = _check_tone(tone)
    if tone == "linear":
        lin = v
    elif g is not None:
        lin = v**g
    else:
        lin = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return np.asarray(255.0 * lin, dtype=np.float32)


def pillbox_kernel(radius: float) -> NDArray[np.float32]:
    """A normalised uniform-disc kernel of ``radius`` [px], its edge pixels area-weighted."""
    r = float(radius)
    n = int(np.ceil(r)) + 1
    s = 8  # sub-samples per pixel side for the coverage of the rim
    o = (np.arange(s) + 0.5) / s - 0.5
    ax = np.arange(-n, n + 1)
    xx = (ax[:, None, None, None] + o[None, None, :, None]) ** 2
    yy = (ax[None, :, None, None] + o[None, None, None, :]) ** 2
    cover = np.mean(xx + yy <= r * r, axis=(2, 3))
    k = cover / cover.sum()
    return np.asarray(k, dtype=np.float32)


@dataclass(frozen=True)
class CameraEffects:
    """The camera between scene and frame (see the module docstring for the model).

    Parameters
    ----------
    tone : str
        ``"srgb"``, ``"linear"`` or a gamma as text (e.g. ``"2.2"``).
    exposure : float
        Irradiance of a white (reflectance 1) surface at the image centre, as a fraction of
        the sensor's full scale [-], in (0, 2].
    full_well : float
        Electrons at full scale [e-]; the Poisson (shot) noise follows from it (0: no noise).
    read_noise_e : float
        Read noise standard deviation [e-].
    defocus_px : float
        Radius of the defocus disc [px] (0: in focus).
    vignetting : float
        Relative irradiance loss at the image corners [-], in [0, 1).
    gradient : float
        Relative irradiance change from the image centre to the right edge [-], in (-1, 1).
    jpeg_quality : int
        JPEG quality 1..100 (0: no compression).
    h264_crf : int
        H.264 constant rate factor 1..51 (0: none; 23 is libx264's default, a webcam stream
        at about 1-2 Mbit/s at 640x480, 30 Hz); not together with ``jpeg_quality``.
    """

    tone: str = "srgb"
    exposure: float = 0.9
    full_well: float = 4000.0
    read_noise_e: float = 5.0
    defocus_px: float = 0.0
    vignetting: float = 0.0
    gradient: float = 0.0
    jpeg_quality: int = 0
    h264_crf: int = 0

    def __post_init__(self) -> None:
        _check_tone(self.tone)
        if not 0 < self.exposure <= 2 or self.full_well < 0 or self.read_noise_e < 0:
            raise ConfigError("exposure must be in (0, 2], full_well and read_noise_e >= 0")
        if not 0 <= self.defocus_px <= 50:
            raise ConfigError(f"defocus_px must be in [0, 50] px, got {self.defocus_px}")
        if not 0 <= self.vignetting < 1 or not -1 < self.gradient < 1:
            raise ConfigError("vignetting must be in [0, 1) and gradient in (-1, 1)")
        if not 0 <= int(self.jpeg_quality) <= 100:
            raise ConfigError(f"jpeg_quality must be 0..100, got {self.jpeg_quality}")
        if not 0 <= int(self.h264_crf) <= 51:
            raise ConfigError(f"h264_crf must be 0..51, got {self.h264_crf}")
        if self.h264_crf > 0 and self.jpeg_quality > 0:
            raise ConfigError("choose one compression: jpeg_quality or h264_crf, not both")


def _illumination(shape: tuple[int, int], fx: CameraEffects) -> FloatArray:
    h, w = shape
    x = (np.arange(w) - 0.5 * (w - 1)) / (0.5 * w)
    y = (np.arange(h) - 0.5 * (h - 1)) / (0.5 * h)
    r2 = (x[None, :] ** 2 + y[:, None] ** 2) / 2.0
    return fx.exposure * (1.0 - fx.vignetting * r2) * (1.0 + fx.gradient * x[None, :])


def sensor_readout(
    irradiance: FloatArray, fx: CameraEffects, rng: np.random.Generator | None
) -> FloatArray:
    """Photon (Poisson) and read (Gaussian) noise on irradiance [full scale], clipped to [0, 1]."""
    e = np.clip(np.asarray(irradiance, dtype=float), 0.0, None)
    if fx.full_well <= 0:
        return np.clip(e, 0.0, 1.0)
    if rng is None:
        raise ConfigError("camera effects with noise (full_well > 0) need a numpy Generator")
    electrons = rng.poisson(e * fx.full_well).astype(float)
    if fx.read_noise_e > 0:
        electrons += rng.normal(0.0, fx.read_noise_e, e.shape)
    return np.clip(electrons / fx.full_well, 0.0, 1.0)


def apply_camera(
    reflectance: FloatArray, fx: CameraEffects, rng: np.random.Generator | None
) -> NDArray[np.uint8]:
    """A camera frame (H, W) uint8 from the scene's linear reflectance (H, W) in [0, 1]."""
    light = np.asarray(reflectance, dtype=float) * _illumination(reflectance.shape[:2], fx)
    if fx.defocus_px > 0:
        k = pillbox_kernel(fx.defocus_px)
        light = np.asarray(cv2.filter2D(light, -1, k, borderType=cv2.BORDER_REFLECT), float)
    signal = sensor_readout(light, fx, rng)
    out = np.clip(np.round(255.0 * encode_tone(signal, fx.tone)), 0, 255).astype(np.uint8)
    if fx.jpeg_quality > 0:
        ok, buf = cv2.imencode(".jpg", out, [cv2.IMWRITE_JPEG_QUALITY, int(fx.jpeg_quality)])
        if not ok:
            raise ConfigError("OpenCV cannot encode JPEG")
        out = np.asarray(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), dtype=np.uint8)
    if fx.h264_crf > 0:
        out = h264_roundtrip([out], fx.h264_crf)[0]
    return out


def h264_roundtrip(
    frames: list[NDArray[np.uint8]], crf: int = 23, preset: str = "veryfast", fps: int = 30
) -> list[NDArray[np.uint8]]:
    """Grey frames (H, W) uint8 coded as one H.264 stream (yuv420p, libx264) and decoded.

    Parameters
    ----------
    frames : list of ndarray (H, W) uint8
        The sequence, all of one even size.
    crf : int
        Constant rate factor 1..51 (lower: better).
    preset : str
        libx264 speed preset.
    fps : int
        Frame rate the stream is coded for [Hz].

    Returns
    -------
    list of ndarray (H, W) uint8
        The decoded frames, in order.
    """
    try:
        import av  # optional extra: softwrist[video]
    except ImportError:
        raise ConfigError("H.264 needs PyAV: pip install 'softwrist[video]'") from None
    h, w = frames[0].shape
    if h % 2 or w % 2 or any(f.shape != (h, w) for f in frames):
        raise ConfigError(f"H.264 frames must share one even size, got {frames[0].shape} first")
    buf = io.BytesIO()
    with av.open(buf, "w", format="h264") as out:
        stream = out.add_stream("libx264", rate=fps)
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.options = {"crf": str(int(crf)), "preset": preset}
        for f in frames:
            out.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(f), "gray")))
        out.mux(stream.encode(None))
    buf.seek(0)
    with av.open(buf, "r", format="h264") as inp:
        decoded = [
            np.asarray(fr.to_ndarray(format="gray"), dtype=np.uint8) for fr in inp.decode(video=0)
        ]
    if len(decoded) != len(frames):
        raise ConfigError(f"H.264: {len(frames)} frames coded, {len(decoded)} decoded")
    return decoded
