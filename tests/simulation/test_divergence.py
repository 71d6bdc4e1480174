"""A diverged run is detected, stopped and marked, in both simulators, against the statics."""

from __future__ import annotations

import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from softwrist.control.allocation import Allocation
from softwrist.control.command import Command
from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.params import WristParams
from softwrist.simulation.closed_loop import simulate
from softwrist.simulation.divergence import DIVERGENCE_ALPHA_RAD, divergence
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.rig import ActuationSettings, ideal_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import Scenario

WRIST = replace(WristParams(), damping_ratio=0.2)
B = actuation_matrix(WRIST)


def _pull_for(alpha_eq: float) -> np.ndarray:
    """Tension on tendon 1 alone whose static equilibrium in the tendon's plane is alpha_eq:
    kb alpha = |B[:, 0]| F (gravity off, so the static balance is linear in u)."""
    f = np.zeros(WRIST.tendons.count)
    f[0] = WRIST.stiffness * alpha_eq / float(np.linalg.norm(B[:, 0]))
    return f


class _Pull:
    """A planar 'controller' that holds one constant tendon pull."""

    Ts = 0.01

    def __init__(self, f: np.ndarray) -> None:
        self.f = f
        self.gamma = math.atan2(B[1, 0], B[0, 0])

    def reset(self, alpha: float = 0.0, alpha_dot: float = 0.0) -> None:
        pass

    def step(self, t, alpha, alpha_dot, alpha_ref, alpha_dot_ref):  # type: ignore[no-untyped-def]
        return SimpleNamespace(v=0.0, mpc=None)

    def tensions(self, alpha: float, alpha_dot: float, tau: float) -> Allocation:
        return Allocation(self.f, True, (0.0, 0.0), B)


class _Pull2D:
    """A 2-D 'controller' commanding the same pull as ideal tensions."""

    Ts = 1e-3

    def __init__(self, f: np.ndarray) -> None:
        self.f = f

    def reset(self, path: object) -> None:
        pass

    def update(self, t: float, frame: object) -> Command:
        return Command(self.f, np.zeros_like(self.f), np.zeros(2), np.zeros(2), None)


def test_divergence_reasons() -> None:
    assert divergence(np.zeros(4)) is None
    assert divergence(np.array([1.0, 1.0, 0.0, 0.0])) is None  # |u| = 1.41 < pi / 2
    assert "beyond" in str(divergence(np.array([1.2, 1.2, 0.0, 0.0])))
    assert "finite" in str(divergence(np.array([0.0, math.nan, 0.0, 0.0])))


@pytest.mark.parametrize(
    ("eq", "diverges"), [(0.3 * DIVERGENCE_ALPHA_RAD, False), (1.5 * DIVERGENCE_ALPHA_RAD, True)]
)
def test_paper_simulator_stops_a_diverged_run(eq: float, diverges: bool) -> None:
    sc = Scenario(reference=Reference(target=0.0), duration=1.0, log_rate_hz=500.0)
    r = simulate(WRIST, _Pull(_pull_for(eq)), sc)
    m = compute_metrics(r)
    assert m.diverged is diverges and r.diverged is diverges
    if diverges:
        assert r.diverged_at is not None and r.diverged_at < 0.5
        assert r.t[-1] <= r.diverged_at and np.all(r.alpha <= DIVERGENCE_ALPHA_RAD)
        assert "beyond" in r.divergence
    else:  # settles at the static balance
        assert r.t[-1] == pytest.approx(1.0)
        assert r.alpha[-1] == pytest.approx(eq, rel=0.05)


@pytest.mark.parametrize(
    ("eq", "diverges"), [(0.3 * DIVERGENCE_ALPHA_RAD, False), (1.5 * DIVERGENCE_ALPHA_RAD, True)]
)
def test_rig_simulator_stops_a_diverged_run(eq: float, diverges: bool) -> None:
    rig = replace(ideal_preset(), actuation=ActuationSettings(mode="tension"))
    r = simulate_rig(WRIST, _Pull2D(_pull_for(eq)), LinePath(), rig, duration=1.0)
    assert r.diverged is diverges and compute_metrics(r).diverged is diverges
    if diverges:
        assert r.diverged_at is not None and r.diverged_at < 0.5 and r.t[-1] < r.diverged_at
    else:
        assert r.alpha[-1] == pytest.approx(eq, rel=0.05)
