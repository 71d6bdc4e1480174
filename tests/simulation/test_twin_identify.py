"""``identify`` reads the tendon friction of the MuJoCo twin from a log of its motion."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.io.identify import IdentificationResult, TrajectoryLog, identify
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
