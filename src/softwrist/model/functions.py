"""Even special functions of the bending angle, exact everywhere in |alpha| <= pi/2.

Every inertia term of the constant-curvature model is built from a handful of even functions of
one angle x (the bending angle alpha, or the disc angle alpha s_j / l). Their closed forms are
0/0 at x = 0 and lose precision like eps / x^4 near it (docs/model.md Section 6), so each function
here is evaluated by its Taylor series in x^2 for |x| < ``SERIES_SWITCH`` and by the closed form
above. The series coefficients are exact rationals computed from the sine and cosine series, so
the two branches agree to rounding on both sides of the switch.

Functions (all even in x):

* ``sinc(x)  = sin x / x``
* ``cosc(x)  = (1 - cos x) / x^2``
* ``k1(x)    = (x^3 + 6x - 12 sin x + 6x cos x) / x^5``        (paper's K1)
* ``k2(x)    = (6x - 8 sin x + sin 2x) / x^3``                 (paper's K2, corrected)
* ``k2_over_x2(x) = k2(x) / x^2``
* ``pa2(x)   = (x^2 - 2x sin x - 2 cos x + 2) / x^4``, so |dP/da(s)|^2 = (s^4 / l^2) pa2(a s / l)
* ``pg2(x)   = (1 - cos x)^2 / x^4``, so |dP/dg(s)|^2 = (s^4 a^2 / l^2) pg2(a s / l)
* ``e1(x)    = (x - sin x) / x^3``                     (mean backbone position, for gravity)
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from math import factorial

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "COSC",
    "E1",
    "K1",
    "K2",
    "K2_OVER_X2",
    "PA2",
    "PG2",
    "SERIES_SWITCH",
    "SINC",
    "EvenFunction",
]

#: |x| below which the Taylor series is used [rad]. The closed forms have a relative rounding
#: error of about 40 eps / x^4 and their derivatives 500 eps / x^6 (5e-13 at 1); the series with
#: N_TERMS terms is exact to rounding up to |x| = 2.
SERIES_SWITCH = 1.0
N_TERMS = 14

FloatArray = NDArray[np.float64]


def _sin_coeff(n: int) -> Fraction:
    """Coefficient of x^n in sin x (0 for negative n)."""
    return Fraction((-1) ** ((n - 1) // 2), factorial(n)) if n > 0 and n % 2 == 1 else Fraction(0)


def _cos_coeff(n: int) -> Fraction:
    """Coefficient of x^n in cos x (0 for negative n)."""
    return Fraction((-1) ** (n // 2), factorial(n)) if n >= 0 and n % 2 == 0 else Fraction(0)


def _series(numerator: dict[int, Fraction], power: int) -> tuple[float, ...]:
    """Coefficients c_k of N(x) / x^power = sum_k c_k x^(2k).

    ``numerator`` maps the exponent n to the coefficient of x^n; terms below ``power`` must
    cancel exactly (checked).
    """
    for n, c in numerator.items():
        if n < power and c != 0:
            raise ArithmeticError(f"series numerator term x^{n} does not cancel")
    return tuple(float(numerator.get(power + 2 * k, Fraction(0))) for k in range(N_TERMS))


def _numerators() -> dict[str, tuple[dict[int, Fraction], int]]:
    """Taylor numerators N(x) and powers p with f = N / x^p, for every function of this module."""
    top = 2 * N_TERMS + 12
    ns = range(top)
    return {
        "sinc": ({n: _sin_coeff(n) for n in ns}, 1),
        "cosc": ({n: (n == 0) - _cos_coeff(n) for n in ns}, 2),
        "k1": (
            {n: (n == 3) + 6 * (n == 1) - 12 * _sin_coeff(n) + 6 * _cos_coeff(n - 1) for n in ns},
            5,
        ),
        "k2": ({n: 6 * (n == 1) - 8 * _sin_coeff(n) + _sin_coeff(n) * 2**n for n in ns}, 3),
        "k2_over_x2": ({n: 6 * (n == 1) - 8 * _sin_coeff(n) + _sin_coeff(n) * 2**n for n in ns}, 5),
        "pa2": (
            {n: (n == 2) - 2 * _sin_coeff(n - 1) - 2 * _cos_coeff(n) + 2 * (n == 0) for n in ns},
            4,
        ),
        "e1": ({n: (n == 1) - _sin_coeff(n) for n in ns}, 3),
        # (1 - cos x)^2 = 3/2 - 2 cos x + cos(2x) / 2
        "pg2": (
            {
                n: Fraction(3, 2) * (n == 0) - 2 * _cos_coeff(n) + _cos_coeff(n) * 2**n / 2
                for n in ns
            },
            4,
        ),
    }


@dataclass(frozen=True)
class EvenFunction:
    """An even function f(x) with a closed form and a Taylor series in x^2.

    Attributes
    ----------
    name : str
        Short name, as in the module docstring.
    coeffs : tuple of float
        Taylor coefficients c_k of f(x) = sum_k c_k x^(2k), k = 0..N_TERMS-1.
    """

    name: str
    coeffs: tuple[float, ...]

    def series(self, x: ArrayLike) -> FloatArray:
        """f(x) from the Taylor series (Horner in x^2), any shape."""
        x2 = np.square(np.asarray(x, dtype=float))
        out = np.zeros_like(x2)
        for c in reversed(self.coeffs):
            out = out * x2 + c
        return out

    def series_derivative(self, x: ArrayLike) -> FloatArray:
        """f'(x) from the differentiated series, sum_k 2k c_k x^(2k-1), any shape."""
        xa = np.asarray(x, dtype=float)
        x2 = np.square(xa)
        out = np.zeros_like(x2)
        for k in range(len(self.coeffs) - 1, 0, -1):
            out = out * x2 + 2 * k * self.coeffs[k]
        return out * xa

    def series_derivative_over_x(self, x: ArrayLike) -> FloatArray:
        """f'(x) / x from the series, sum_k 2k c_k x^(2k-2) (even and regular at 0)."""
        x2 = np.square(np.asarray(x, dtype=float))
        out = np.zeros_like(x2)
        for k in range(len(self.coeffs) - 1, 0, -1):
            out = out * x2 + 2 * k * self.coeffs[k]
        return out

    def series_second_derivative(self, x: ArrayLike) -> FloatArray:
        """f''(x) from the series, sum_k 2k (2k-1) c_k x^(2k-2)."""
        x2 = np.square(np.asarray(x, dtype=float))
        out = np.zeros_like(x2)
        for k in range(len(self.coeffs) - 1, 0, -1):
            out = out * x2 + 2 * k * (2 * k - 1) * self.coeffs[k]
        return out

    def closed(self, x: ArrayLike) -> FloatArray:
        """f(x) from the closed form (0/0 at x = 0), any shape."""
        return np.asarray(_CLOSED[self.name](np.asarray(x, dtype=float)), dtype=float)

    def closed_derivative(self, x: ArrayLike) -> FloatArray:
        """f'(x) from the closed form (0/0 at x = 0), any shape."""
        return np.asarray(_CLOSED_D[self.name](np.asarray(x, dtype=float)), dtype=float)

    def __call__(self, x: ArrayLike) -> FloatArray:
        """f(x): series for |x| < SERIES_SWITCH, closed form above; shape of x."""
        xa = np.asarray(x, dtype=float)
        small = np.abs(xa) < SERIES_SWITCH
        if np.all(small):
            return self.series(xa)
        safe = np.where(small, 1.0, xa)
        return np.where(small, self.series(xa), self.closed(safe))

    def derivative(self, x: ArrayLike) -> FloatArray:
        """f'(x), an odd function: series for |x| < SERIES_SWITCH, closed form above."""
        xa = np.asarray(x, dtype=float)
        small = np.abs(xa) < SERIES_SWITCH
        if np.all(small):
            return self.series_derivative(xa)
        safe = np.where(small, 1.0, xa)
        return np.where(small, self.series_derivative(xa), self.closed_derivative(safe))

    def derivative_over_x(self, x: ArrayLike) -> FloatArray:
        """f'(x) / x, regular at x = 0; same branch rule as ``__call__``."""
        xa = np.asarray(x, dtype=float)
        small = np.abs(xa) < SERIES_SWITCH
        if np.all(small):
            return self.series_derivative_over_x(xa)
        safe = np.where(small, 1.0, xa)
        return np.where(
            small, self.series_derivative_over_x(xa), self.closed_derivative(safe) / safe
        )

    def second_derivative(self, x: ArrayLike) -> FloatArray:
        """f''(x) (closed form only for sinc and cosc; series elsewhere)."""
        xa = np.asarray(x, dtype=float)
        small = np.abs(xa) < SERIES_SWITCH
        if np.all(small) or self.name not in _CLOSED_D2:
            return self.series_second_derivative(xa)
        safe = np.where(small, 1.0, xa)
        return np.where(small, self.series_second_derivative(xa), _CLOSED_D2[self.name](safe))


