"""Tendon commands shared by the designs that steer tendon travel: the smooth antagonistic-pair
allocation and the microstep travel command with a dead band.

* :class:`PairAllocation`: for tendons in opposing pairs (n_j = -n_i) the pair's net tension
  D = F_i - F_j is fixed by the generalised force Q (min-norm over the pairs), and the pair gets
  F_i = F_pre + (D + sqrt(D^2 + w^2)) / 2, F_j = F_i - D, each clipped to [0, F_max]: the
  antagonist eases off smoothly instead of a kink at the pretension. Tendons not in such pairs
  (or w = 0) fall back to the QP allocator (:class:`~.allocation.TendonAllocator`).
* :class:`TravelQuantiser`: the travel command moves to the nearest whole microstep only when
  the wanted travel is more than ``hysteresis`` steps from the held one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from softwrist.control.allocation import TendonAllocator
from softwrist.model.table import frozen_array

__all__ = ["PairAllocation", "PairTable", "TravelQuantiser", "antagonistic_pairs"]

FloatArray = NDArray[np.float64]


def antagonistic_pairs(b: FloatArray) -> tuple[list[int], list[int], FloatArray] | None:
    """Opposing tendon pairs (i, j) with b_j = -b_i covering all tendons, and the map
    Q -> net pair tensions (min-norm), or None when the tendons are not in such pairs.

    Parameters
    ----------
    b : ndarray, shape (2, N_t)
        Actuation map [m].
    """
    n = b.shape[1]
    free = list(range(n))
    idx_i: list[int] = []
    idx_j: list[int] = []
    while free:
        i = free.pop(0)
        match = [j for j in free if np.allclose(b[:, j], -b[:, i], atol=1e-9 * np.abs(b).max())]
        if not match:
            return None
        free.remove(match[0])
        idx_i.append(i)
        idx_j.append(match[0])
    bp = b[:, idx_i]
    if np.linalg.matrix_rank(bp) < 2:
        return None
    return idx_i, idx_j, np.asarray(np.linalg.pinv(bp), dtype=float)


@dataclass(frozen=True, eq=False)
class PairTable:
    """The numbers :class:`PairAllocation` computes with (its ``table``).

    Attributes
    ----------
    pairs : ndarray, shape (n_pairs, 4), read-only
        ``(i, j, p_x, p_y)`` per opposing pair: tendons i, j (as floats) and the row of the
        min-norm map Q -> net pair tension D = F_i - F_j [1/m]; shape (0, 4) when the smooth
        allocation is off (the QP allocator is used).
    smooth_width : float
        Width w [N] of the smooth allocation.
    pretension, tension_max : float
        F_pre and F_max [N].
    n_tendons : int
        N_t.
    """

    pairs: FloatArray
    smooth_width: float
    pretension: float
    tension_max: float
    n_tendons: int

    @cached_property
    def rows(self) -> tuple[tuple[int, int, float, float], ...]:
        """:attr:`pairs` as ``(i, j, p_x, p_y)`` tuples (the scalar step iterates these)."""
        return tuple((int(i), int(j), float(px), float(py)) for i, j, px, py in self.pairs)


class PairAllocation:
    """Tendon tensions for a generalised force (module docstring).

    Parameters
    ----------
    allocator : TendonAllocator
        The QP allocator (its B, pretension and limits are used), the fallback.
    smooth_width : float
        Width w [N] of the smooth pair allocation (0: always the QP allocator).
    pretension, tension_max : float
        F_pre and F_max [N].
    """

    def __init__(
        self,
        allocator: TendonAllocator,
        smooth_width: float,
        pretension: float,
        tension_max: float,
    ) -> None:
        self.allocator = allocator
        self.B = allocator.B
        pairs = antagonistic_pairs(self.B) if smooth_width > 0 else None
        rows: list[tuple[float, float, float, float]] = []
        if pairs is not None:
            idx_i, idx_j, pinv = pairs
            rows = [
                (i, j, float(pinv[k, 0]), float(pinv[k, 1]))
                for k, (i, j) in enumerate(zip(idx_i, idx_j, strict=True))
            ]
        self.table = PairTable(
            pairs=frozen_array(np.array(rows, dtype=float).reshape(-1, 4)),
            smooth_width=float(smooth_width),
            pretension=float(pretension),
            tension_max=float(tension_max),
            n_tendons=int(self.B.shape[1]),
        )

    def __call__(self, q: FloatArray) -> FloatArray:
        """Tendon tensions F (N_t,) [N] for Q (2,) [N m]."""
        tab = self.table
        rows = tab.rows
        if not rows:
            return np.asarray(self.allocator.allocate(q).tensions, dtype=float)
        qx, qy = float(q[0]), float(q[1])
        w = tab.smooth_width
        w2, pre, fmax = w * w, tab.pretension, tab.tension_max
        f = [0.0] * tab.n_tendons
        for i, j, px, py in rows:
            net = px * qx + py * qy
            fi = pre + 0.5 * (net + math.sqrt(net * net + w2))
            f[i] = min(max(fi, 0.0), fmax)
            f[j] = min(max(fi - net, 0.0), fmax)
        return np.array(f)


class TravelQuantiser:
    """Whole-microstep travel command with a dead band of ``hysteresis`` steps.

    Parameters
    ----------
    step_size : float
        Travel of one microstep [m] (0: pass the travel through).
    hysteresis : float
        The command moves to the nearest step only when the wanted travel is more than this
        many steps from the held one (0.5: plain rounding).
    """

    def __init__(self, step_size: float, hysteresis: float) -> None:
        self.h = step_size
        self.hysteresis = hysteresis
        self._held: list[float] | None = None

    def reset(self) -> None:
        """Forget the held command."""
        self._held = None

    def __call__(self, travel: FloatArray) -> FloatArray:
        """The travel command (N_t,) [m] for the wanted travel ``travel`` (N_t,) [m]."""
        if self.h <= 0:
            return travel
        h, band = self.h, self.hysteresis
        steps = [x / h for x in travel.tolist()]  # plain floats: 4 tendons, no numpy calls
        held = self._held
        if held is None:
            held = [_rint(x) for x in steps]
        held = [_rint(x) if abs(x - k) > band else k for x, k in zip(steps, held, strict=True)]
        self._held = held
        return np.array([k * h for k in held])


def _rint(x: float) -> float:
    """``numpy.rint`` of one float: the nearest integer, halves to even (non-finite kept)."""
    return float(round(x)) if math.isfinite(x) else x
