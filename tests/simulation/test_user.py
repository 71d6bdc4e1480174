"""The simulated myoelectric user against closed forms (docs/user.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.simulation.results import SimResult
from softwrist.simulation.user import (
    DecoderSettings,
    EMGChannels,
    EMGSettings,
    LiveReference,
    MyoelectricUser,
    ProportionalDecoder,
    TargetTrial,
    UserSettings,
    score_trial,
)


def test_activation_step_response_is_first_order() -> None:
    """A unit excitation from rest: a(t) = 1 - exp(-t / tau_act); released: exp(-t / tau_deact)."""
    s = EMGSettings(tau_act=0.02, tau_deact=0.07, cv=0.0, crosstalk=0.0)
    emg = EMGChannels(s, np.random.default_rng(0))
    dt, n = 1e-3, 200
    up = np.array([emg.activate(np.array([1.0, 0.0, 0.0, 0.0]), dt)[0] for _ in range(n)])
    t = dt * np.arange(1, n + 1)
    np.testing.assert_allclose(up, 1.0 - np.exp(-t / 0.02), rtol=0, atol=1e-12)
    a0 = up[-1]
    down = np.array([emg.activate(np.zeros(4), dt)[0] for _ in range(n)])
    np.testing.assert_allclose(down, a0 * np.exp(-t / 0.07), rtol=0, atol=1e-12)


def test_activation_does_not_depend_on_the_sample_period() -> None:
    """The exact discretisation: ten steps of dt equal one of 10 dt."""
    s = EMGSettings(cv=0.0)
    a = EMGChannels(s, np.random.default_rng(0))
    b = EMGChannels(s, np.random.default_rng(0))
    e = np.array([0.7, 0.1, 0.0, 0.4])
    for _ in range(10):
        a.activate(e, 1e-3)
    b.activate(e, 1e-2)
    np.testing.assert_allclose(a.activation, b.activation, rtol=1e-12)


@pytest.mark.parametrize("level", [0.1, 0.4])
def test_noise_standard_deviation_is_proportional_to_the_signal(level: float) -> None:
    """Signal-dependent noise: std = cv * mean, so the variance scales with the mean squared."""
    cv = 0.2
    emg = EMGChannels(EMGSettings(cv=cv, crosstalk=0.0), np.random.default_rng(5))
    emg.activation = np.array([level, 2 * level, 0.0, 0.0])
    m = np.array([emg.envelope(0.0) for _ in range(40000)])
    np.testing.assert_allclose(m[:, :2].mean(axis=0), [level, 2 * level], rtol=0.01)
    np.testing.assert_allclose(m[:, :2].std(axis=0), [cv * level, 2 * cv * level], rtol=0.02)
    var = m[:, :2].var(axis=0)
    assert var[1] / var[0] == pytest.approx(4.0, rel=0.05)
    assert np.all(m[:, 2:] == 0.0)  # no signal, no noise


def test_crosstalk_and_fatigue_scale_the_mean() -> None:
    """Mean envelope = (1 + drift t) X a, X with the crosstalk between antagonists."""
    c, drift, t = 0.15, 0.002, 60.0
    emg = EMGChannels(EMGSettings(cv=0.0, crosstalk=c, drift=drift), np.random.default_rng(0))
    emg.activation = np.array([0.5, 0.1, 0.0, 0.3])
    want = (1 + drift * t) * np.array([0.5 + c * 0.1, 0.1 + c * 0.5, c * 0.3, 0.3])
    np.testing.assert_allclose(emg.envelope(t), want, rtol=1e-12)


def test_decoder_deadband_gain_and_clip() -> None:
    """w = g sign(d) max(|d| - b, 0), clipped; no smoothing, no delay."""
    s = DecoderSettings(deadband=0.05, gain=2.0, speed_max=0.5, smoothing=0.0, delay=0.0)
    dec = ProportionalDecoder(s)
    for d, want in [(0.03, 0.0), (-0.049, 0.0), (0.15, 0.2), (-0.25, -0.4), (0.6, 0.5)]:
        out = dec(np.array([max(d, 0.0) + 0.1, max(-d, 0.0) + 0.1, 0.2, 0.2]))
        assert out[0] == pytest.approx(want, abs=1e-12)
        assert out[1] == 0.0


def test_decoder_smoothing_and_delay() -> None:
    """A step of the difference: the output is 1 - exp(-k dt / tau) of its final value,
    ``delay`` samples late."""
    s = DecoderSettings(rate_hz=100.0, deadband=0.0, gain=1.0, smoothing=0.04, delay=0.05)
    dec = ProportionalDecoder(s)
    out = np.array([dec(np.array([0.3, 0.0, 0.0, 0.0]))[0] for _ in range(40)])
    lag = 5
    assert np.all(out[:lag] == 0.0)
    k = np.arange(1, 40 - lag + 1)
    np.testing.assert_allclose(out[lag:], 0.3 * (1 - np.exp(-k * 0.01 / 0.04)), atol=1e-12)


def test_user_drive_is_proportional_then_saturates() -> None:
    """Noise-free user at rest error e: the decoded speed is g ((1 - c) d - b), d = effort e /
    max(|e|, reach), after the activation, smoothing and delay have settled."""
    emg = EMGSettings(cv=0.0, crosstalk=0.1)
    dec = DecoderSettings(deadband=0.05, gain=1.5, speed_max=5.0)
    s = UserSettings(effort=0.6, reach=0.3, emg=emg, decoder=dec)
    for e in (0.1, 0.2, 0.6):
        user = MyoelectricUser(s, np.random.default_rng(0))
        user.reset((e, 0.0))
        for k in range(300):
            w = user.step(k * user.period, (0.0, 0.0))
        d = 0.6 * e / max(e, 0.3)
        assert w[0] == pytest.approx(1.5 * ((1 - 0.1) * d - 0.05), rel=1e-9)
        assert w[1] == pytest.approx(0.0, abs=1e-15)


def test_live_reference_integrates_and_extrapolates() -> None:
    """Past: the integral of the piecewise-constant commands; future: extrapolated or held."""
    for preview in ("extrapolate", "hold"):
        ref = LiveReference(preview, bend_max=1.0)
        ref.command(0.0, (0.2, -0.1))
        ref.command(0.5, (-0.4, 0.0))
        u, ud, udd = ref(np.array([0.25, 0.5, 0.75, 1.0]))
        u05 = np.array([0.1, -0.05])
        np.testing.assert_allclose(u[0], [0.05, -0.025])
        np.testing.assert_allclose(u[1], u05)
        if preview == "extrapolate":
            np.testing.assert_allclose(u[2], u05 + 0.25 * np.array([-0.4, 0.0]))
            np.testing.assert_allclose(ud[3], [-0.4, 0.0])
        else:
            np.testing.assert_allclose(u[2:], [u05, u05])
            np.testing.assert_allclose(ud[2:], 0.0)
        np.testing.assert_allclose(ud[0], [0.2, -0.1])
        assert np.all(udd == 0.0)


def test_live_reference_stays_within_the_bend_limit() -> None:
    ref = LiveReference("extrapolate", bend_max=0.5)
    ref.command(0.0, (1.0, 1.0))
    u, ud, _ = ref(np.array([10.0]))
    assert math.hypot(*u[0]) == pytest.approx(0.5)
    np.testing.assert_allclose(ud, 0.0)
    ref.command(10.0, (0.0, 0.0))
    assert math.hypot(*ref.now[1]) == pytest.approx(0.5)


def test_bad_settings_name_the_field() -> None:
    with pytest.raises(ValueError, match="emg.cv"):
        EMGSettings(cv=-0.1)
    with pytest.raises(ValueError, match="decoder.deadband"):
        DecoderSettings(deadband=0.9)
    with pytest.raises(ConfigError, match="preview"):
        LiveReference("ahead", 0.5)  # type: ignore[arg-type]
    ref = LiveReference("hold", 0.5)
    ref.command(1.0, (0.0, 0.0))
    with pytest.raises(ConfigError, match="before the last"):
        ref.command(0.5, (0.0, 0.0))


def _result(t: np.ndarray, u: np.ndarray, u_ref: np.ndarray) -> SimResult:
    """A run of the bending u (n, 2) on the reference u_ref (n, 2) at the times t."""
    z = np.zeros_like(t)
    a = np.hypot(u[:, 0], u[:, 1])
    return SimResult(
        t=t, alpha=a, alpha_dot=z, gamma=np.arctan2(u[:, 1], u[:, 0]), ux=u[:, 0], uy=u[:, 1],
        alpha_ref=np.hypot(u_ref[:, 0], u_ref[:, 1]), alpha_dot_ref=z, alpha_meas=a,
        alpha_est=a, v=z, tensions=np.zeros((t.size, 4)), tendon_labels=(5, 2, 1, 4),
        tip_force=z, step_t=z[:0], step_solve_time_s=z[:0], step_slack=z[:0],
        step_iterations=np.zeros(0, dtype=np.int64), step_ok=np.zeros(0, dtype=bool),
        ux_ref=u_ref[:, 0], uy_ref=u_ref[:, 1],
    )  # fmt: skip


def test_trial_score_of_a_known_run() -> None:
    """A ramp into the target at a known time, held: completion at the entry time, the lag of
    a constant offset and no ringing (a steady offset, even beyond the ringing bound, is a
    static error, not an oscillation), and a ringing run counted as diverged."""
    trial = TargetTrial((0.3, 0.0), tolerance=0.05, dwell=0.5, timeout=4.0)
    t = np.linspace(0.0, 4.0, 4001)
    x = np.minimum(0.3 * t, 0.3)  # enters the target at t = 0.25 / 0.3 s
    u = np.column_stack([x, np.zeros_like(t)])
    ref = u + np.array([0.01, 0.0])
    s = score_trial(_result(t, u, ref), trial)
    assert s.completed and not s.diverged
    assert s.time_to_target == pytest.approx(0.25 / 0.3, abs=1e-3)
    assert s.max_lag == pytest.approx(0.01) and s.ringing == pytest.approx(0.0, abs=1e-12)
    offset = score_trial(_result(t, u, u + np.array([0.0, math.radians(3.0)])), trial)
    assert offset.completed and not offset.diverged
    assert offset.max_lag == pytest.approx(math.radians(3.0)) and offset.ringing < 1e-12
    ring = u + np.column_stack([0.1 * np.sin(2 * np.pi * 3 * t), np.zeros_like(t)])
    s = score_trial(_result(t, ring, u), trial)
    assert s.diverged and not s.completed  # RMS 0.1 / sqrt(2) rad > 2 degrees
    assert s.ringing == pytest.approx(0.1 / math.sqrt(2), rel=1e-2)
