"""When a simulated run has diverged, and why.

A run has diverged when its state is no longer a wrist: a non-finite value, or a bending angle
beyond :data:`DIVERGENCE_ALPHA_RAD` (pi / 2, twice the default bending limit of pi / 4 that no
design is ever asked to exceed). The simulators stop at the first such sample, so a diverged
run ends there, marked (``SimResult.diverged_at``, ``SimResult.divergence``), instead of
integrating a state that means nothing to the end of the run.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from softwrist.control.health import BEND_MAX_RAD

__all__ = ["DIVERGENCE_ALPHA_RAD", "divergence"]

#: bending angle beyond which a run has diverged [rad]: the designs' own bending range
DIVERGENCE_ALPHA_RAD = BEND_MAX_RAD


def divergence(x: NDArray[np.float64], limit: float = DIVERGENCE_ALPHA_RAD) -> str | None:
    """Why the state ``x`` = (ux, uy, ux', uy') [rad, rad/s] is diverged, or None.

    Parameters
    ----------
    x : ndarray, shape (4,)
        Curvature coordinates and their rates.
    limit : float
        Bending angle |u| beyond which the run has diverged [rad].

    Returns
    -------
    str or None
        A one-line reason, or None while the state is a wrist.
    """
    if not np.all(np.isfinite(x)):
        return "the state is no longer finite"
    alpha = math.hypot(float(x[0]), float(x[1]))
    if alpha > limit:
        return (
            f"bending {math.degrees(alpha):.2f} deg is beyond the {math.degrees(limit):.2f} deg "
            "divergence limit"
        )
    return None
