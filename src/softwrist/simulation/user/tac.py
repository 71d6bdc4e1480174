"""The Target Achievement Control (TAC) test in simulation: trials, their measures, a summary.

A TAC run asks a simulated user (:mod:`.user`) to drive a design to each target of a set
(:func:`tac_trials`: distances and sizes in the 2-D bending space, a dwell, a timeout) on the
rig preset with the hand, on the CC plant or the MuJoCo twin. :func:`run_tac_trial` runs one
trial of one design (:class:`TacTask`, picklable: a process pool or a Dask worker runs it) and
returns its :class:`TacOutcome`; :func:`summarise` gives each design's completion rate, median
completion time, path efficiency and overshoot, and its diverged count.

The measures of a trial, beside :func:`~.trials.score_trial`'s, from the true bending u(t):

* path efficiency (Simon et al. 2011): the straight distance from the start to where the
  completed dwell began, over the length of the path travelled until then,
  |u(t_c) - u(0)| / int_0^t_c |u'| dt, in (0, 1] (1: a straight line);
* overshoot: how far the wrist went past the target along the target's direction d,
  max(0, max_t u(t) . d - |u*|), as a percentage of the target's distance |u*|.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.mjcf import TwinSettings
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.user.run import run_trial
from softwrist.simulation.user.trials import TAC_DISTANCES, TargetTrial, score_trial, target_trials
from softwrist.simulation.user.user import UserSettings

__all__ = [
    "TAC_BEND_MAX",
    "TAC_SIZES",
    "TacOutcome",
    "TacSummary",
    "TacTask",
    "overshoot",
    "path_efficiency",
    "run_tac_trial",
    "summarise",
    "tac_trials",
]

FloatArray = NDArray[np.float64]
#: The live reference's bending limit [rad] (45 degrees, the rig preset's working range).
TAC_BEND_MAX = math.radians(45.0)
#: The targets' default radii [rad]: 5 degrees.
TAC_SIZES = (math.radians(5.0),)
#: Samples per second of the trajectory an outcome keeps for the plots [Hz].
PATH_RATE_HZ = 50.0


def tac_trials(
    rng: np.random.Generator,
    count: int,
    distances: ArrayLike = TAC_DISTANCES,
    sizes: ArrayLike = TAC_SIZES,
    dwell: float = 0.5,
    timeout: float = 4.0,
) -> list[TargetTrial]:
    """``count`` trials of :func:`~.trials.target_trials` (cycling through ``distances``
    [rad], random directions) whose radius cycles through ``sizes`` [rad] once per round of
    distances (every distance with every size), each held ``dwell`` [s] within ``timeout`` [s].

    Raises
    ------
    ConfigError
        For a distance a target of its size cannot be reached in (beyond :data:`TAC_BEND_MAX`),
        or a timeout that does not exceed the dwell.
    """
    dist = np.atleast_1d(np.asarray(distances, dtype=float))
    size = np.atleast_1d(np.asarray(sizes, dtype=float))
    if dist.size == 0 or size.size == 0:
        raise ConfigError("a TAC run needs at least one target distance and one size")
    if not (0.0 < float(dist.min()) and float(dist.max()) <= TAC_BEND_MAX):
        raise ConfigError(
            f"target distances must be in (0, {math.degrees(TAC_BEND_MAX):g}] deg, the live "
            "reference's bending limit"
        )
    base = target_trials(rng, count, dist, dwell=dwell, timeout=timeout)
    return [
        dataclasses.replace(t, tolerance=float(size[(k // dist.size) % size.size]))
        for k, t in enumerate(base)
    ]


def path_efficiency(t: FloatArray, u: FloatArray, until: float) -> float:
    """|u(until) - u(0)| / (length of the path u (n, 2) [rad] on the times ``t`` (n,) [s]
    up to ``until``) (module docstring); NaN for a path that has not moved."""
    k = int(np.searchsorted(t, until, side="right"))
    part = u[: max(k, 1)]
    length = float(np.sum(np.hypot(*np.diff(part, axis=0).T))) if len(part) > 1 else 0.0
    if length <= 0.0:
        return math.nan
    return float(np.hypot(*(part[-1] - part[0])) / length)


def overshoot(u: FloatArray, target: ArrayLike) -> float:
    """How far [%] the path u (n, 2) [rad] went past ``target`` (2,) [rad] along its
    direction, as a percentage of its distance (module docstring)."""
    goal = np.asarray(target, dtype=float).reshape(2)
    r = float(np.hypot(*goal))
    if r <= 0.0:
        raise ConfigError("a target at zero bend has no direction to overshoot along")
    along = u @ (goal / r)
    return 100.0 * max(0.0, float(along.max()) - r) / r


@dataclass(frozen=True)
class TacTask:
    """One trial of one design (picklable: everything a worker process needs).

    Attributes
    ----------
    design : str
        A name of :data:`~softwrist.simulation.controllers.CONTROLLERS`.
    index : int
        The trial's place in the run's trial set.
    trial : TargetTrial
        The target, its size, dwell, timeout and the user's and camera's seed.
    wrist : WristParams
        The wrist (the plant, and the design's model unless ``model`` is given), the hand on.
    user : UserSettings
        The simulated user.
    twin : TwinSettings or None
        The MuJoCo twin's imperfections (None: the CC plant).
    bend_max : float
        The live reference's bending limit [rad].
    model : WristParams or None
        The wrist the design is built on, when it is not ``wrist`` (a mismatched plant).
    """

    design: str
    index: int
    trial: TargetTrial
    wrist: WristParams
    user: UserSettings
    twin: TwinSettings | None = None
    bend_max: float = TAC_BEND_MAX
    model: WristParams | None = None

    @property
    def plant(self) -> str:
        """``"twin"`` or ``"cc"``."""
        return "cc" if self.twin is None else "twin"


@dataclass(frozen=True)
class TacOutcome:
    """One trial's result (module docstring).

    Attributes
    ----------
    design, plant : str
        The design's name and ``"cc"`` or ``"twin"``.
    index : int
        The trial's place in the trial set.
    target : tuple of float
        (ux*, uy*) [rad].
    tolerance : float
        The target's radius [rad].
    completed, diverged : bool
        As :class:`~.trials.TrialScore` says.
    time : float
        When the completed dwell began [s] (NaN if not completed).
    path_efficiency : float
        Straight distance over path length until then [-] (NaN if not completed).
    overshoot : float
        Past the target along its direction [% of its distance].
    max_lag, ringing : float
        :class:`~.trials.TrialScore`'s [rad].
    cpu_time : float
        CPU time of the trial's simulation in its process [s] (not the machine's load).
    path : tuple of tuple of float
        The true (ux, uy) [rad] at :data:`PATH_RATE_HZ`, for the plots.
    """

    design: str
    plant: str
    index: int
    target: tuple[float, float]
    tolerance: float
    completed: bool
    diverged: bool
    time: float
    path_efficiency: float
    overshoot: float
    max_lag: float
    ringing: float
    cpu_time: float
    path: tuple[tuple[float, float], ...]


def outcome(task: TacTask, result: SimResult, cpu_time: float) -> TacOutcome:
    """The :class:`TacOutcome` of ``task``'s run ``result``."""
    trial = task.trial
    score = score_trial(result, trial)
    u = np.column_stack([result.ux, result.uy])
    eff = path_efficiency(result.t, u, score.time_to_target) if score.completed else math.nan
    dt = float(result.t[1] - result.t[0]) if result.t.size > 1 else 1.0
    every = max(round(1.0 / (PATH_RATE_HZ * dt)), 1)
    path = tuple((float(a), float(b)) for a, b in u[::every])
    return TacOutcome(
        task.design, task.plant, task.index, trial.target, trial.tolerance, score.completed,
        score.diverged, score.time_to_target, eff, overshoot(u, trial.target), score.max_lag,
        score.ringing, cpu_time, path,
    )  # fmt: skip


