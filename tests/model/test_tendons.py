"""Tendon length changes, Jacobians and generalised forces."""

from __future__ import annotations

import math

import numpy as np

from softwrist.model.params import TendonParams
from softwrist.model.tendons import (
    generalized_force_from_tensions,
    tendon_jacobian_arc,
    tendon_jacobian_curvature,
    tendon_lengths_from_arc,
    tendon_lengths_from_curvature,
)

LAYOUTS = [
    TendonParams(),
    TendonParams(angles=(0.0, 2 * math.pi / 3, -2 * math.pi / 3), labels=(1, 2, 3)),
    TendonParams(angles=(0.3, 1.0, 2.0, 4.0, 5.5), labels=(1, 2, 3, 4, 5), radius=0.01),
]


def test_paper_three_tendon_lengths() -> None:
    t = LAYOUTS[1]
    a, g = 0.4, 0.3
    th = 2 * math.pi / 3
    want = [
        t.radius * a * math.cos(g),
        t.radius * a * math.cos(g - th),
        t.radius * a * math.cos(g + th),
    ]
    np.testing.assert_allclose(tendon_lengths_from_arc(a, g, t), want, rtol=1e-15)


def test_curvature_and_arc_forms_agree() -> None:
    rng = np.random.default_rng(5)
    for t in LAYOUTS:
        a = rng.uniform(0, 1.5, 20)
        g = rng.uniform(-4, 4, 20)
        np.testing.assert_allclose(
            tendon_lengths_from_curvature(a * np.cos(g), a * np.sin(g), t),
            tendon_lengths_from_arc(a, g, t),
            atol=1e-16,
        )


def test_jacobians_against_finite_differences() -> None:
    rng = np.random.default_rng(6)
    h = 1e-6
    for t in LAYOUTS:
        for _ in range(10):
            a, g = rng.uniform(0.05, 1.5), rng.uniform(-3, 3)
            j = tendon_jacobian_arc(a, g, t)
            fd = np.column_stack(
                [
                    (tendon_lengths_from_arc(a + h, g, t) - tendon_lengths_from_arc(a - h, g, t))
                    / (2 * h),
                    (tendon_lengths_from_arc(a, g + h, t) - tendon_lengths_from_arc(a, g - h, t))
                    / (2 * h),
                ]
            )
            np.testing.assert_allclose(j, fd, atol=1e-10)
            jc = tendon_jacobian_curvature(t)
            ux, uy = a * math.cos(g), a * math.sin(g)
            fdc = np.column_stack(
                [
                    (
                        tendon_lengths_from_curvature(ux + h, uy, t)
                        - tendon_lengths_from_curvature(ux - h, uy, t)
                    )
                    / (2 * h),
                    (
                        tendon_lengths_from_curvature(ux, uy + h, t)
                        - tendon_lengths_from_curvature(ux, uy - h, t)
                    )
                    / (2 * h),
                ]
            )
            np.testing.assert_allclose(jc, fdc, atol=1e-10)


def test_generalized_force_is_virtual_work_derivative() -> None:
    rng = np.random.default_rng(7)
    h = 1e-6
    for t in LAYOUTS:
        f = rng.uniform(0, 30, t.count)
        a, g = 0.6, 1.2

        def work(a_: float, g_: float) -> float:
            # work done by constant tensions when the tendons shorten by q_i
            return float(f @ tendon_lengths_from_arc(a_, g_, t))

        q = generalized_force_from_tensions(tendon_jacobian_arc(a, g, t), f)
        fd = [
            (work(a + h, g) - work(a - h, g)) / (2 * h),
            (work(a, g + h) - work(a, g - h)) / (2 * h),
        ]
        np.testing.assert_allclose(q, fd, atol=1e-9)
        # docs/model.md 4.2: Q_a = r sum F cos(g - phi), Q_g = -r a sum F sin(g - phi)
        d = g - np.asarray(t.angles)
        np.testing.assert_allclose(
            q, [t.radius * f @ np.cos(d), -t.radius * a * f @ np.sin(d)], rtol=1e-14
        )
