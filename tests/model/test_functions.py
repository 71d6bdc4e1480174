"""K1, K2, K6, K7 and their derivatives against 40-digit mpmath and docs/model.md's golden table."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from softwrist.model.functions import COSC, E1, K1, K2, K2_OVER_X2, PA2, PG2, SERIES_SWITCH, SINC
from softwrist.model.params import WristParams
from softwrist.model.planar import k_terms, planar_terms

mp.mp.dps = 40
L = mp.mpf("0.075")
S = [mp.mpf(15) * j / 1000 for j in range(1, 6)]

ALPHAS = [1e-6, 0.01, 0.1, 0.2, 0.4, math.radians(35.0), math.pi / 4]


def mp_k1(a):
    return (a**3 + 6 * a - 12 * mp.sin(a) + 6 * a * mp.cos(a)) / a**5


def mp_k2(a):
    return (6 * a - 8 * mp.sin(a) + mp.sin(2 * a)) / a**3


def mp_pa2_sum(a):
    return mp.fsum(
        (a**2 * s**2 - 2 * a * L * s * mp.sin(a * s / L) - 2 * L**2 * mp.cos(a * s / L) + 2 * L**2)
        / a**4
        for s in S
    )


def mp_pg2_sum(a):
    return mp.fsum(L**2 * (1 - mp.cos(a * s / L)) ** 2 / a**2 for s in S)


def golden(a: float) -> dict[str, float]:
    x = mp.mpf(a)
    return {
        "K1": float(mp_k1(x)),
        "dK1": float(mp.diff(mp_k1, x)),
        "K2": float(mp_k2(x)),
        "K6": float(mp_pa2_sum(x)),
        "dK6": float(mp.diff(mp_pa2_sum, x)),
        "K7": float(mp_pg2_sum(x)),
    }


@pytest.mark.parametrize("alpha", ALPHAS)
def test_k_terms_match_40_digit_reference(alpha: float) -> None:
    k = k_terms(WristParams(), alpha)
    for name, want in golden(alpha).items():
        got = getattr(k, name)
        assert got == pytest.approx(want, rel=1e-10, abs=0.0), name


# docs/model.md Section 6, golden table (mpmath, 40 digits), configuration A.
TABLE = {
    0.01: (0.149999404763062, -1.19047156085e-4, 1.99997619061508e-5, 2.20273974252e-3,
           -2.05149074044e-6, 2.20271922771e-7),
    0.2: (0.149762089860537, -2.37725127357e-3, 7.961993520096e-3, 2.19865070184e-3,
          -4.09559829848e-5, 8.76189711286e-5),
    0.6108652: (0.147794877621468, -7.16736136632e-3, 0.0713870808886868, 2.16479421855e-3,
                -1.2322408526e-4, 7.80186419594e-4),
    math.pi / 4: (0.146371996022013, -9.12809519203e-3, 0.114629138279155, 2.14035015793e-3,
                  -1.56693719978e-4, 1.24644113229e-3),
}  # fmt: skip


@pytest.mark.parametrize("alpha", list(TABLE))
def test_k_terms_match_model_md_table(alpha: float) -> None:
    if alpha == 0.6108652:
        alpha = math.radians(35.0)
    k = k_terms(WristParams(), alpha)
    want = TABLE[0.6108652 if abs(alpha - 0.6108652) < 1e-6 else alpha]
    got = (k.K1, k.dK1, k.K2, k.K6, k.dK6, k.K7)
    # the table prints 12-15 significant digits
    np.testing.assert_allclose(got, want, rtol=2e-10)


@pytest.mark.parametrize("f", [SINC, COSC, K1, K2, K2_OVER_X2, PA2, PG2, E1])
@pytest.mark.parametrize("side", [-1, 1])
def test_series_and_closed_form_agree_at_the_switch(f, side: int) -> None:
    for x in (SERIES_SWITCH * (1 + side * 1e-9), SERIES_SWITCH * (1 + side * 0.05)):
        assert f.series(x) == pytest.approx(f.closed(x), rel=1e-12)
        assert f.series_derivative(x) == pytest.approx(f.closed_derivative(x), rel=1e-12)


def test_functions_are_regular_at_zero() -> None:
    vals = [f(0.0) for f in (SINC, COSC, K1, K2, K2_OVER_X2, PA2, PG2, E1)]
    np.testing.assert_allclose(vals, [1, 0.5, 0.15, 0.0, 0.2, 0.25, 0.25, 1 / 6], rtol=1e-15)
    assert all(math.isfinite(float(f.derivative(0.0))) for f in (K1, K2, PA2, PG2))


def test_no_precision_loss_anywhere_in_workspace() -> None:
    xs = np.concatenate([np.linspace(-math.pi / 2, math.pi / 2, 300), [1e-7, -1e-4, 1e-3]])
    with mp.workdps(80):
        for x in xs:
            xm = mp.mpf(float(x))
            assert float(K1(x)) == pytest.approx(float(mp_k1(xm)), rel=1e-13)
            assert float(K2_OVER_X2(x)) == pytest.approx(float(mp_k2(xm) / xm**2), rel=1e-13)


def series_coefficients(p: WristParams) -> tuple[float, float, float]:
    """M0, M2, M4 of docs/model.md Section 6, from the formulas printed there."""
    mr = p.rod_mass
    s = np.asarray(p.disc_positions)
    el = p.length
    m3 = p.disc_mass
    nt, m2, r = p.tendons.count, p.tendons.mass, p.tendons.radius
    m0 = mr * el**2 / 20 + m2 * nt * r**2 / 2 + m3 * np.sum(s**4) / (4 * el**2)
    m2c = -mr * el**2 / 504 - m3 * np.sum(s**6) / (72 * el**4)
    m4 = mr * el**2 / 25920 + m3 * np.sum(s**8) / (2880 * el**6)
    return float(m0), float(m2c), float(m4)


def test_planar_series_coefficients() -> None:
    p = WristParams()
    m0, m2, m4 = series_coefficients(p)
    # docs/model.md's printed values (4 digits)
    assert m0 == pytest.approx(1.3436e-5, rel=1e-4)
    assert m2 == pytest.approx(-6.233e-7, rel=1e-3)
    assert m4 == pytest.approx(1.404e-8, rel=1e-3)
    for a in (1e-3, 1e-2, 0.05):
        t = planar_terms(p, a)
        assert t.M == pytest.approx(m0 + m2 * a**2 + m4 * a**4, rel=1e-12)
        assert t.C == pytest.approx(m2 * a + 2 * m4 * a**3, rel=1e-6)
