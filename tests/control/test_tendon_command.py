"""The microstep travel quantiser: whole steps, a dead band, numpy's rounding (halves to even)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.control.tendon_command import TravelQuantiser

STEP = 2 * math.pi * 0.008 / 3200


def _reference(seq: list[np.ndarray], h: float, band: float) -> list[np.ndarray]:
    """The rule written with numpy: round on first use, then move only beyond the band."""
    held, out = None, []
    for x in seq:
        steps = x / h
        held = np.rint(steps) if held is None else held
        held = np.where(np.abs(steps - held) > band, np.rint(steps), held)
        out.append(held * h)
    return out


@pytest.mark.parametrize("band", [0.5, 1.0, 0.3])
def test_quantiser_is_the_numpy_rule(band: float) -> None:
    rng = np.random.default_rng(11)
    seq = [rng.normal(size=4) * 1e-3 for _ in range(500)]
    seq += [np.array([0.5, 1.5, 2.5, -0.5]) * STEP]  # halves: to even, as numpy.rint
    seq += [np.array([math.nan, math.inf, -math.inf, 0.0])]  # non-finite travel propagates
    seq += [rng.normal(size=4) * 1e-3 for _ in range(20)]
    q = TravelQuantiser(STEP, band)
    for got, want in zip((q(x) for x in seq), _reference(seq, STEP, band), strict=True):
        assert np.array_equal(got, want, equal_nan=True)


def test_dead_band_holds_and_steps() -> None:
    q = TravelQuantiser(STEP, 1.0)
    assert np.array_equal(q(np.array([10.4 * STEP])), [10 * STEP])
    assert np.array_equal(q(np.array([10.9 * STEP])), [10 * STEP])  # within one step: held
    assert np.array_equal(q(np.array([11.2 * STEP])), [11 * STEP])  # beyond: the nearest step
    q.reset()
    assert np.array_equal(q(np.array([10.9 * STEP])), [11 * STEP])
    assert TravelQuantiser(0.0, 0.5)(np.array([1.234e-3]))[0] == 1.234e-3  # off
