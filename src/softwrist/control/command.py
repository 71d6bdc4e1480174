"""The one controller contract: what a controller receives and returns, in simulation and on
the rig alike.

A :class:`Controller2D` is stepped at its period ``Ts`` with the time and the newest camera
:class:`Frame` (or None when no frame arrived since the last step) and returns a
:class:`Command`: tendon tensions for an ideal tension source, and the tendon travels that
realise them on series-elastic tendons driven by steppers. The plant uses whichever its
actuation needs. Every loop (the rig simulator, the rig loop, the virtual rig, campaigns, the
exported C controller's wrapper) drives controllers through this contract only; the paper's
planar ID-MPC enters it through :class:`~softwrist.control.planar_adapter.PlanarAdapter`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Command", "Controller2D", "Frame", "PathLike", "StepStats"]

FloatArray = NDArray[np.float64]


class PathLike(Protocol):
    """A 2-D reference: times (n,) [s] to u, u', u'' of shape (n, 2)."""

    def __call__(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """u [rad], u' [rad/s], u'' [rad/s^2] at the times ``t``, each of shape (n, 2)."""
        ...


class StepStats(Protocol):
    """What the loops read of an outer (MPC) step: its solver statistics.
    :class:`~softwrist.control.mpc_result.MPCStepResult` is one."""

    @property
    def solve_time_s(self) -> float:
        """Wall-clock time of the QP solve [s] (NaN where not measured)."""
        ...

    @property
    def eps(self) -> float:
        """Slack of the softened bounds (NaN when the QP failed)."""
        ...

    @property
    def iterations(self) -> int:
        """Active-set iterations."""
        ...

    @property
    def ok(self) -> bool:
        """True when the QP was solved (else the last move was held)."""
        ...


@dataclass(frozen=True, eq=False)
class Frame:
    """A measurement as a controller reads it: a tracked camera frame, or an ideal sensor's
    sample; the controller estimates the rate itself.

    Attributes
    ----------
    t_exposure : float
        When the image was taken (the measurement holds then), on the loop's clock [s].
    u : ndarray, shape (2,)
        Measured curvature (ux, uy) = alpha (cos gamma, sin gamma) [rad].
    cov : ndarray, shape (2, 2), or None
        Covariance of ``u`` [rad^2] (the tracker's ``TrackResult.cov``), which an observer may
        use as this frame's measurement noise; None: the controller's nominal noise.
    """

    t_exposure: float
    u: FloatArray
    cov: FloatArray | None = None


@dataclass(frozen=True, eq=False)
class Command:
    """One inner-loop command.

    Attributes
    ----------
    tensions : ndarray, shape (N_t,)
        Tendon tensions wanted [N], in the order of the model's ``tendons.angles``.
    travel : ndarray, shape (N_t,)
        Tendon travels that give these tensions on the controller's tendon model [m].
    u_est : ndarray, shape (2,)
        The controller's estimate of the curvature now [rad].
    v : ndarray, shape (2,)
        Virtual acceleration of the outer loop [rad / s^2].
    mpc : StepStats or None
        The outer loop's step result (solve time, slack, status) when one ran this step,
        e.g. an :class:`~softwrist.control.mpc_result.MPCStepResult`.
    """

    tensions: FloatArray
    travel: FloatArray
    u_est: FloatArray
    v: FloatArray
    mpc: StepStats | None = None


class Controller2D(Protocol):
    """A controller of both bending angles, stepped every ``Ts`` [s] (module docstring)."""

    Ts: float

    def reset(self, path: PathLike) -> None:
        """Start at rest on the path's start, following ``path`` (the reference u_ref(t))."""

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from now on, keeping the state (a reference changed mid-run)."""

    def update(self, t: float, frame: Frame | None) -> Command:
        """One step at time ``t`` [s] with the newest frame since the last step (or None)."""
        ...
