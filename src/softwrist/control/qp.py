"""Dense convex quadratic programs and a warm-started DAQP adapter.

The problem solved is

.. math::

    \\min_z \\tfrac12 z^T H z + f^T z \\quad \\text{s.t.} \\quad
    \\text{lower} \\le A z \\le \\text{upper}, \\qquad lb \\le z \\le ub,

with ``z`` of length ``n`` and ``mc`` general (two-sided) constraints. Infinite bounds are
allowed and mean "no bound". :class:`QuadraticProgram` is the validated data, :class:`DaqpSolver`
the solver adapter (set up once with the fixed matrices ``H`` and ``A``, then only the vectors
``f`` and the bounds change between solves), :class:`QPSolution` the typed result.

Constraint indexing, used for the active set and the multipliers, follows DAQP: the ``n`` simple
bounds come first, then the ``mc`` rows of ``A``.

:func:`qp_backend` swaps the ``daqp.Model`` behind every :class:`DaqpSolver` built inside a
``with`` block for another object with its interface (``setup``, ``update``, ``solve``,
``settings``): the one seam through which a test runs a whole controller on another solver,
e.g. the exported C solver (:class:`softwrist.export.qp_solver.CQPModel`).
"""

from __future__ import annotations

import contextlib
import enum
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import daqp
import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError, SolverError

__all__ = [
    "DAQP_INF", "DaqpSolver", "QPSolution", "QPStatus", "QuadraticProgram", "qp_backend",
]  # fmt: skip

FloatArray = NDArray[np.float64]

DAQP_INF = 1e30
"""Magnitude DAQP treats as an infinite bound; infinite bounds are clipped to it."""


#: What :class:`DaqpSolver` builds its model with (``daqp.Model`` outside :func:`qp_backend`).
_backend: list[Callable[[], Any]] = [daqp.Model]


@contextlib.contextmanager
def qp_backend(factory: Callable[[], Any]) -> Iterator[None]:
    """Build every :class:`DaqpSolver` made inside the block on ``factory()`` instead of
    ``daqp.Model()``.

    Parameters
    ----------
    factory : callable
        Returns an object with ``daqp.Model``'s interface: ``setup(H, f, A, bupper, blower,
        sense) -> (flag, time)``, ``update(f=, bupper=, blower=, sense=)``, ``solve() -> (x,
        fval, flag, info)`` with ``info["iterations"]`` and ``info["lam"]``, and a ``settings``
        dict property (``primal_tol``, ``iter_limit``).
    """
    _backend.append(factory)
    try:
        yield
    finally:
        _backend.pop()


class QPStatus(enum.Enum):
    """Termination status of a QP solve (DAQP exit flags, plus ``SETUP_FAILED``)."""

    OPTIMAL = 1
    SOFT_OPTIMAL = 2
    INFEASIBLE = -1
    CYCLING = -2
    UNBOUNDED = -3
    ITERATION_LIMIT = -4
    NONCONVEX = -5
    OVERDETERMINED_INITIAL = -6
    TIME_LIMIT = -7
    UNKNOWN = -100

    @property
    def ok(self) -> bool:
        """True when the solution is optimal (``OPTIMAL`` or ``SOFT_OPTIMAL``)."""
        return self in _OK_STATUSES

    @classmethod
    def from_exitflag(cls, flag: int) -> QPStatus:
        """Map a DAQP integer exit flag to a status (``UNKNOWN`` if unrecognised)."""
        return _STATUS_BY_FLAG.get(int(flag), cls.UNKNOWN)


_STATUS_BY_FLAG = {s.value: s for s in QPStatus}
_OK_STATUSES = frozenset((QPStatus.OPTIMAL, QPStatus.SOFT_OPTIMAL))


def _vector(name: str, value: ArrayLike | None, n: int, fill: float) -> FloatArray:
    """Return ``value`` as a float vector of length ``n`` (``fill`` if None); no NaN allowed."""
    if value is None:
        return np.full(n, fill, dtype=np.float64)
    out = np.array(value, dtype=np.float64)
    if out.shape != (n,):
        raise ConfigError(f"{name} must have shape ({n},), got {out.shape}")
    if np.isnan(out).any():
        raise ConfigError(f"{name} must not contain NaN")
    return out


