"""Step commands without preview: a live target jumps at a random instant, through the shaper.

A :class:`StepTrial` is a target of 10-45 degrees in a random direction, given at a random
time to a wrist at rest at zero bend. :class:`TargetDriven` wraps a design in the one
controller contract: at the first controller step at or after the command time it pushes the
target into the design's path, a shaped
:class:`~softwrist.control.live_command.LiveCommands` (the one entry point of every live
target, :func:`~softwrist.control.live_command.shaped_commands`), then steps the design (a
stream of targets, :func:`path_commands`, the same way), so the design learns of the step when
a live source would tell it, and plans on the shaper's prediction from then on.
:func:`score_step` measures the run against the step:
the motion s(t) = (u(t) - u_0) . e / d along the step (e its direction, d its size), the
time to 10 % and 95 % of it after the command, the overshoot max s - 1 and the largest
tendon tension.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.command import Command, Controller2D, Frame, PathLike
from softwrist.control.live_command import LiveCommands
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.plant import Plant
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.rig_loop import simulate_rig

__all__ = [
    "STEP_SIZES",
    "StepScore",
    "StepTrial",
    "TargetDriven",
    "path_commands",
    "run_step",
    "score_step",
    "step_trials",
]

FloatArray = NDArray[np.float64]
#: Range of the step sizes [rad]: 10 to 45 degrees.
STEP_SIZES = (math.radians(10.0), math.radians(45.0))
#: Range of the command time after the run's start [s].
COMMAND_TIMES = (0.2, 0.6)
#: Time the run goes on after the command [s].
AFTER_COMMAND = 1.5


@dataclass(frozen=True)
class StepTrial:
    """One step command.

    Attributes
    ----------
    target : tuple of float
        (ux*, uy*) [rad], from rest at zero bend.
    t_command : float
        When the command is given [s].
    seed : int
        The camera's seed.
    """

    target: tuple[float, float]
    t_command: float
    seed: int = 0

    @property
    def size(self) -> float:
        """|u*| [rad]."""
        return math.hypot(*self.target)

    def commands(self) -> list[tuple[float, tuple[float, float]]]:
        """The one command: (t_command, target)."""
        return [(self.t_command, self.target)]


def step_trials(
    rng: np.random.Generator, count: int, sizes: tuple[float, ...] | None = None
) -> list[StepTrial]:
    """``count`` steps in random directions at random times in ``COMMAND_TIMES``, of sizes
    cycling through ``sizes`` [rad] (None: uniform in :data:`STEP_SIZES`)."""
    out = []
    for k in range(count):
        phi = float(rng.uniform(0.0, 2.0 * math.pi))
        t = float(rng.uniform(*COMMAND_TIMES))
        size = float(rng.uniform(*STEP_SIZES)) if sizes is None else sizes[k % len(sizes)]
        seed = int(rng.integers(2**31))
        out.append(StepTrial((size * math.cos(phi), size * math.sin(phi)), t, seed))
    return out


class TargetDriven:
    """A design whose path is a shaped live path that targets reach at their times (module
    docstring).

    Parameters
    ----------
    design : Controller2D
        The controller.
    path : LiveCommands
        Its path, with a shaper (:func:`~softwrist.control.live_command.shaped_commands`).
    commands : sequence of (float, array_like)
        The targets (2,) [rad] and the times [s] they are given, in time order: one for a
        step (:meth:`StepTrial.commands`), a stream for a live source (:func:`path_commands`).
    """

    def __init__(
        self,
        design: Controller2D,
        path: LiveCommands,
        commands: Sequence[tuple[float, ArrayLike]],
    ) -> None:
        if path.shaper is None:
            raise ConfigError("a target-driven design needs a shaped live path (shaped_commands)")
        self.design = design
        self.path = path
        self.commands = list(commands)
        self.Ts = design.Ts
        self._next = 0

    def reset(self, path: PathLike) -> None:
        """Restart the live path (no command) and the design on it (``path`` must be it)."""
        if path is not self.path:
            raise ConfigError("a target-driven design runs on its own live path")
        self.path.reset()
        self._next = 0
        self.design.reset(path)

    def follow(self, path: PathLike) -> None:
        """Not supported: the live path is the only path (ConfigError)."""
        raise ConfigError("a target-driven design follows its live path only")

    def update(self, t: float, frame: Frame | None) -> Command:
        """Push the newest target due into the live path at the first step at or after its
        time, then step the design."""
        due = None
        while self._next < len(self.commands) and self.commands[self._next][0] <= t + 1e-12:
            due = self.commands[self._next][1]
            self._next += 1
        if due is not None:
            self.path.pose(t, due)
        return self.design.update(t, frame)


def path_commands(
    path: PathLike, rate_hz: float, duration: float
) -> list[tuple[float, FloatArray]]:
    """A live source streaming the poses of ``path`` as targets at ``rate_hz`` [Hz] for
    ``duration`` [s]: each says where the path is now and nothing of where it goes."""
    t = np.arange(0.0, duration + 1e-12, 1.0 / rate_hz)
    u, _, _ = path(t)
    return [(float(tk), u[k]) for k, tk in enumerate(t)]


@dataclass(frozen=True)
class StepScore:
    """A step's outcome (module docstring).

    Attributes
    ----------
    t10, t95 : float
        Time from the command to 10 % and to 95 % of the step [s] (NaN: not reached).
    t10_reference : float
        Time from the command to 10 % of the step of the shaped reference [s] (the shaper's
        share of ``t10``; the rest is the controller's and the tendons').
    overshoot : float
        max s - 1 after the command (0 if never past the target).
    tension_max : float
        Largest tendon tension of the run [N].
    diverged : bool
        The run was stopped as diverged.
    """

    t10: float
    t95: float
    t10_reference: float
    overshoot: float
    tension_max: float
    diverged: bool


def _first(t: FloatArray, mask: NDArray[np.bool_]) -> float:
    k = np.flatnonzero(mask)
    return float(t[k[0]]) if k.size else math.nan


def score_step(result: SimResult, trial: StepTrial) -> StepScore:
    """The step's score from the true bending of ``result`` (module docstring)."""
    goal = np.asarray(trial.target, dtype=float)
    d = float(np.linalg.norm(goal))
    after = result.t >= trial.t_command
    s = (result.ux * goal[0] + result.uy * goal[1]) / (d * d)
    t = result.t[after] - trial.t_command
    s = s[after]
    s_ref = (result.u_ref[after] @ goal) / (d * d)
    return StepScore(
        t10=_first(t, s >= 0.1),
        t95=_first(t, s >= 0.95),
        t10_reference=_first(t, s_ref >= 0.1),
        overshoot=max(float(s.max()) - 1.0, 0.0) if s.size else math.nan,
        tension_max=float(np.max(result.tensions)),
        diverged=result.diverged_at is not None,
    )


def run_step(
    design: Controller2D,
    plant: WristParams | Plant,
    rig: RigSettings,
    path: LiveCommands,
    trial: StepTrial,
) -> tuple[SimResult, StepScore]:
    """Run ``trial`` on ``plant`` with ``rig``'s actuation and camera: ``design`` on the
    shaped live ``path`` (reset, no command) until :data:`AFTER_COMMAND` after the command."""
    driven = TargetDriven(design, path, trial.commands())
    result = simulate_rig(plant, driven, path, rig, trial.t_command + AFTER_COMMAND)
    return result, score_step(result, trial)
