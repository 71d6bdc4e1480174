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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.qp import DaqpSolver, QuadraticProgram
from softwrist.errors import ConfigError
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.params import WristParams

__all__ = ["Allocation", "TendonAllocator"]

_new = object.__new__

FloatArray = NDArray[np.float64]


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
        self.B = actuation_matrix(params)
        n = t.count
        self.pretension = float(pretension)
        self._pre = np.full(n, float(pretension))
        self._lo = np.full(n, float(pretension))
        self._min = np.full(n, t.tension_min)
        self._max = np.full(n, t.tension_max)
        zero = np.zeros(2)
        self._exact = DaqpSolver(
            QuadraticProgram(np.eye(n), -self._pre, self.B, zero, zero, self._lo, self._max)
        )
        h = 2 * (self.B.T @ self.B) + 2 * mu * np.eye(n)
        self._mu = mu
        self._fit = DaqpSolver(QuadraticProgram(h, np.zeros(n), lb=self._min, ub=self._max))
        self._offset = self.B @ self._lo
        self._phi = np.asarray(t.angles)
        sets = _candidate_sets(self.B)
        # per candidate set: the inverse (i11, i12, i22) of B_S B_S^T and, per tendon,
        # (b_x, b_y, on, F_lo); Delta_i = b_i . lambda with lambda = inverse (Q - B F_lo).
        # Two stages, not the product B^T inverse: mirror-image tendons then get bit-identical
        # tensions, so an in-plane demand gives an exactly in-plane force.
        self._rows = [
            (
                (float(inv[0, 0]), float(inv[0, 1]), float(inv[1, 1])),
                tuple(
                    (float(bx), float(by), bool(on), float(lo))
                    for (bx, by), on, lo in zip(self.B.T, mask, self._lo, strict=True)
                ),
            )
            for _, mask, inv in sets
        ]
        thetas = np.array([s[0] for s in sets])
        # for each of 64 heading sectors, the candidate sets ordered by angular distance
        centres = -np.pi + (np.arange(64) + 0.5) * 2 * np.pi / 64
        self._by_heading = [
            [int(k) for k in np.argsort(np.abs(np.mod(thetas - c + np.pi, 2 * np.pi) - np.pi))]
            for c in centres
        ]
        self._off = (float(self._offset[0]), float(self._offset[1]))
        self._fmax = float(t.tension_max)
        self._last: int | None = None

    def _search(self, qx: float, qy: float) -> list[float] | None:
        """:meth:`_try` over the candidate sets, nearest the heading of ``(qx, qy)`` first."""
        heading = math.atan2(qy, qx)
        start = int((heading + math.pi) / (2 * math.pi) * len(self._by_heading))
        for k in self._by_heading[start % len(self._by_heading)]:
            f = self._try(k, qx, qy)
            if f is not None:
                self._last = k
                return f
        return None

    def _try(self, k: int, qx: float, qy: float) -> list[float] | None:
        """F_lo + Delta for candidate set ``k`` if its KKT sign conditions hold, else None; an
        empty list if they hold but a tension passes the upper limit."""
        out = []
        fmax = self._fmax
        (i11, i12, i22), rows = self._rows[k]
        lx = i11 * qx + i12 * qy
        ly = i12 * qx + i22 * qy
        for bx, by, on, lo in rows:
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
        dx, dy = qx - self._off[0], qy - self._off[1]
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
        if sol.ok:
            f = np.clip(sol.z, self._min, self._max)
            return Allocation(f, True, (qx, qy), self.B)
        self._fit.update(f=-2 * (self.B.T @ qv) - 2 * self._mu * self._pre)
        fit = self._fit.solve()
        f = np.clip(fit.z, self._min, self._max) if fit.ok else self._pre.copy()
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
