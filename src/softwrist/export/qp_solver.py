"""The fixed C QP solver of the exported controller (``csrc/sw_qp.c``), built and called.

:data:`CSRC` is the folder of the package's fixed C files; :func:`build_qp_shared` compiles
``sw_qp.c`` (and optional extra files, e.g. a timing harness) warning-free into a shared
object; :class:`CQPSolver` calls it through ctypes with DAQP's stacked bound vectors, so the
same recorded problem runs through DAQP and through the C solver.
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
from softwrist.export.errors import ExportError
from softwrist.export.project_files import OWN_FLAGS, WARNING_FLAGS

__all__ = ["CSRC", "STRICT_FLAGS", "CQPResult", "CQPSolver", "build_qp_shared", "qp_flags"]

FloatArray = NDArray[np.float64]

#: The package's fixed C sources (``sw_qp.h``, ``sw_qp.c``).
CSRC = Path(__file__).with_name("csrc")
#: The warnings the fixed sources compile clean under (with ``-Werror``), gcc and clang alike.
STRICT_FLAGS = (
    *WARNING_FLAGS, "-Wpedantic", "-Wconversion", "-Wshadow", "-Wdouble-promotion",
)  # fmt: skip
#: ``sw_qp_status_t`` names by value.
STATUS = {1: "optimal", -1: "iter-limit", -2: "infeasible", -3: "nonfinite", -4: "bad-setup"}


def qp_flags(precision: str, nmax: int = 8, mmax: int = 16) -> tuple[str, ...]:
    """Flags selecting the precision (``-DSW_SINGLE``) and the sizes ``SW_QP_NMAX``/``MMAX``."""
    single = ("-DSW_SINGLE",) if precision == "single" else ()
    return (*single, f"-DSW_QP_NMAX={nmax}", f"-DSW_QP_MMAX={mmax}")


def build_qp_shared(
    out: Path,
    precision: str = "double",
    *,
    nmax: int = 8,
    mmax: int = 16,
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
    cmd = [cc, *STRICT_FLAGS, *OWN_FLAGS, *qp_flags(precision, nmax, mmax), "-fPIC", "-shared",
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


def _ptr(a: NDArray[Any]) -> ctypes.c_void_p:
    return a.ctypes.data_as(ctypes.c_void_p)