def _check_ordered(lo_name: str, lo: FloatArray, hi_name: str, hi: FloatArray) -> None:
    """Raise :class:`ConfigError` if some ``lo[i] > hi[i]``."""
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ConfigError(
            f"{lo_name}[{i}] = {lo[i]} exceeds {hi_name}[{i}] = {hi[i]}; "
            f"need {lo_name} <= {hi_name}"
        )


@dataclass(frozen=True, eq=False, init=False)
class QuadraticProgram:
    """Validated data of the dense QP ``min 0.5 z'Hz + f'z, lower <= Az <= upper, lb <= z <= ub``.

    Parameters
    ----------
    H : array_like, shape (n, n)
        Symmetric positive semidefinite Hessian.
    f : array_like, shape (n,)
        Linear cost.
    A : array_like, shape (mc, n), optional
        General constraint matrix (default: no general constraints, ``mc = 0``).
    lower, upper : array_like, shape (mc,), optional
        Bounds on ``A z`` (default ``-inf`` / ``+inf``); ``lower <= upper``.
    lb, ub : array_like, shape (n,), optional
        Simple bounds on ``z`` (default ``-inf`` / ``+inf``); ``lb <= ub``.

    Raises
    ------
    ConfigError
        On a wrong shape, a non-finite ``H``/``f``/``A``, a non-symmetric or indefinite ``H``,
        NaN bounds or crossed bounds. The message names the field.
    """

    H: FloatArray
    f: FloatArray
    A: FloatArray
    lower: FloatArray
    upper: FloatArray
    lb: FloatArray
    ub: FloatArray

    def __init__(
        self,
        H: ArrayLike,
        f: ArrayLike,
        A: ArrayLike | None = None,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> None:
        h = np.array(H, dtype=np.float64)
        if h.ndim != 2 or h.shape[0] != h.shape[1] or h.shape[0] == 0:
            raise ConfigError(f"H must be a non-empty square matrix, got shape {h.shape}")
        n = h.shape[0]
        _check_hessian(h)
        a = np.zeros((0, n)) if A is None or np.size(A) == 0 else np.array(A, dtype=np.float64)
        if a.ndim != 2 or a.shape[1] != n:
            raise ConfigError(f"A must have shape (mc, {n}), got {a.shape}")
        if not np.isfinite(a).all():
            raise ConfigError("A must be finite")
        mc = a.shape[0]
        values = {
            "H": h,
            "f": _vector("f", f, n, 0.0),
            "A": a,
            "lower": _vector("lower", lower, mc, -np.inf),
            "upper": _vector("upper", upper, mc, np.inf),
            "lb": _vector("lb", lb, n, -np.inf),
            "ub": _vector("ub", ub, n, np.inf),
        }
        if not np.isfinite(values["f"]).all():
            raise ConfigError("f must be finite")
        _check_ordered("lower", values["lower"], "upper", values["upper"])
        _check_ordered("lb", values["lb"], "ub", values["ub"])
        for key, value in values.items():
            value.setflags(write=False)
            object.__setattr__(self, key, value)

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return int(self.H.shape[0])

    @property
    def mc(self) -> int:
        """Number of general constraints (rows of ``A``)."""
        return int(self.A.shape[0])

    def objective(self, z: ArrayLike) -> float:
        """Cost ``0.5 z'Hz + f'z`` of a point ``z`` of shape (n,)."""
        zz = np.asarray(z, dtype=np.float64)
        return float(0.5 * zz @ self.H @ zz + self.f @ zz)

    def max_violation(self, z: ArrayLike) -> float:
        """Largest constraint violation of ``z`` (0 if feasible), in the constraints' units."""
        zz = np.asarray(z, dtype=np.float64)
        az = self.A @ zz
        parts = [self.lb - zz, zz - self.ub, self.lower - az, az - self.upper, np.zeros(1)]
        return float(np.max(np.concatenate(parts)))


def _check_hessian(H: FloatArray) -> None:
    """Raise :class:`ConfigError` unless ``H`` is finite, symmetric and positive semidefinite."""
    if not np.isfinite(H).all():
        raise ConfigError("H must be finite")
    scale = max(1.0, float(np.abs(H).max()))
    if np.abs(H - H.T).max() > 1e-9 * scale:
        raise ConfigError("H must be symmetric (|H - H^T| <= 1e-9 max|H|)")
    min_eig = float(np.linalg.eigvalsh(H).min())
    if min_eig < -1e-9 * scale:
        raise ConfigError(f"H must be positive semidefinite, smallest eigenvalue {min_eig:.3g}")


@dataclass(frozen=True, eq=False)
class QPSolution:
    """Result of one QP solve.

    Attributes
    ----------
    z : ndarray, shape (n,)
        Minimiser; all NaN when ``status`` is not ok.
    status : QPStatus
        Termination status.
    iterations : int
        Active-set iterations of this solve.
    solve_time_s : float
        Wall-clock time of the solver call [s] (DAQP solve plus the adapter's data transfer).
    duals : ndarray, shape (n + mc,)
        Lagrange multipliers, simple bounds ``0..n-1`` first, then the rows of ``A`` as
        ``n..n+mc-1`` (positive: upper bound active, negative: lower bound active).
    objective : float
        ``0.5 z'Hz + f'z`` at the solution (NaN when not ok).
    """

    z: FloatArray
    status: QPStatus
    iterations: int
    solve_time_s: float
    duals: FloatArray
    objective: float

    @property
    def ok(self) -> bool:
        """True when the solve ended optimal."""
        return self.status in _OK_STATUSES

    @property
    def active_set(self) -> NDArray[np.intp]:
        """Indices of the active constraints (nonzero multipliers), in ``duals`` indexing."""
        return np.flatnonzero(self.duals)


class DaqpSolver:
    """Warm-started DAQP adapter: set up once with ``H`` and ``A``, update only vectors.

    Each :meth:`solve` starts from the working set of the previous successful solve (DAQP keeps
    it in its workspace when only ``f`` and the bounds change); after a failed solve, or after
    :meth:`reset_warm_start`, the next solve starts cold. A failed solve never raises: it
    returns a :class:`QPSolution` whose ``status`` says why.

    Parameters
    ----------
    qp : QuadraticProgram
        Problem whose ``H`` and ``A`` are fixed for the solver's lifetime; its vectors are the
        initial ``f`` and bounds.
    primal_tol : float, optional
        DAQP primal feasibility tolerance (default 1e-9: with a 1e5 slack weight DAQP's
        default 1e-6 shifts the MPC solution by up to 4e-4).
    iter_limit : int, optional
        Maximum active-set iterations per solve (default 1000).
    warm_start : bool, optional
        Reuse the previous working set (default True); False forces cold starts.

    Raises
    ------
    ConfigError
        If a setting is out of range.
    SolverError
        If DAQP rejects the problem at setup.
    """

    def __init__(
        self,
        qp: QuadraticProgram,
        *,
        primal_tol: float = 1e-9,
        iter_limit: int = 1000,
        warm_start: bool = True,
    ) -> None:
        if not (np.isfinite(primal_tol) and primal_tol > 0):
            raise ConfigError(f"primal_tol must be finite and > 0, got {primal_tol}")
        if int(iter_limit) != iter_limit or iter_limit < 1:
            raise ConfigError(f"iter_limit must be an integer >= 1, got {iter_limit}")
        self._n, self._mc = qp.n, qp.mc
        self._warm = bool(warm_start)
        self._f = np.array(qp.f)
        self._bupper = np.clip(np.concatenate((qp.ub, qp.upper)), -DAQP_INF, DAQP_INF)
        self._blower = np.clip(np.concatenate((qp.lb, qp.lower)), -DAQP_INF, DAQP_INF)
        self._cold_sense = np.zeros(self._n + self._mc, dtype=np.intc)
        self._model = _backend[-1]()
        flag, _ = self._model.setup(
            np.array(qp.H, order="C"),
            self._f,
            np.array(qp.A, order="C"),
            self._bupper,
            self._blower,
            self._cold_sense.copy(),
        )
        if flag < 0:
            raise SolverError(
                f"DAQP setup failed with exit flag {flag} ({QPStatus.from_exitflag(flag).name})"
            )
        self._model.settings = {"primal_tol": float(primal_tol), "iter_limit": int(iter_limit)}

    @property
    def n(self) -> int:
        """Number of decision variables."""
        return self._n

    @property
    def mc(self) -> int:
        """Number of general constraints."""
        return self._mc

    @property
    def model(self) -> Any:
        """The underlying ``daqp.Model``, for a caller's own hot loop.

        A caller that drives ``update``/``solve`` on it directly bypasses the shape checks and
        the :class:`QPSolution` construction; it must pass float64 contiguous vectors clipped to
        ``±DAQP_INF`` and call :meth:`reset_warm_start` after a failed solve, as :meth:`solve`
        does.
        """
        return self._model

    @property
    def settings(self) -> dict[str, float]:
        """A copy of the DAQP settings in use (``primal_tol``, ``iter_limit``, ...)."""
        return dict(self._model.settings)

    def update(
        self,
        f: ArrayLike | None = None,
        lower: ArrayLike | None = None,
        upper: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> None:
        """Replace some of the vectors ``f`` (n,), ``lower``/``upper`` (mc,), ``lb``/``ub`` (n,).

        Arguments left as None keep their previous value. Infinite bounds are clipped to
        ``±DAQP_INF``.

        Raises
        ------
        ConfigError
            If a vector has the wrong shape or contains NaN.
        """
        n = self._n
        if f is not None:
            self._f = _vector("f", f, n, 0.0).copy()
        for name, value, target, start in (
            ("lb", lb, self._blower, 0),
            ("ub", ub, self._bupper, 0),
            ("lower", lower, self._blower, n),
            ("upper", upper, self._bupper, n),
        ):
            if value is not None:
                size = n if start == 0 else self._mc
                target[start : start + size] = np.clip(
                    _vector(name, value, size, 0.0), -DAQP_INF, DAQP_INF
                )
        self.update_stacked(self._f, self._bupper, self._blower)

    def update_stacked(self, f: FloatArray, bupper: FloatArray, blower: FloatArray) -> None:
        """Fast path: set ``f`` (n,) and the DAQP-stacked bounds ``[ub; upper]``, ``[lb; lower]``.

        The stacked vectors have shape (n + mc,) and must already be float64, contiguous and
        clipped to ``±DAQP_INF``; only their shapes are checked (this is the per-step MPC path).

        Raises
        ------
        ConfigError
            If a shape is wrong.
        """
        m = self._n + self._mc
        if f.shape != (self._n,) or bupper.shape != (m,) or blower.shape != (m,):
            raise ConfigError(
                f"update_stacked expects f ({self._n},), bupper and blower ({m},); got "
                f"{f.shape}, {bupper.shape}, {blower.shape}"
            )
        if self._warm:
            self._model.update(f=f, bupper=bupper, blower=blower)
        else:
            self._model.update(f=f, bupper=bupper, blower=blower, sense=self._cold_sense.copy())

    def reset_warm_start(self) -> None:
        """Make the next solve start from an empty working set."""
        self._model.update(sense=self._cold_sense.copy())

    def solve(self) -> QPSolution:
        """Solve the current problem; never raises on an infeasible or failed solve.

        Returns
        -------
        QPSolution
            ``z`` (n,), status, iterations, time [s], active set and multipliers (n + mc,).
        """
        t0 = time.perf_counter()
        x, fval, flag, info = self._model.solve()
        elapsed = time.perf_counter() - t0
        status = _STATUS_BY_FLAG.get(flag, QPStatus.UNKNOWN)
        if flag <= 0:
            self.reset_warm_start()
            x = np.full(self._n, np.nan)
            fval = np.nan
        return QPSolution(x, status, info["iterations"], elapsed, info["lam"], fval)