def _pa2(x: FloatArray) -> FloatArray:
    return (x**2 - 2 * x * np.sin(x) - 2 * np.cos(x) + 2) / x**4


def _k2(x: FloatArray) -> FloatArray:
    return (6 * x - 8 * np.sin(x) + np.sin(2 * x)) / x**3


def _dk2(x: FloatArray) -> FloatArray:
    s, c = np.sin(x), np.cos(x)
    return (-8 * x * c + 2 * x * np.cos(2 * x) - 12 * x + 24 * s - 3 * np.sin(2 * x)) / x**4


def _cosc(x: FloatArray) -> FloatArray:
    return (1 - np.cos(x)) / x**2


def _dcosc(x: FloatArray) -> FloatArray:
    return (x * np.sin(x) - 2 * (1 - np.cos(x))) / x**3


_CLOSED = {
    "sinc": lambda x: np.sin(x) / x,
    "cosc": _cosc,
    "k1": lambda x: (x**3 + 6 * x - 12 * np.sin(x) + 6 * x * np.cos(x)) / x**5,
    "k2": _k2,
    "k2_over_x2": lambda x: _k2(x) / x**2,
    "pa2": _pa2,
    "pg2": lambda x: _cosc(x) ** 2,
    "e1": lambda x: (x - np.sin(x)) / x**3,
}

