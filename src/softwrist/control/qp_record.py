"""Record the quadratic programs the Python designs solve, for checking a C solver against DAQP.

:func:`recording` wraps :class:`~softwrist.control.qp.DaqpSolver` for the duration of a
``with`` block: every solver set up inside it gets a :class:`RecordedSolver` holding its fixed
``H`` and ``A`` and, in order, every solve (the vectors passed to DAQP and DAQP's answer) and
every forgotten working set. Replaying a sequence in order reproduces DAQP's warm-start path.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.control.qp import DaqpSolver, QuadraticProgram

__all__ = ["RecordedSolve", "RecordedSolver", "recording"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RecordedSolve:
    """One solve: DAQP's stacked vectors and its answer.

    Attributes
    ----------
    f : ndarray, shape (n,)
    bupper, blower : ndarray, shape (n + mc,)
        Simple bounds first, then the rows of ``A`` (clipped to ``±DAQP_INF``).
    x : ndarray, shape (n,)
        DAQP's minimiser (NaN when it failed).
    lam : ndarray, shape (n + mc,)
        DAQP's multipliers.
    status : int
        DAQP's exit flag.
    warm : bool
        The solve started from the previous working set (False: after a reset or a failure).
    """

    f: FloatArray
    bupper: FloatArray
    blower: FloatArray
    x: FloatArray
    lam: FloatArray
    status: int
    warm: bool


@dataclass
class RecordedSolver:
    """A solver's fixed matrices and its solves in order.

    Attributes
    ----------
    H : ndarray, shape (n, n)
    A : ndarray, shape (mc, n)
    solves : list of RecordedSolve
    """

    H: FloatArray
    A: FloatArray
    solves: list[RecordedSolve] = field(default_factory=list)

    @property
    def n(self) -> int:
        """Number of variables (and of simple bounds)."""
        return int(self.H.shape[0])

    @property
    def m(self) -> int:
        """Number of constraints: ``n`` simple bounds plus the rows of ``A``."""
        return self.n + int(self.A.shape[0])


class _RecordingModel:
    """A ``daqp.Model`` stand-in that passes every call through and records each solve."""

    def __init__(self, model: Any, record: RecordedSolver, f: FloatArray, bu: FloatArray,
                 bl: FloatArray) -> None:  # fmt: skip
        object.__setattr__(self, "_inner", model)
        object.__setattr__(self, "_record", record)
        object.__setattr__(self, "_vectors", {"f": f, "bupper": bu, "blower": bl})
        object.__setattr__(self, "_warm", False)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._inner, name, value)

    def update(self, **kw: Any) -> Any:
        for key in ("f", "bupper", "blower"):
            if kw.get(key) is not None:
                self._vectors[key] = np.array(kw[key], dtype=np.float64)
        if kw.get("sense") is not None:
            object.__setattr__(self, "_warm", False)
        return self._inner.update(**kw)

    def solve(self) -> Any:
        out = self._inner.solve()
        x, _, flag, info = out
        v = self._vectors
        self._record.solves.append(
            RecordedSolve(v["f"], v["bupper"], v["blower"], np.array(x, dtype=np.float64),
                          np.array(info["lam"], dtype=np.float64), int(flag), self._warm)
        )  # fmt: skip
        object.__setattr__(self, "_warm", int(flag) > 0)
        return out


@contextmanager
def recording() -> Iterator[list[RecordedSolver]]:
    """Record every :class:`DaqpSolver` set up and solved inside the block.

    Yields
    ------
    list of RecordedSolver
        Filled as the block runs, one entry per solver in order of setup.
    """
    solvers: list[RecordedSolver] = []
    init = DaqpSolver.__init__

    def rec_init(self: DaqpSolver, qp: QuadraticProgram, **kw: Any) -> None:
        init(self, qp, **kw)
        r = RecordedSolver(np.array(qp.H), np.array(qp.A).reshape(qp.mc, qp.n))
        solvers.append(r)
        self._model = _RecordingModel(
            self._model, r, np.array(self._f), self._bupper.copy(), self._blower.copy()
        )

    DaqpSolver.__init__ = rec_init  # type: ignore[method-assign]
    try:
        yield solvers
    finally:
        DaqpSolver.__init__ = init  # type: ignore[method-assign]
