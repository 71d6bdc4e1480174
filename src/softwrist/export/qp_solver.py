"""The fixed C QP solver of the exported controller (``csrc/sw_qp.c``), built and called.

:data:`CSRC` is the folder of the package's fixed C files; :func:`build_qp_shared` compiles
``sw_qp.c`` (and optional extra files, e.g. a timing harness) warning-free into a shared
object; :class:`CQPSolver` calls it through ctypes with DAQP's stacked bound vectors, so the
same recorded problem runs through DAQP and through the C solver. :class:`CQPModel` gives it
``daqp.Model``'s interface, so that a whole Python controller runs on the C solver inside
:func:`softwrist.control.qp.qp_backend` (the strict C-vs-Python translation check).
"""

from __future__ import annotations

import ctypes
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from softwrist.export.build import find_compiler
from softwrist.export.c_data import c_literal
from softwrist.export.errors import ExportError
from softwrist.export.project_files import OWN_FLAGS, WARNING_FLAGS

__all__ = [
    "CSRC", "STRICT_FLAGS", "CQPModel", "CQPResult", "CQPSolver", "build_qp_shared", "qp_flags",
]  # fmt: skip

FloatArray = NDArray[np.float64]

#: The package's fixed C sources (``sw_qp.h``, ``sw_qp.c``).
CSRC = Path(__file__).with_name("csrc")
#: The warnings the fixed sources compile clean under (with ``-Werror``), gcc and clang alike.
STRICT_FLAGS = (
    *WARNING_FLAGS, "-Wpedantic", "-Wconversion", "-Wshadow", "-Wdouble-promotion",
)  # fmt: skip
#: ``sw_qp_status_t`` names by value.
STATUS = {1: "optimal", -1: "iter-limit", -2: "infeasible", -3: "nonfinite", -4: "bad-setup"}
#: DAQP's exit flag of each ``sw_qp_status_t`` (non-finite data: DAQP's "unknown" -100).
DAQP_FLAG = {1: 1, -1: -4, -2: -1, -3: -100, -4: -100}


def qp_flags(
    precision: str, nmax: int = 8, mmax: int = 16, primal_tol: float | None = None
) -> tuple[str, ...]:
    """Flags building ``sw_qp.c`` outside a library (``-DSW_QP_STANDALONE``: no ``sw_data.h``),
    selecting the precision (``-DSW_SINGLE``), the sizes ``SW_QP_NMAX``/``MMAX`` and, if
    given, ``SW_QP_PRIMAL_TOL`` (else sw_qp.h's default)."""
    single = ("-DSW_SINGLE",) if precision == "single" else ()
    tol = () if primal_tol is None else (f"-DSW_QP_PRIMAL_TOL={c_literal(primal_tol, precision)}",)  # type: ignore[arg-type]
    return ("-DSW_QP_STANDALONE", *single, f"-DSW_QP_NMAX={nmax}", f"-DSW_QP_MMAX={mmax}", *tol)


def build_qp_shared(
    out: Path,
    precision: str = "double",
    *,
    nmax: int = 8,
    mmax: int = 16,
    primal_tol: float | None = None,
    extra: Sequence[Path] = (),
    compiler: str | None = None,
) -> Path:
    """Compile ``sw_qp.c`` (plus ``extra`` C files) into ``out/libsw_qp.so``.

    Raises
    ------
    ExportError
        If there is no compiler or a file does not compile warning-free.
    """
    cc = find_compiler(compiler)
    out.mkdir(parents=True, exist_ok=True)
    so = out / "libsw_qp.so"
    flags = qp_flags(precision, nmax, mmax, primal_tol)
    cmd = [cc, *STRICT_FLAGS, *OWN_FLAGS, *flags, "-fPIC", "-shared",
           f"-I{CSRC}", str(CSRC / "sw_qp.c"), *map(str, extra), "-o", str(so), "-lm"]  # fmt: skip
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        first = (run.stderr.strip().splitlines() or ["(no output)"])[0]
        raise ExportError(f"compiling sw_qp.c failed: {first}")
    return so


