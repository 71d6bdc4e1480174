"""The compiled inner-loop model equals the closed-form numpy model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import dynamics_terms, forward_dynamics
from softwrist.model.inertia import inertia_profile
from softwrist.model.params import PayloadParams, WristParams

PARAMS = [
    WristParams(),
    replace(
        WristParams(),
        disc_inertia_x=6e-7,
        disc_inertia_z=1e-6,
        payload=PayloadParams(),
        damping_ratio=0.1,
    ),
    replace(
        WristParams(),
        tendons=replace(WristParams().tendons, angles=(0.0, 2.0, 4.0), labels=(1, 2, 3), mass=1e-3),
    ),
]


@pytest.mark.parametrize("p", PARAMS)
def test_profile_matches_closed_forms(p: WristParams) -> None:
    c = CompiledWrist(p)
    for a in np.linspace(-1.99, 1.99, 41):
        ip = inertia_profile(p, float(a))
        got = c.profile(float(a))
        np.testing.assert_allclose(got, (ip.m, ip.dm, ip.w, ip.dw), rtol=1e-12, atol=1e-14 * ip.m)


@pytest.mark.parametrize("p", PARAMS)
def test_acceleration_matches_numpy_dynamics(p: WristParams) -> None:
    c = CompiledWrist(p)
    rng = np.random.default_rng(41)
    for _ in range(20):
        u, ud = rng.uniform(-1, 1, 2), rng.normal(0, 3, 2)
        f = rng.uniform(0, 20, p.tendons.count)
        q = c.B @ f
        np.testing.assert_allclose(
            c.acceleration(*u, *ud, *q), forward_dynamics(u, ud, f, p), rtol=1e-10
        )


@pytest.mark.parametrize("p", PARAMS)
def test_inverse_dynamics_equals_the_equation_of_motion(p: WristParams) -> None:
    """Q = M u'' + c + kb u + beta u' from the closed-form terms (dynamics_terms)."""
    cw = CompiledWrist(p)
    rng = np.random.default_rng(4)
    for a in (0.0, 1e-7, 0.05, 0.3, 0.7, 1.2):
        g = rng.uniform(-np.pi, np.pi)
        u = a * np.array([np.cos(g), np.sin(g)])
        ud, udd = rng.normal(0, 2, 2), rng.normal(0, 30, 2)
        t = dynamics_terms(u, ud, replace(p, gravity_on=False))
        want = t.M @ udd + t.coriolis + t.stiffness + t.damping
        got = np.array(cw.inverse_dynamics(*u, *ud, *udd))
        assert np.allclose(got, want, rtol=1e-10, atol=1e-12 * np.abs(want).max())
