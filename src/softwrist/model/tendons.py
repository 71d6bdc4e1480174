"""Tendon kinematics and statics (docs/model.md Sections 2.4 and 4.2), any number of tendons.

Tendon i at angle phi_i on a circle of radius r shortens by

    q_i = r a cos(g - phi_i) = r (ux cos phi_i + uy sin phi_i)

relative to the straight pose. Its tension F_i >= 0 does the virtual work F_i dq_i, so the
generalised force is Q = J^T F with J = dq/dq_gen.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.model.params import TendonParams

__all__ = [
    "generalized_force_from_tensions",
    "tendon_jacobian_arc",
    "tendon_jacobian_curvature",
    "tendon_lengths_from_arc",
    "tendon_lengths_from_curvature",
]

FloatArray = NDArray[np.float64]


def tendon_lengths_from_arc(alpha: ArrayLike, gamma: ArrayLike, t: TendonParams) -> FloatArray:
    """Length changes q_i = r alpha cos(gamma - phi_i) [m], shape (..., N_t)."""
    a = np.asarray(alpha, dtype=float)[..., None]
    g = np.asarray(gamma, dtype=float)[..., None]
    return t.radius * a * np.cos(g - np.asarray(t.angles))


def tendon_lengths_from_curvature(ux: ArrayLike, uy: ArrayLike, t: TendonParams) -> FloatArray:
    """Length changes q_i = r (ux cos phi_i + uy sin phi_i) [m], shape (..., N_t)."""
    phi = np.asarray(t.angles)
    x = np.asarray(ux, dtype=float)[..., None]
    y = np.asarray(uy, dtype=float)[..., None]
    return t.radius * (x * np.cos(phi) + y * np.sin(phi))


def tendon_jacobian_arc(alpha: float, gamma: float, t: TendonParams) -> FloatArray:
    """J = dq / d(alpha, gamma) [m / rad], shape (N_t, 2).

    Rows ``(r cos(gamma - phi_i), -r alpha sin(gamma - phi_i))``.
    """
    d = gamma - np.asarray(t.angles)
    return t.radius * np.column_stack([np.cos(d), -alpha * np.sin(d)])


def tendon_jacobian_curvature(t: TendonParams) -> FloatArray:
    """J = dq / d(ux, uy) [m / rad], shape (N_t, 2): constant rows r (cos phi_i, sin phi_i)."""
    phi = np.asarray(t.angles)
    return t.radius * np.column_stack([np.cos(phi), np.sin(phi)])


def generalized_force_from_tensions(jacobian: ArrayLike, tensions: ArrayLike) -> FloatArray:
    """Q = J^T F [N m], shape (2,), from a tendon Jacobian (N_t, 2) and tensions F (N_t,) [N]."""
    return np.asarray(jacobian, dtype=float).T @ np.asarray(tensions, dtype=float)
