"""``identify`` reads the tendon friction of the MuJoCo twin from a log of its motion."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.io.identify import (
    IdentificationResult,
    TrajectoryLog,
    fit_length_map,
    identify,
)
from softwrist.model.params import WristParams
from softwrist.simulation.mjcf import twin_ideal
from softwrist.simulation.plant import Drive
from softwrist.simulation.twin import WristTwin

WRIST = replace(WristParams(), damping_ratio=0.1)


def twin_log(mu: float, seconds: float = 6.0) -> TrajectoryLog:
    """The twin bent back and forth towards gamma = 0 by tendons 5 and 4 (1 kHz log)."""
    tw = WristTwin(WRIST, replace(twin_ideal(), friction=mu))
    rows = []
    for t in np.arange(0.0, seconds, 1e-3):
        swing = (1 - math.cos(2 * math.pi * 0.4 * t)) * (1 + 0.5 * math.sin(2 * math.pi * 1.3 * t))
        drive = Drive(tensions=(1.0, 1.0, 1.0 + 4.0 * swing, 1.0 + 4.0 * swing))
        u = tw.state()[:2]
        rows.append((t, math.hypot(*u), math.atan2(u[1], u[0]), *tw.tensions(drive)))
        tw.step(float(t), 1e-3, drive)
    r = np.asarray(rows)
    return TrajectoryLog(r[:, 0], r[:, 1], r[:, 2], r[:, 3:])


@pytest.fixture(scope="module")
def fits() -> dict[float, IdentificationResult]:
    return {mu: identify(twin_log(mu), WRIST, fit_friction=True) for mu in (0.0, 0.1, 0.2)}


def test_a_frictionless_twin_fits_no_friction(fits: dict[float, IdentificationResult]) -> None:
    fit = fits[0.0]
    assert fit.friction is not None and abs(fit.friction) < 3e-3
    assert fit.stiffness == pytest.approx(WRIST.stiffness, rel=0.05)


def test_the_fitted_friction_follows_the_twins(fits: dict[float, IdentificationResult]) -> None:
    # The twin's capstan loss is mu times its wrap over the holes, about 0.9 alpha (the last
    # half gap is not wrapped), and it sticks at the turns; the fit reads mu for a wrap of
    # alpha while sliding: measured 0.73 and 0.74 of the twin's mu at 0.1 and 0.2.
    for mu in (0.1, 0.2):
        fit = fits[mu]
        assert fit.friction is not None and 0.6 * mu < fit.friction < 0.9 * mu
        assert fit.std["friction"] < 0.05 * mu
        assert fit.stiffness == pytest.approx(WRIST.stiffness, rel=0.05)
    ratio = (fits[0.2].friction or 0.0) / (fits[0.1].friction or 1.0)
    assert ratio == pytest.approx(2.0, rel=0.1)


def pulled_around(seconds: float, turn_hz: float, slack: float) -> tuple[np.ndarray, ...]:
    """The twin pulled around a cone of 15-35 deg by its motors (series-elastic, K_T): bends,
    travels, tensions and the twin's own tendon shortening L0 - L (the truth)."""
    tw = WristTwin(replace(WRIST, damping_ratio=0.5), replace(twin_ideal(), tendon_slack=slack))
    phi = np.asarray(WRIST.tendons.angles)
    b = WRIST.tendons.radius * np.vstack([np.cos(phi), np.sin(phi)])
    rows = []
    for t in np.arange(0.0, seconds, 1e-3):
        g = 2 * math.pi * turn_hz * t
        a = 0.25 + 0.35 * math.sin(2 * math.pi * 0.3 * t) ** 2
        goal = a * np.array([math.cos(g), math.sin(g)])
        drive = Drive(travel=tuple(b.T @ goal + slack + 3.0 / K_T), k_t=K_T)
        tw.step(float(t), 1e-3, drive)
        rows.append((*tw.state()[:2], *drive.travel, *tw.tensions(drive), *tw.tendon_shortening()))
    r = np.asarray(rows)
    return r[:, :2], r[:, 2:6], r[:, 6:10], r[:, 10:]


K_T = 2000.0


def test_the_length_map_reads_the_chains_tendon_lengths() -> None:
    # Fit on one path (from travels and tensions, as a rig log has them), check on another
    # against the twin's own tendon lengths: the chords of a chain of discs, where the CC map
    # r alpha cos(gamma - phi) is off by tens of micrometres on this cone (docs/twin.md).
    slack = 2e-4
    u, x, f, _ = pulled_around(4.0, 0.5, slack)
    fit = fit_length_map(u, x, f, K_T, WRIST)
    u2, _, _, truth = pulled_around(3.0, -0.7, slack)
    phi = np.asarray(WRIST.tendons.angles)
    cc = WRIST.tendons.radius * (np.outer(u2[:, 0], np.cos(phi)) + np.outer(u2[:, 1], np.sin(phi)))
    err_fit = np.max(np.abs(fit.shortening(u2, WRIST) - truth))
    err_cc = np.max(np.abs(cc - truth))
    # Measured: the fitted map 16 um, the CC map 55 um (training residual 3 um).
    assert err_cc > 4e-5
    assert err_fit < 0.4 * err_cc
    assert np.all(fit.residual_rms < 1e-5)
    np.testing.assert_allclose(fit.rho, 1.0, atol=0.02)
    # Every tendon shortens with the bend alone (positive chords), about l / (8 N^2) a rad^2.
    assert np.all(fit.kappa[:, :2] > 0.5 * WRIST.length / (8 * 5**2))
