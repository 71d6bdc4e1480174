"""The 2-DOF model in the paper's coordinates q = (alpha, gamma) (docs/model.md Section 5.1).

    M(q) q'' + C(q, q') q' + [kb alpha, 0] + D(q) q' = J^T F

    M11 = m(a) + m2 r^2 sum cos^2(g - phi_i)
    M12 = -(m2 r^2 a / 2) sum sin 2(g - phi_i)
    M22 = a^2 w(a) + m2 r^2 a^2 sum sin^2(g - phi_i)

C is built from the Christoffel symbols of M, so that M' - 2C is skew-symmetric. These
coordinates are singular at alpha = 0 (M22 ~ a^2); the simulator works in
(ux, uy) (:mod:`softwrist.model.dynamics`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.dynamics import damping_coefficient
from softwrist.model.inertia import inertia_profile
from softwrist.model.params import WristParams

__all__ = [
    "coriolis_matrix_arc",
    "forward_dynamics_arc",
    "mass_matrix_arc",
    "mass_matrix_arc_partials",
]

FloatArray = NDArray[np.float64]


def _sums(p: WristParams, g: float) -> tuple[float, float, float, float, float]:
    d = g - np.asarray(p.tendons.angles)
    k = p.tendons.mass * p.tendons.radius**2
    return (
        k,
        float(np.sum(np.cos(d) ** 2)),
        float(np.sum(np.sin(d) ** 2)),
        float(np.sum(np.sin(2 * d))),
        float(np.sum(np.cos(2 * d))),
    )


def mass_matrix_arc(q: ArrayLike, p: WristParams) -> FloatArray:
    """M(alpha, gamma) [kg m^2 in (rad, rad)], shape (2, 2) (module docstring)."""
    a, g = (float(x) for x in np.asarray(q, dtype=float))
    ip = inertia_profile(p, a)
    k, cc, ss, s2, _ = _sums(p, g)
    m12 = -0.5 * k * a * s2 + 0.0  # no negative zero in reports
    return np.array([[ip.m + k * cc, m12], [m12, a * a * (ip.w + k * ss)]])


def mass_matrix_arc_partials(q: ArrayLike, p: WristParams) -> FloatArray:
    """dM/dq_k, shape (2, 2, 2), index [k, i, j] = d M_ij / d q_k."""
    a, g = (float(x) for x in np.asarray(q, dtype=float))
    ip = inertia_profile(p, a)
    k, _, ss, s2, c2 = _sums(p, g)
    da = np.array(
        [
            [ip.dm, -0.5 * k * s2],
            [-0.5 * k * s2, 2 * a * (ip.w + k * ss) + a * a * ip.dw],
        ]
    )
    dg = np.array([[-k * s2, -k * a * c2], [-k * a * c2, k * a * a * s2]])
    return np.stack([da, dg])


def coriolis_matrix_arc(q: ArrayLike, qd: ArrayLike, p: WristParams) -> FloatArray:
    """C(q, q') from the Christoffel symbols, shape (2, 2), so that c = C q'.

    ``C_ij = sum_k Gamma_ijk q'_k``, ``Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2``.
    """
    dm = mass_matrix_arc_partials(q, p)
    qdot = np.asarray(qd, dtype=float)
    # gamma[i, j, k] = 1/2 (dm[k, i, j] + dm[j, i, k] - dm[i, j, k])
    gamma = 0.5 * (np.transpose(dm, (1, 2, 0)) + np.transpose(dm, (1, 0, 2)) - dm)
    return np.asarray(gamma @ qdot, dtype=float)


def forward_dynamics_arc(
    q: ArrayLike, qd: ArrayLike, generalized_force: ArrayLike, p: WristParams
) -> FloatArray:
    """q'' [rad / s^2], shape (2,), for a generalised force Q [N m] (alpha != 0 only)."""
    qv = np.asarray(q, dtype=float)
    qdv = np.asarray(qd, dtype=float)
    beta = damping_coefficient(p)
    bias = coriolis_matrix_arc(qv, qdv, p) @ qdv
    bias = bias + np.array([p.stiffness * qv[0], 0.0]) + beta * np.array([1.0, qv[0] ** 2]) * qdv
    return np.asarray(
        np.linalg.solve(mass_matrix_arc(qv, p), np.asarray(generalized_force) - bias), dtype=float
    )