def _struct_bytes(nmax: int) -> int:
    """Twice an upper bound on ``sizeof(sw_qp_t)`` [bytes] (the buffer handed to C)."""
    return 2 * (64 + 8 * (3 * nmax * nmax + nmax) + 4 * 2 * nmax + 64)


@dataclass(frozen=True)
class CQPResult:
    """One C solve: ``x`` (n,), ``lam`` (m,), the ``sw_qp_status_t`` value and iterations."""

    x: FloatArray
    lam: FloatArray
    status: int
    iterations: int

    @property
    def ok(self) -> bool:
        """True when the solve ended ``SW_QP_OPTIMAL``."""
        return self.status == 1


class CQPSolver:
    """``sw_qp_setup`` once, then ``sw_qp_solve`` per call, through ctypes.

    Parameters
    ----------
    so : Path
        A double-precision library from :func:`build_qp_shared`.
    H : array_like, shape (n, n)
    A : array_like, shape (mc, n)
    ms : int
        Number of simple bounds (on ``x[0..ms-1]``), the first ``ms`` constraints.
    iter_limit : int
    nmax : int
        The ``SW_QP_NMAX`` the library was built with.
    precision : {"double", "single"}
        The precision the library was built with (single: the data are passed as float32).

    Raises
    ------
    ExportError
        If ``sw_qp_setup`` refuses the problem (the status is in the message).
    """

    def __init__(self, so: Path, H: FloatArray, A: FloatArray, ms: int, iter_limit: int = 1000,
                 nmax: int = 8, precision: str = "double") -> None:  # fmt: skip
        self._lib = ctypes.CDLL(str(so))
        self._dtype = np.float32 if precision == "single" else np.float64
        dp = ctypes.c_void_p
        self._lib.sw_qp_setup.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int,
                                          ctypes.c_int, dp, dp, ctypes.c_int]  # fmt: skip
        self._lib.sw_qp_setup.restype = ctypes.c_int
        self._lib.sw_qp_solve.argtypes = [ctypes.c_void_p, dp, dp, dp, dp, dp,
                                          ctypes.POINTER(ctypes.c_int)]  # fmt: skip
        self._lib.sw_qp_solve.restype = ctypes.c_int
        self._lib.sw_qp_cold.argtypes = [ctypes.c_void_p]
        self._H = np.ascontiguousarray(H, dtype=self._dtype)
        self.n = int(self._H.shape[0])
        self._A = np.ascontiguousarray(np.reshape(A, (-1, self.n)), dtype=self._dtype)
        self.m = ms + int(self._A.shape[0])
        self._q = ctypes.create_string_buffer(_struct_bytes(nmax))
        status = self._lib.sw_qp_setup(self._q, self.n, self.m, ms, _ptr(self._H),
                                       _ptr(self._A), int(iter_limit))  # fmt: skip
        if status != 1:
            raise ExportError(f"sw_qp_setup refused the problem: {STATUS.get(status, status)}")

    def solve(self, f: FloatArray, bupper: FloatArray, blower: FloatArray) -> CQPResult:
        """Solve with DAQP's stacked bounds ``bupper``/``blower`` (m,) and cost ``f`` (n,)."""
        x = np.zeros(self.n, dtype=self._dtype)
        lam = np.zeros(self.m, dtype=self._dtype)
        it = ctypes.c_int(0)
        fc, bu, bl = (np.ascontiguousarray(v, dtype=self._dtype) for v in (f, bupper, blower))
        status = self._lib.sw_qp_solve(self._q, _ptr(fc), _ptr(bu), _ptr(bl), _ptr(x), _ptr(lam),
                                       ctypes.byref(it))  # fmt: skip
        return CQPResult(x.astype(np.float64), lam.astype(np.float64), int(status), int(it.value))

    def cold(self) -> None:
        """Forget the working set (``sw_qp_cold``)."""
        self._lib.sw_qp_cold(self._q)