_CLOSED_D = {
    "sinc": lambda x: (x * np.cos(x) - np.sin(x)) / x**2,
    "cosc": _dcosc,
    "k1": lambda x: (
        2 * (-(x**3) - 3 * x**2 * np.sin(x) - 18 * x * np.cos(x) - 12 * x + 30 * np.sin(x)) / x**6
    ),
    "k2": _dk2,
    "k2_over_x2": lambda x: _dk2(x) / x**2 - 2 * _k2(x) / x**3,
    "pa2": lambda x: (2 * x**2 * (1 - np.cos(x)) - 4 * x**4 * _pa2(x)) / x**5,
    "pg2": lambda x: 2 * _cosc(x) * _dcosc(x),
    "e1": lambda x: (3 * np.sin(x) - x * np.cos(x) - 2 * x) / x**4,
}

_CLOSED_D2 = {
    "sinc": lambda x: (-(x**2) * np.sin(x) - 2 * x * np.cos(x) + 2 * np.sin(x)) / x**3,
    "cosc": lambda x: (x**2 * np.cos(x) - 4 * x * np.sin(x) + 6 - 6 * np.cos(x)) / x**4,
}


def _build() -> dict[str, EvenFunction]:
    return {name: EvenFunction(name, _series(num, p)) for name, (num, p) in _numerators().items()}


_FUNCTIONS = _build()
SINC = _FUNCTIONS["sinc"]
COSC = _FUNCTIONS["cosc"]
K1 = _FUNCTIONS["k1"]
K2 = _FUNCTIONS["k2"]
K2_OVER_X2 = _FUNCTIONS["k2_over_x2"]
PA2 = _FUNCTIONS["pa2"]
PG2 = _FUNCTIONS["pg2"]
E1 = _FUNCTIONS["e1"]