def run_tac_trial(task: TacTask) -> TacOutcome:
    """Run ``task``: its design (the planar ones in the target's bending plane) on the rig
    preset seeded by the trial, the plant the CC wrist or the twin, driven by the user."""
    from softwrist.simulation.twin import WristTwin  # MuJoCo only when a twin is asked for

    trial = task.trial
    rig = rig_preset(trial.seed)
    gamma = math.atan2(trial.target[1], trial.target[0])
    design = make_controller(task.design, task.model or task.wrist, gamma, rig=rig)
    plant = task.wrist if task.twin is None else WristTwin(task.wrist, task.twin)
    start = time.process_time()
    result, _ = run_trial(design, plant, rig, trial, "extrapolate", task.bend_max, task.user)
    return outcome(task, result, time.process_time() - start)


@dataclass(frozen=True)
class TacSummary:
    """One design's TAC figures on one plant.

    Attributes
    ----------
    design, plant : str
        The design and ``"cc"`` or ``"twin"``.
    trials, completed, diverged : int
        Trials run, completed and diverged.
    completion_rate : float
        completed / trials [%].
    time : float
        Median completion time of the completed trials [s] (NaN: none completed).
    path_efficiency : float
        Median path efficiency of the completed trials [-].
    overshoot : float
        Median overshoot of the completed trials [%].
    cpu_time : float
        Median CPU time of a trial [s].
    """

    design: str
    plant: str
    trials: int
    completed: int
    diverged: int
    completion_rate: float
    time: float
    path_efficiency: float
    overshoot: float
    cpu_time: float


def _median(xs: Sequence[float]) -> float:
    ok = [x for x in xs if math.isfinite(x)]
    return statistics.median(ok) if ok else math.nan


def summarise(outcomes: Sequence[TacOutcome]) -> list[TacSummary]:
    """One :class:`TacSummary` per (design, plant) of ``outcomes``, in their first order."""
    groups: dict[tuple[str, str], list[TacOutcome]] = {}
    for o in outcomes:
        groups.setdefault((o.design, o.plant), []).append(o)
    out = []
    for (design, plant), xs in groups.items():
        done = [o for o in xs if o.completed]
        t, eff, over = (_median([getattr(o, k) for o in done])
                        for k in ("time", "path_efficiency", "overshoot"))  # fmt: skip
        rate = 100.0 * len(done) / len(xs)
        cpu = _median([o.cpu_time for o in xs])
        diverged = sum(o.diverged for o in xs)
        out.append(TacSummary(design, plant, len(xs), len(done), diverged, rate, t, eff, over, cpu))
    return out
