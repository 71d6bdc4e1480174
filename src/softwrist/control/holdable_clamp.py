"""The holdable clamp: a reference the tendons cannot hold is clamped, not chased.

At the measured gravity g_b (socket frame) and held mass m, a pose u = alpha (cos gamma,
sin gamma) is holdable when tensions within [F_pre, F_max - margin] balance the springs and
gravity, B F = kb u + grad V(u; g_b, m) (:mod:`softwrist.model.holdable`, docs/holdable.md).
:class:`HoldableClamp` takes each reference pose and, when it is beyond the holdable set,
returns the nearest holdable pose in the same bending direction: the largest alpha reached
from the straight wrist through holdable poses, in the direction gamma of the reference (what
:func:`~softwrist.model.holdable.holdable_alpha` finds with the LP).

It answers the LP without solving one, for every pose of an MPC preview at once: the
reachable forces are a polygon (:class:`~softwrist.model.holdable.ForcePolygon`, exact) and
the demand comes from the gravity profile tabulated every 0.25 deg
(:class:`~softwrist.model.holdable.DemandTable`); a pose beyond the polygon is scanned from
the straight wrist over the table's nodes, and the first unholdable node bisected to
:data:`~softwrist.model.holdable.BOUNDARY_TOL`, all poses together. The bend found agrees
with the LP's :func:`~softwrist.model.holdable.holdable_alpha` within :data:`TOLERANCE`
(tested on random gravity, mass, direction and margin). Bends beyond 90 deg are clamped to
90 deg at most (the table's range).

The margin keeps the clamped pose off the boundary, where a tendon sits exactly at its limit
and any disturbance the observer corrects would ask for more: the controller then holds the
clamp with every tendon ``margin`` below ``tension_max`` at rest (margin 0: the holdable set
of docs/holdable.md itself). Each call records whether it clamped (:attr:`clamped`) and by how
much (:attr:`shortfall`), for the step's report.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.holdable import BOUNDARY_TOL, DemandTable, ForcePolygon
from softwrist.model.params import WristParams, check_range

__all__ = ["DEFAULT_MARGIN", "TOLERANCE", "HoldableClamp"]

FloatArray = NDArray[np.float64]
#: Tension kept in reserve below the tendon limit at a clamped pose [N].
DEFAULT_MARGIN = 1.0
#: The clamp's bend against the LP's holdable_alpha [rad]: the bisection's width twice.
TOLERANCE = 2 * BOUNDARY_TOL


class HoldableClamp:
    """Clamp reference poses to the holdable set at a wrist's gravity (module docstring).

    Parameters
    ----------
    pretension : float
        The least tension [N].
    margin : float
        Tension reserve below ``tension_max`` [N], in [0, tension_max - pretension).

    Attributes
    ----------
    clamped : bool
        Whether the last :meth:`clamp` changed its pose.
    shortfall : float
        The reference's bend beyond the clamp in the last call [rad] (0: none).
    """

    def __init__(self, pretension: float = 2.0, margin: float = DEFAULT_MARGIN) -> None:
        self.pretension = float(pretension)
        self.margin = float(margin)
        self.clamped = False
        self.shortfall = 0.0
        self._key: object = None
        self._polygon: ForcePolygon | None = None
        self._table: DemandTable | None = None

    def _setup(self, wrist: WristParams) -> tuple[ForcePolygon, DemandTable]:
        """The polygon at the margin's tendon limit and the demand table of ``wrist``'s masses
        (kept while they stay the same: gravity is an argument of the table)."""
        key = replace(wrist, gravity=(0.0, 0.0, 0.0))
        if key != self._key or self._polygon is None or self._table is None:
            t = wrist.tendons
            check_range("holdable margin", self.margin, 0.0, t.tension_max - self.pretension,
                        high_open=True, unit="N")  # fmt: skip
            reduced = replace(t, tension_max=t.tension_max - self.margin)
            self._polygon = ForcePolygon(replace(wrist, tendons=reduced), self.pretension)
            self._table = DemandTable(wrist)
            self._key = key
        return self._polygon, self._table

    def limits(self, wrist: WristParams, gamma: ArrayLike, alpha: ArrayLike) -> FloatArray:
        """The holdable bends [rad], shape (n,), in directions ``gamma`` (n,) [rad] up to
        ``alpha`` (n,) [rad] for ``wrist`` (its gravity on and its payload the hand plus any
        held object): each ``alpha`` itself where it is holdable, else the boundary (module
        docstring)."""
        poly, table = self._setup(wrist)
        g = np.asarray(wrist.gravity, dtype=float)
        gm = np.atleast_1d(np.asarray(gamma, dtype=float))
        want = np.atleast_1d(np.asarray(alpha, dtype=float))
        top = np.minimum(want, math.pi / 2)
        out = top.copy()
        ok = poly.margin(table.demand(top, gm, g)) >= -poly.TOL
        beyond = np.flatnonzero(~ok)
        if beyond.size == 0:
            return out
        gb, ab = gm[beyond], top[beyond]
        nodes = table.alpha
        # the nodes below each bend, then the bend itself (unholdable), scanned from straight
        bad = poly.margin(table.demand(nodes[None, :], gb[:, None], g)) < -poly.TOL
        bad |= nodes[None, :] >= ab[:, None]
        first = np.argmax(bad, axis=1)  # a True exists: the node at or beyond the bend
        # (first 0: the straight wrist itself is unholdable, and the bend found is 0)
        lo = np.where(first > 0, nodes[np.maximum(first - 1, 0)], 0.0)
        hi = np.minimum(nodes[first], ab)
        while float(np.max(hi - lo)) > BOUNDARY_TOL:
            mid = 0.5 * (lo + hi)
            good = poly.margin(table.demand(mid, gb, g)) >= -poly.TOL
            lo, hi = np.where(good, mid, lo), np.where(good, hi, mid)
        out[beyond] = lo
        return out

    def limit(self, wrist: WristParams, gamma: float, alpha: float) -> float:
        """The holdable bend [rad] in direction ``gamma`` [rad] up to ``alpha`` [rad] (one pose
        of :meth:`limits`)."""
        return float(self.limits(wrist, [gamma], [alpha])[0])

    def clamp(self, wrist: WristParams, u: FloatArray) -> FloatArray:
        """The reference poses ``u`` (n, 2) [rad], each clamped to the holdable set of
        ``wrist`` along its own direction; sets :attr:`clamped` and :attr:`shortfall`."""
        out = np.array(u, dtype=float, copy=True).reshape(-1, 2)
        alphas = np.hypot(out[:, 0], out[:, 1])
        bent = alphas >= 1e-9
        short = 0.0
        if np.any(bent):
            ab = alphas[bent]
            a = self.limits(wrist, np.arctan2(out[bent, 1], out[bent, 0]), ab)
            out[bent] *= (np.minimum(a, ab) / ab)[:, None]
            short = float(np.max(ab - np.minimum(a, ab)))
        self.clamped, self.shortfall = short > 0.0, short
        return out
