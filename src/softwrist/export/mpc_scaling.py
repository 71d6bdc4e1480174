"""The condensed MPC QP in balanced variables, for the single-precision builds.

The soft-bound slack's weight (``rho_eps`` 1e5 against MV-rate weights of 0.01 to 0.1) gives
the QP Hessian a condition number of 1e7 (the paper's design) to 1e9 (the robust one). In
float, DAQP then needs 20-70 iterations per solve for the paper's problem (1 in double) and runs
the robust one into its iteration cap. Scaling each variable by a power of two is exact, so the
balanced tables describe the very same problem; the single-precision builds use them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from softwrist.control.qp import DAQP_INF
from softwrist.export.design import MPCTables

__all__ = ["balanced"]


def balanced(m: MPCTables) -> MPCTables:
    """The same QP in the variables z' = z / s, s the powers of two nearest 1 / sqrt(H_ii).

    ``H`` becomes S H S, ``A`` A S, the rows of ``f`` are scaled by s and the finite simple
    bounds divided by it, and the prediction rows read s z' where they read z: the step's
    arithmetic is unchanged, its solution is s z'.
    """
    nz, nb = m.nz, m.nz + m.mc
    s = 2.0 ** np.round(-0.5 * np.log2(np.diag(m.H)))
    k, v0 = m.K_hot.copy(), m.v0.copy()
    k[:nz] *= s[:, None]
    v0[:nz] *= s
    for start in (nz, nz + nb):  # the simple bounds of b_upper and b_lower
        finite = np.abs(v0[start : start + nz]) < DAQP_INF
        v0[start : start + nz][finite] /= s[finite]
        if start + nz <= k.shape[0]:
            k[start : start + nz][finite] /= s[finite, None]
    rows = m.P_rows.copy()
    rows[:, m.n_theta :] *= s[None, :]
    return replace(
        m, H=m.H * s[:, None] * s[None, :], A=m.A * s[None, :], K_hot=k, v0=v0, P_rows=rows
    )
