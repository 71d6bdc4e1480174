"""Target Achievement Control (TAC) style trials in the wrist's 2-D bending space.

A trial asks the user to bring the wrist from rest at zero bend to a target u* (2,) [rad] of a
given distance and direction and to hold it within ``tolerance`` [rad] of it (the distance
|u - u*| in the (ux, uy) plane) for ``dwell`` [s] before ``timeout`` [s] (Simon et al. 2011's
TAC test, in bending space instead of a virtual arm's degrees of freedom). Scoring is a pure
function of the run's true bending.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.simulation.results import SimResult

__all__ = [
    "LAG_DIVERGED_RAD",
    "RINGING_DIVERGED_RAD",
    "TAC_DISTANCES",
    "TargetTrial",
    "TrialScore",
    "score_trial",
    "target_trials",
]

FloatArray = NDArray[np.float64]
#: A wrist this far from the live reference [rad] (15 degrees) has left it: the run counts as
#: diverged (the oscillation of issue 23 swings 15-45 degrees in about 0.1 s).
LAG_DIVERGED_RAD = math.radians(15.0)
#: A ringing (:attr:`TrialScore.ringing`) above this [rad] (2 degrees RMS) is an oscillation of
#: the loop, not the user's: the run counts as diverged.
RINGING_DIVERGED_RAD = math.radians(2.0)
#: The trials' target distances [rad]: 15, 25 and 35 degrees.
TAC_DISTANCES = (math.radians(15.0), math.radians(25.0), math.radians(35.0))


@dataclass(frozen=True)
class TargetTrial:
    """One target (module docstring).

    Attributes
    ----------
    target : tuple of float
        (ux*, uy*) [rad].
    tolerance : float
        Radius of the target [rad].
    dwell : float
        Time to hold inside it [s].
    timeout : float
        Time allowed [s].
    seed : int
        The user's (and camera's) seed for this trial.
    """

    target: tuple[float, float]
    tolerance: float = math.radians(5.0)
    dwell: float = 0.5
    timeout: float = 4.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.tolerance > 0 and self.dwell >= 0 and self.timeout > self.dwell):
            raise ConfigError(
                f"trial needs tolerance > 0, dwell >= 0, timeout > dwell; got {self.tolerance!r},"
                f" {self.dwell!r}, {self.timeout!r}"
            )


@dataclass(frozen=True)
class TrialScore:
    """A trial's outcome.

    Attributes
    ----------
    completed : bool
        The dwell was held in time (and the run did not diverge).
    time_to_target : float
        When the completed dwell began [s] (NaN if not completed).
    diverged : bool
        The run diverged (``SimResult.diverged_at`` set), the wrist left the reference
        (``max_lag`` beyond :data:`LAG_DIVERGED_RAD`) or rings about it (``ringing`` beyond
        :data:`RINGING_DIVERGED_RAD`).
    max_lag : float
        Largest distance [rad] of the wrist from the live reference, |u - u_ref|.
    ringing : float
        RMS [rad] of u - u_ref about its mean over the trial's second half (the user holds
        the target: what is left is the loop's own oscillation; a steady offset of the wrist
        from the reference, a design's static error, is not ringing).
    peak_error : float
        Largest distance [rad] of the wrist from the target after the completed dwell began
        (the overshoot and any oscillation while held; NaN if not completed).
    """

    completed: bool
    time_to_target: float
    diverged: bool
    peak_error: float
    max_lag: float
    ringing: float


def target_trials(
    rng: np.random.Generator,
    count: int,
    distances: ArrayLike = TAC_DISTANCES,
    **trial: float,
) -> list[TargetTrial]:
    """``count`` trials cycling through ``distances`` [rad] in random directions, each with
    its own seed from ``rng`` (``trial``: the other :class:`TargetTrial` fields)."""
    dist = np.atleast_1d(np.asarray(distances, dtype=float))
    out = []
    for k in range(count):
        phi = float(rng.uniform(0.0, 2.0 * math.pi))
        r = float(dist[k % dist.size])
        target = (r * math.cos(phi), r * math.sin(phi))
        out.append(TargetTrial(target, seed=int(rng.integers(2**31)), **trial))
    return out


def score_trial(result: SimResult, trial: TargetTrial) -> TrialScore:
    """The trial's score from the true bending of ``result`` (module docstring)."""
    err = np.hypot(result.ux - trial.target[0], result.uy - trial.target[1])
    t = result.t
    inside = err <= trial.tolerance
    ref = result.u_ref
    dist = np.hypot(result.ux - ref[:, 0], result.uy - ref[:, 1])
    lag = float(dist.max())
    gap = np.column_stack([result.ux - ref[:, 0], result.uy - ref[:, 1]])
    late = gap[result.t >= 0.5 * trial.timeout]
    wobble = late - late.mean(axis=0) if late.size else late
    ringing = float(np.sqrt(np.mean(np.sum(wobble**2, axis=1)))) if late.size else math.nan
    diverged = result.diverged_at is not None or lag > LAG_DIVERGED_RAD
    diverged = diverged or ringing > RINGING_DIVERGED_RAD
    done, when = False, math.nan
    start = None
    for k in range(t.size):
        if not inside[k]:
            start = None
            continue
        if start is None:
            start = t[k]
        if t[k] - start >= trial.dwell - 1e-9 and t[k] <= trial.timeout + 1e-9:
            done, when = True, float(start)
            break
    peak = float(err[t >= when].max()) if done else math.nan
    ok = done and not diverged
    return TrialScore(
        ok, when if ok else math.nan, diverged, peak if ok else math.nan, lag, ringing
    )
