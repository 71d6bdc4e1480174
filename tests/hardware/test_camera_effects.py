"""The camera pipeline against its formulas: sRGB curve, photon and read noise, defocus disc."""

from __future__ import annotations

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.hardware.camera_effects import (
    CameraEffects,
    apply_camera,
    encode_tone,
    h264_roundtrip,
    linearising_lut,
    pillbox_kernel,
    sensor_readout,
)
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.render import RenderSettings, render_frame


def test_srgb_curve_matches_iec_61966() -> None:
    # IEC 61966-2-1 reference values: 0.5 linear -> 0.7354, 0.18 -> 0.4614, 0.002 -> 0.02584
    x = np.array([0.0, 0.002, 0.0031308, 0.18, 0.5, 1.0])
    v = encode_tone(x, "srgb")
    np.testing.assert_allclose(v, [0.0, 0.025840, 0.040450, 0.461356, 0.735357, 1.0], atol=2e-6)
    assert encode_tone(np.array([0.25]), "2.0")[0] == pytest.approx(0.5)
    lut = linearising_lut("srgb")
    codes = np.round(255 * encode_tone(lut / 255.0, "srgb"))
    np.testing.assert_array_equal(codes, np.arange(256))  # exact inverse at every code
    with pytest.raises(ConfigError, match="tone curve"):
        encode_tone(x, "log")


def test_sensor_noise_is_poisson_plus_read_noise() -> None:
    fx = CameraEffects(full_well=1000.0, read_noise_e=8.0)
    rng = np.random.default_rng(5)
    for level in (0.05, 0.3, 0.7):
        e = sensor_readout(np.full(200_000, level), fx, rng) * fx.full_well
        var = level * fx.full_well + fx.read_noise_e**2  # Poisson variance = mean
        assert abs(e.mean() - level * fx.full_well) < 4 * np.sqrt(var / e.size)
        assert abs(e.var() / var - 1) < 0.02  # the sample variance's sd is 0.3 % here
    with pytest.raises(ConfigError, match="Generator"):
        sensor_readout(np.zeros(3), fx, None)


def test_pillbox_kernel_is_a_disc() -> None:
    k = pillbox_kernel(2.5).astype(float)
    assert k.sum() == pytest.approx(1.0)
    n = k.shape[0] // 2
    ax = np.arange(-n, n + 1)
    r2 = ax[:, None] ** 2 + ax[None, :] ** 2
    assert np.all(k[r2 <= 1.5**2] == k[n, n]) and np.all(k[r2 >= 3.3**2] == 0)
    # second moment of a uniform disc: E[x^2] = R^2 / 4 (to the pixel sampling)
    assert float(np.sum(k * ax[:, None] ** 2)) == pytest.approx(2.5**2 / 4, rel=0.05)


def test_camera_frame_levels_and_jpeg() -> None:
    flat = np.full((64, 64), 0.5)
    clean = apply_camera(flat, CameraEffects(full_well=0.0, exposure=1.0), None)
    assert np.all(clean == round(255 * 0.735357))  # sRGB of 0.5
    rng = np.random.default_rng(2)
    fx = CameraEffects(exposure=1.0, jpeg_quality=70, vignetting=0.4)
    img = apply_camera(flat, fx, rng)
    assert img.dtype == np.uint8 and img.shape == (64, 64)
    assert img[32, 32] > img[0, 0]  # vignetting darkens the corners


def test_clutter_is_static_and_motion_blurs_along_the_motion() -> None:
    calib = load_calibration(default_camera_path())
    base = load_transform(default_base_path())
    marker = load_marker_config(default_marker_path())
    st = RenderSettings(clutter_markers=6, clutter_seed=3, tone="linear", supersample=2)
    a = render_frame(0.3, 1.0, calib, base, marker, settings=st)
    b = render_frame(0.4, 1.0, calib, base, marker, settings=st)
    assert np.mean(a[:60] == b[:60]) > 0.9 and np.std(a.astype(float)) > 20  # same clutter
    # a blurred frame is the mean of the sharp sub-frames (linear tone: exact up to rounding)
    st1 = RenderSettings(tone="linear", supersample=2, motion_samples=2)
    m = render_frame(0.3, 1.0, calib, base, marker, settings=st1, motion=(0.1, 0.0))
    s0 = render_frame(0.275, 1.0, calib, base, marker, settings=st1).astype(float)
    s1 = render_frame(0.325, 1.0, calib, base, marker, settings=st1).astype(float)
    assert np.max(np.abs(m - 0.5 * (s0 + s1))) <= 1.0


def test_h264_roundtrip_is_lossy_and_bounded() -> None:
    """libx264 through PyAV: a smooth frame comes back close but not equal; quality falls
    with the rate factor; a sequence keeps its length and order."""
    pytest.importorskip("av")
    y, x = np.mgrid[0:96, 0:128]
    smooth = np.clip(60 + 0.8 * x + 0.5 * y, 0, 255).astype(np.uint8)
    smooth[30:60, 40:80] = 20  # a dark square with sharp edges
    fine, coarse = (h264_roundtrip([smooth], crf)[0] for crf in (10, 40))
    err_fine = np.abs(fine.astype(int) - smooth).mean()
    err_coarse = np.abs(coarse.astype(int) - smooth).mean()
    assert fine.shape == smooth.shape and fine.dtype == np.uint8
    assert 0 < err_fine < 1.5 < err_coarse < 8
    seq = [np.roll(smooth, 2 * k, axis=1) for k in range(6)]
    out = h264_roundtrip(seq, 23)
    assert len(out) == 6
    assert all(np.abs(o.astype(int) - s).mean() < 3 for o, s in zip(out, seq, strict=True))
    with pytest.raises(ConfigError, match="even size"):
        h264_roundtrip([smooth[:95]], 23)


def test_one_compression_at_a_time() -> None:
    with pytest.raises(ConfigError, match="one compression"):
        CameraEffects(jpeg_quality=70, h264_crf=23)
    with pytest.raises(ConfigError, match="h264_crf"):
        CameraEffects(h264_crf=60)
