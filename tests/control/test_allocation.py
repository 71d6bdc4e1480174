"""Tendon allocation against closed forms and a second QP solver."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
import quadprog

from softwrist.control.allocation import TendonAllocator
from softwrist.model.params import TendonParams, WristParams

WRIST = WristParams()
R = WRIST.tendons.radius


def reference_solution(
    b: np.ndarray, q: np.ndarray, lo: float, hi: float, pre: float
) -> np.ndarray:
    """min |F - F_pre|^2, B F = Q, lo <= F <= hi, solved by quadprog (Goldfarb-Idnani)."""
    n = b.shape[1]
    c = np.vstack([b, np.eye(n), -np.eye(n)]).T
    rhs = np.concatenate([q, np.full(n, lo), np.full(n, -hi)])
    return quadprog.solve_qp(np.eye(n), np.full(n, pre), c, rhs, meq=2)[0]


def test_ulnar_demand_closed_form() -> None:
    """docs/model.md 4.2/7.1: antagonists at the pretension, agonists F_pre + Q / (sqrt 2 r)."""
    a = TendonAllocator(WRIST, pretension=1.5)
    q = 0.3
    out = a.allocate([q, 0.0])
    assert out.reachable
    labels = dict(zip(WRIST.tendons.labels, out.tensions, strict=True))
    assert labels[1] == pytest.approx(1.5) and labels[2] == pytest.approx(1.5)
    assert labels[4] == pytest.approx(1.5 + q / (math.sqrt(2) * R), rel=1e-12)
    assert labels[5] == pytest.approx(labels[4], rel=1e-12)
    np.testing.assert_allclose(out.residual, 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "tendons",
    [
        TendonParams(),
        TendonParams(angles=(0.0, 2 * math.pi / 3, -2 * math.pi / 3), labels=(1, 2, 3)),
        TendonParams(angles=(0.2, 1.9, 3.5, 4.4, 5.6), labels=(1, 2, 3, 4, 5)),
    ],
)
def test_matches_a_second_qp_solver(tendons: TendonParams) -> None:
    wrist = replace(WRIST, tendons=tendons)
    alloc = TendonAllocator(wrist, pretension=1.0)
    rng = np.random.default_rng(21)
    for _ in range(40):
        q = rng.uniform(-0.15, 0.15, 2)
        out = alloc.allocate(q)
        assert out.reachable
        want = reference_solution(alloc.B, q, 1.0, tendons.tension_max, 1.0)
        np.testing.assert_allclose(out.tensions, want, atol=1e-7)
        assert np.all(out.tensions >= 1.0 - 1e-9)


def test_out_of_plane_force_is_zero_for_a_planar_demand() -> None:
    alloc = TendonAllocator(WRIST, pretension=1.0)
    for gamma in np.linspace(0, 2 * math.pi, 13):
        e = np.array([math.cos(gamma), math.sin(gamma)])
        out = alloc.allocate(0.2 * e)
        q = alloc.B @ out.tensions
        assert abs(q @ np.array([-e[1], e[0]])) < 1e-12
        assert q @ e == pytest.approx(0.2, rel=1e-10)


def test_unreachable_demand_is_reported_and_saturates() -> None:
    alloc = TendonAllocator(WRIST, pretension=1.0)
    out = alloc.allocate([3.0, 0.0])  # needs ~140 N per tendon
    assert not out.reachable
    assert out.tensions.max() == pytest.approx(30.0)
    assert np.all(out.tensions >= 0.0)
    assert np.linalg.norm(out.residual) > 1.0


def test_bad_pretension() -> None:
    with pytest.raises(ValueError, match="pretension"):
        TendonAllocator(WRIST, pretension=40.0)
