"""Frames that do not fit the observer's settings are warned of, once; frames that do are not."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest

from softwrist.control.command import Frame
from softwrist.control.disturbance_observer import DelayedESO, ObserverSettings
from softwrist.control.frame_check import FrameCheck
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.errors import MismatchWarning
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.plant import CCPlant, Drive
from softwrist.simulation.rig import ideal_preset

M0, K, DT = 3.6e-3, 1.4, 1e-3


def _static(noise_std: float, window: int) -> DelayedESO:
    """A static observer (30 Hz camera, bare wrist) without smoothing or latency: its estimate
    after each predict is the plan itself."""
    s = ObserverSettings(noise_std=noise_std, latency_s=0.0, smoothing_s=0.0, stiffness_gain=0.0)
    obs = DelayedESO(s, M0, 400.0, 0.0, DT)
    assert not obs.dynamic
    obs.frame_check = FrameCheck(noise_std, s.rate_hz, window=window)
    return obs


def _feed(obs: DelayedESO, sigma: float, n: int, rng: np.random.Generator, every: int = 33) -> None:
    """n frames of white noise ``sigma`` [rad] about a plan at rest, one per ``every`` periods."""
    plan = np.zeros(2)
    k = 0
    for _ in range(n):
        obs.correct(k * DT, k * DT, rng.normal(0.0, sigma, 2), plan, plan)
        for _ in range(every):
            obs.predict(k * DT, plan)
            k += 1


def test_variance_ratio_of_frames_that_fit_is_the_closed_form() -> None:
    """Static gain g read as the Kalman gain of the prior p = g R / (1 - g): S = R / (1 - g).
    The estimate after predict is the plan, so the innovation is the frame's noise alone and
    nu^T S^-1 nu = (1 - g) chi2(2): the ratio is 1 - g, and nothing is warned of."""
    obs = _static(1e-3, window=2000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", MismatchWarning)
        _feed(obs, 1e-3, 2000, np.random.default_rng(3))
    g = obs.settings.static_gain
    assert obs.frame_check.variance_ratio == pytest.approx(1 - g, rel=0.1)
    assert obs.frame_check.innovation_std == pytest.approx(1e-3, rel=0.05)
    assert obs.frame_check.interval_ratio == pytest.approx(33 * DT * 30.0, rel=1e-9)


def test_noisier_frames_warn_once_with_the_noise_to_set() -> None:
    """Frames 10x noisier than assumed: the ratio is 100 (1 - g); one warning in four blocks,
    naming the setting and about the frames' noise."""
    obs = _static(1e-4, window=500)
    with pytest.warns(MismatchWarning, match="noise_std about") as record:
        _feed(obs, 1e-3, 2000, np.random.default_rng(4))
    assert len(record) == 1
    said = re.search(r"noise_std about ([0-9.e-]+) rad", str(record[0].message))
    assert said is not None and float(said.group(1)) == pytest.approx(1e-3, rel=0.1)
    assert obs.frame_check.variance_ratio == pytest.approx(100 * (1 - 0.4), rel=0.15)


def test_frames_at_another_rate_warn_once() -> None:
    """A 30 Hz design fed a frame every 3 ms (333 Hz): one rate warning."""
    obs = _static(1e-3, window=30)
    with pytest.warns(MismatchWarning, match="arrive at 333 Hz") as record:
        _feed(obs, 1e-3, 300, np.random.default_rng(5), every=3)
    assert [str(r.message).count("30 Hz") for r in record] == [1]


def _run(rig: object, every: int, seconds: float = 1.0) -> float:
    """The default design on the nominal wrist, fed frames of 1 mrad noise every ``every``
    periods: RMSE [rad] of the true curvature against the reference."""
    wrist = WristParams()
    ctrl = make_controller("robust", wrist, rig=rig)  # type: ignore[arg-type]
    path = LinePath(Reference(kind="quintic", target=np.radians(35.0), duration=0.8))
    plant, rng = CCPlant(wrist), np.random.default_rng(6)
    ctrl.reset(path)
    sq, n = 0.0, round(seconds / ctrl.Ts)
    for k in range(n):
        t = k * ctrl.Ts
        frame = Frame(t, plant.state()[:2] + rng.normal(0.0, 1e-3, 2)) if k % every == 0 else None
        plant.step(t, ctrl.Ts, Drive(tensions=ctrl.update(t, frame).tensions))
        sq += float(np.sum((plant.state()[:2] - path(t + ctrl.Ts)[0][0]) ** 2))
    return float(np.sqrt(sq / n))


def test_a_design_for_an_exact_sensor_fed_a_camera_warns() -> None:
    """``ideal_preset`` asks for an exact sensor (1e-5 rad assumed): 1 mrad frames warn."""
    with pytest.warns(MismatchWarning, match="camera noise 1e-05 rad"):
        _run(ideal_preset(), every=1, seconds=0.2)


def test_default_design_fed_its_frames_is_quiet_and_fed_30_hz_warns() -> None:
    """Built without a rig: a frame every period at 1 mrad fits (no warning, RMSE below the
    camera's noise); 30 Hz frames are named as the mismatch."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", MismatchWarning)
        assert _run(None, every=1) < 1e-3
    with pytest.warns(MismatchWarning, match="designed for 1e\\+03 Hz"):
        _run(None, every=33)