class CQPModel:
    """``daqp.Model``'s interface over :class:`CQPSolver`: the object
    :func:`softwrist.control.qp.qp_backend` builds a :class:`~softwrist.control.qp.DaqpSolver`
    on, so a Python controller solves its QPs with the exported C solver.

    Parameters
    ----------
    so : Path
        A library from :func:`build_qp_shared` (double precision).
    nmax : int
        Its ``SW_QP_NMAX``.
    primal_tol : float
        Its ``SW_QP_PRIMAL_TOL`` (compiled in: a ``settings`` with another one is refused).
    """

    def __init__(self, so: Path, nmax: int, primal_tol: float = 1e-9) -> None:
        self._so, self._nmax, self._tol = so, nmax, primal_tol
        self._iter_limit = 1000
        self._solver: CQPSolver | None = None
        self._H = self._A = np.zeros((0, 0))
        self._ms = 0
        self._f = self._bu = self._bl = np.zeros(0)

    def setup(self, H: FloatArray, f: FloatArray, A: FloatArray, bupper: FloatArray,
              blower: FloatArray, sense: NDArray[Any]) -> tuple[int, float]:  # fmt: skip
        """Set up (``sense`` must be all zero: a cold start); returns ``(1, 0.0)``."""
        if np.any(sense):
            raise ExportError("CQPModel.setup starts cold only (sense all zero)")
        self._H, self._A = np.array(H), np.reshape(A, (-1, np.shape(H)[0]))
        self._ms = int(np.size(bupper)) - int(self._A.shape[0])
        self._f, self._bu, self._bl = (np.array(v, dtype=np.float64) for v in (f, bupper, blower))
        self._setup()
        return 1, 0.0

    def _setup(self) -> None:
        self._solver = CQPSolver(self._so, self._H, self._A, self._ms, self._iter_limit,
                                 self._nmax)  # fmt: skip

    @property
    def settings(self) -> dict[str, float]:
        """``primal_tol`` and ``iter_limit``."""
        return {"primal_tol": self._tol, "iter_limit": self._iter_limit}

    @settings.setter
    def settings(self, value: dict[str, float]) -> None:
        tol = value.get("primal_tol", self._tol)
        if tol != self._tol:
            raise ExportError(f"the C solver was built with primal_tol {self._tol}, not {tol}")
        self._iter_limit = int(value.get("iter_limit", self._iter_limit))
        self._setup()  # the iteration bound is a setup argument of sw_qp

    def update(
        self,
        f: FloatArray | None = None,
        bupper: FloatArray | None = None,
        blower: FloatArray | None = None,
        sense: NDArray[Any] | None = None,
    ) -> None:
        """Replace the vectors given; a ``sense`` (all zero) forgets the working set."""
        if f is not None:
            self._f = np.array(f, dtype=np.float64)
        if bupper is not None:
            self._bu = np.array(bupper, dtype=np.float64)
        if blower is not None:
            self._bl = np.array(blower, dtype=np.float64)
        if sense is not None:
            if np.any(sense):
                raise ExportError("CQPModel.update: only a cold sense (all zero) is supported")
            assert self._solver is not None
            self._solver.cold()

    def solve(self) -> tuple[FloatArray, float, int, dict[str, Any]]:
        """``(x, fval, exitflag, {"iterations", "lam"})`` with DAQP's exit flags."""
        assert self._solver is not None
        r = self._solver.solve(self._f, self._bu, self._bl)
        fval = float(0.5 * r.x @ self._H @ r.x + self._f @ r.x)
        return r.x, fval, DAQP_FLAG[r.status], {"iterations": r.iterations, "lam": r.lam}


def _ptr(a: NDArray[Any]) -> ctypes.c_void_p:
    return a.ctypes.data_as(ctypes.c_void_p)
