"""Tendon tension allocation: a generalised force becomes non-negative tendon tensions.

Given the generalised force wanted in curvature coordinates, Q (2,) [N m], find tensions
F (N_t,) [N] with B F = Q (B from :func:`softwrist.model.dynamics.actuation_matrix`) that stay
within the tendon limits and as close as possible to the pretension:

    min_F  1/2 |F - F_pre|^2   s.t.  B F = Q,   max(F_min, F_pre) <= F <= F_max.

With the wrist's diagonal tendons and Q in the ulnar direction this gives the antagonists the
pretension and the agonist pair F_pre + Q / (sqrt 2 r) each (docs/model.md Sections 4.2, 7.1). When
the limits make Q unreachable, the allocation falls back to the bounded least-squares fit

    min_F  |B F - Q|^2 + mu |F - F_pre|^2   s.t.  F_min <= F <= F_max

and says so (``reachable`` False). Both QPs are set up once and solved warm with DAQP.

Fast path: with F = F_lo + Delta the first problem is min |Delta|^2, B Delta = Q - B F_lo,
Delta >= 0, whose KKT solution is Delta = max(0, B^T lambda) for a lambda in R^2. The tendons
with Delta > 0 are those on one side of a line through the origin, so there are at most 2 N_t
candidate sets; each is a 2x2 solve, precomputed once. The first candidate tried is the one
facing the demanded force; DAQP is used only when an upper limit is reached.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.qp import DaqpSolver, QuadraticProgram
from softwrist.errors import ConfigError
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.params import WristParams
from softwrist.model.table import frozen_array

__all__ = ["Allocation", "AllocationTable", "TendonAllocator"]

_new = object.__new__

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


@dataclass(frozen=True, eq=False)
class Allocation:
    """Result of one allocation.

    Attributes
    ----------
    tensions : ndarray, shape (N_t,)
        Tendon tensions [N], in the order of ``WristParams.tendons.angles``.
    reachable : bool
        False when the limits made the demanded force unreachable.
    demand_xy : tuple of float
        The demanded generalised force Q = (Q_x, Q_y) [N m] (``demand`` as an array).
    B : ndarray, shape (2, N_t)
        The actuation map used.
    """

    tensions: FloatArray
    reachable: bool
    demand_xy: tuple[float, float]
    B: FloatArray

    @property
    def demand(self) -> FloatArray:
        """The demanded generalised force Q [N m], shape (2,)."""
        return np.array(self.demand_xy)

    @property
    def residual(self) -> FloatArray:
        """B F - Q [N m], shape (2,) (zero to rounding when reachable)."""
        return np.asarray(self.B @ self.tensions - self.demand, dtype=float)


@dataclass(frozen=True, eq=False)
class AllocationTable:
    """The numbers :class:`TendonAllocator` computes with (its ``table``; module docstring).

    Attributes
    ----------
    B : ndarray, shape (2, N_t), read-only
        Actuation map [m].
    inverses : ndarray, shape (n_sets, 3), read-only
        ``(i11, i12, i22)`` of ``(B_S B_S^T)^-1`` per candidate set S [1/m^2].
    on : ndarray of int, shape (n_sets, N_t), read-only
        1 where a tendon is in the set.
    by_heading : ndarray of int, shape (64, n_sets), read-only
        Candidate sets nearest each heading sector first (sector k: headings
        [-pi + 2 pi k / 64, -pi + 2 pi (k + 1) / 64) of Q - B F_lo).
    lo : ndarray, shape (N_t,), read-only
        Lower bound F_lo = max(F_min, F_pre) of the exact problem [N].
    t_min, t_max : ndarray, shape (N_t,), read-only
        Tendon limits [N].
    pre : ndarray, shape (N_t,), read-only
        Pretension F_pre [N].
    offset : ndarray, shape (2,), read-only
        ``B @ lo`` [N m].
    mu : float
        Regularisation of the fallback least-squares fit [m^2].
    """

    B: FloatArray
    inverses: FloatArray
    on: IntArray
    by_heading: IntArray
    lo: FloatArray
    t_min: FloatArray
    t_max: FloatArray
    pre: FloatArray
    offset: FloatArray
    mu: float

    @property
    def fit_H(self) -> FloatArray:
        """Hessian ``2 B^T B + 2 mu I`` (N_t, N_t) of the fallback fit [m^2]."""
        return np.asarray(2 * (self.B.T @ self.B) + 2 * self.mu * np.eye(self.B.shape[1]))

    @cached_property
    def rows(
        self,
    ) -> tuple[
        tuple[tuple[float, float, float], tuple[tuple[float, float, bool, float, float], ...]],
        ...,
    ]:
        """Per candidate set: ``(i11, i12, i22)`` and per tendon ``(b_x, b_y, on, F_lo,
        F_max)``, as floats (the scalar fast path iterates these)."""
        cols = [(float(bx), float(by)) for bx, by in self.B.T]
        return tuple(
            (
                (float(inv[0]), float(inv[1]), float(inv[2])),
                tuple(
                    (bx, by, bool(on), float(lo), float(hi))
                    for (bx, by), on, lo, hi in zip(cols, mask, self.lo, self.t_max, strict=True)
                ),
            )
            for inv, mask in zip(self.inverses, self.on, strict=True)
        )

    @cached_property
    def heading_order(self) -> tuple[tuple[int, ...], ...]:
        """:attr:`by_heading` as tuples of int."""
        return tuple(tuple(int(k) for k in row) for row in self.by_heading)

    @cached_property
    def offset_xy(self) -> tuple[float, float]:
        """:attr:`offset` as two floats [N m]."""
        return float(self.offset[0]), float(self.offset[1])


class TendonAllocator:
    """Allocate tendon tensions for a demanded generalised force (module docstring).

    Parameters
    ----------
    params : WristParams
        The wrist whose tendon layout and limits are used.
    pretension : float
        Pretension F_pre [N], within the tendon limits.
    mu : float
        Regularisation of the fallback least-squares fit [m^2] (small).
    """

    def __init__(self, params: WristParams, pretension: float = 1.0, mu: float = 1e-9) -> None:
        t = params.tendons
        if not t.tension_min <= pretension <= t.tension_max:
            raise ConfigError(
                f"pretension = {pretension:g} N is out of range; allowed "
                f"[{t.tension_min:g}, {t.tension_max:g}] N (the tendon limits)"
            )
        b = actuation_matrix(params)
        n = t.count
        self.pretension = float(pretension)
        lo = np.full(n, float(pretension))
        sets = _candidate_sets(b)
        thetas = np.array([s[0] for s in sets])
        # for each of 64 heading sectors, the candidate sets ordered by angular distance
        centres = -np.pi + (np.arange(64) + 0.5) * 2 * np.pi / 64
        order = [np.argsort(np.abs(np.mod(thetas - c + np.pi, 2 * np.pi) - np.pi)) for c in centres]
        # per candidate set the inverse (i11, i12, i22) of B_S B_S^T; Delta_i = b_i . lambda
        # with lambda = inverse (Q - B F_lo). Two stages, not the product B^T inverse:
        # mirror-image tendons then get bit-identical tensions, so an in-plane demand gives an
        # exactly in-plane force.
        self.table = AllocationTable(
            B=frozen_array(b),
            inverses=frozen_array([(inv[0, 0], inv[0, 1], inv[1, 1]) for _, _, inv in sets]),
            on=frozen_array([mask for _, mask, _ in sets], dtype=np.intp),
            by_heading=frozen_array(order, dtype=np.intp),
            lo=frozen_array(lo),
            t_min=frozen_array(np.full(n, t.tension_min)),
            t_max=frozen_array(np.full(n, t.tension_max)),
            pre=frozen_array(np.full(n, float(pretension))),
            offset=frozen_array(b @ lo),
            mu=float(mu),
        )
        tab = self.table
        zero = np.zeros(2)
        self._exact = DaqpSolver(
            QuadraticProgram(np.eye(n), -tab.pre, tab.B, zero, zero, tab.lo, tab.t_max)
        )
        self._fit = DaqpSolver(QuadraticProgram(tab.fit_H, np.zeros(n), lb=tab.t_min, ub=tab.t_max))
        self._last: int | None = None

    @property
    def B(self) -> FloatArray:
        """Actuation map (2, N_t) [m] (``table.B``, read-only)."""
        return self.table.B

    def _search(self, qx: float, qy: float) -> list[float] | None:
        """:meth:`_try` over the candidate sets, nearest the heading of ``(qx, qy)`` first."""
        heading = math.atan2(qy, qx)
        order = self.table.heading_order
        start = int((heading + math.pi) / (2 * math.pi) * len(order))
        for k in order[start % len(order)]:
            f = self._try(k, qx, qy)
            if f is not None:
                self._last = k
                return f
        return None

    def _try(self, k: int, qx: float, qy: float) -> list[float] | None:
        """F_lo + Delta for candidate set ``k`` if its KKT sign conditions hold, else None; an
        empty list if they hold but a tension passes the upper limit."""
        out = []
        (i11, i12, i22), rows = self.table.rows[k]
        lx = i11 * qx + i12 * qy
        ly = i12 * qx + i22 * qy
        for bx, by, on, lo, fmax in rows:
            g = bx * lx + by * ly
            if on:
                if g < -1e-12:
                    return None
                f = lo + g if g > 0.0 else lo
                if f > fmax:
                    return []
                out.append(f)
            elif g > 1e-12:
                return None
            else:
                out.append(lo)
        return out

    def allocate(self, q: ArrayLike) -> Allocation:
        """Tensions for the generalised force ``q`` (2,) [N m] in (ux, uy) coordinates."""
        if isinstance(q, tuple):
            return self.allocate_xy(float(q[0]), float(q[1]))
        qa = np.asarray(q, dtype=float)
        return self.allocate_xy(float(qa[0]), float(qa[1]))

    def allocate_xy(self, qx: float, qy: float) -> Allocation:
        """:meth:`allocate` for ``q = (qx, qy)`` given as two floats [N m] (the hot path)."""
        # Fast path (plain floats: this runs inside the simulator's integrator and the rig's
        # inner loop): the active set of the last call, else a search; an empty list means the
        # lower-bounded solution passes an upper limit, which DAQP handles below.
        off = self.table.offset_xy
        dx, dy = qx - off[0], qy - off[1]
        fast = None if self._last is None else self._try(self._last, dx, dy)
        if fast is None:
            fast = self._search(dx, dy)
        if fast:
            # Same as Allocation(...) without the frozen __setattr__ per field (hot path).
            out = _new(Allocation)
            d = out.__dict__
            d["tensions"], d["reachable"], d["demand_xy"], d["B"] = (
                np.array(fast),
                True,
                (qx, qy),
                self.B,
            )
            return out
        qv = np.array([qx, qy], dtype=float)
        self._exact.update(lower=qv, upper=qv)
        sol = self._exact.solve()
        tab = self.table
        if sol.ok:
            f = np.clip(sol.z, tab.t_min, tab.t_max)
            return Allocation(f, True, (qx, qy), self.B)
        self._fit.update(f=-2 * (tab.B.T @ qv) - 2 * tab.mu * tab.pre)
        fit = self._fit.solve()
        f = np.clip(fit.z, tab.t_min, tab.t_max) if fit.ok else tab.pre.copy()
        return Allocation(f, False, (qx, qy), self.B)


def _candidate_sets(b: FloatArray) -> list[tuple[float, NDArray[np.bool_], FloatArray]]:
    """Active tendon sets {i: n_i . e(theta) > 0} over all directions theta, with the inverse of
    B_S B_S^T (2x2) for the sets that span the plane: (theta, mask, inverse)."""
    out: list[tuple[float, NDArray[np.bool_], FloatArray]] = []
    seen: set[bytes] = set()
    for theta in np.linspace(-np.pi, np.pi, 720, endpoint=False):
        mask = (b.T @ np.array([np.cos(theta), np.sin(theta)])) > 1e-12
        key = mask.tobytes()
        if key in seen:
            continue
        seen.add(key)
        bs = b[:, mask]
        gram = bs @ bs.T
        if np.linalg.matrix_rank(gram) == 2:
            out.append((float(theta), mask, np.asarray(np.linalg.inv(gram), dtype=float)))
    return out
