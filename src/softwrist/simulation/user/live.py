"""A live reference: velocity commands integrated as they arrive, with no future to preview.

:class:`LiveReference` is the live-command path
(:class:`~softwrist.control.live_command.LiveCommands`) of a user's velocity commands: its past is
the integral of the commands it was given (u(t) continuous, piecewise linear; u' the command in
force) and whose future, the points a design previews, is what a live source can know:
``"extrapolate"`` the current command carried on, u_k + w_k (t - t_k), or ``"hold"`` the
current pose. The pose stays within the bending limit ``bend_max``.

:class:`UserDriven` closes the user's loop inside the one controller contract: it wraps a
design, steps the user at the decoder's rate with the newest frame (what the user sees), hands
the command to the reference and then steps the design, so any loop that runs a
:class:`~softwrist.control.command.Controller2D` (``simulate_rig``) runs a user.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.command import Command, Controller2D, Frame, PathLike
from softwrist.control.live_command import LiveCommands
from softwrist.errors import ConfigError
from softwrist.simulation.user.user import MyoelectricUser

__all__ = ["LiveReference", "Preview", "UserDriven"]

FloatArray = NDArray[np.float64]
Preview = Literal["extrapolate", "hold"]


class LiveReference(LiveCommands):
    """Velocity commands integrated into a reference (module docstring): the
    :class:`~softwrist.control.live_command.LiveCommands` path of a simulated user's rate
    commands, with a choice of what it says of the future.

    Parameters
    ----------
    preview : {"extrapolate", "hold"}
        What the reference says of times after the last command.
    bend_max : float
        Largest |u| [rad] the integrated pose reaches.
    start : array_like, shape (2,)
        Pose at t = 0 [rad].
    announced : bool
        Whether it says it is live (:attr:`live`); False presents the values after the last
        command as a preview of a known future, which a design then plans on.
    """

    def __init__(
        self,
        preview: Preview,
        bend_max: float,
        start: ArrayLike = (0.0, 0.0),
        announced: bool = True,
    ) -> None:
        if preview not in ("extrapolate", "hold"):
            raise ConfigError(f"preview = {preview!r}; allowed 'extrapolate', 'hold'")
        self.preview = preview
        self.announced = bool(announced)
        super().__init__(bend_max, start)

    @property
    def live(self) -> bool:
        """True: the values after the last command are not a preview
        (:class:`~softwrist.control.live_preview.LiveSource`), unless not ``announced``."""
        return self.announced

    def command(self, t: float, rate: ArrayLike) -> None:
        """The command (ux', uy') [rad/s] from time ``t`` [s] on (t not before the last)."""
        t0 = self.now[0]
        if t < t0:
            raise ConfigError(f"command at t = {t!r} s before the last one at {t0!r} s")
        self.velocity(t, rate)

    def future(self, tau: FloatArray, rate: FloatArray) -> FloatArray:
        """The rate after the last command: carried on (``"extrapolate"``) or 0 (``"hold"``)."""
        return np.zeros_like(rate) if self.preview == "hold" else rate


class UserDriven:
    """A design driven by a simulated user through a live reference (module docstring).

    Parameters
    ----------
    design : Controller2D
        The controller.
    user : MyoelectricUser
        The user (aimed at its target by the caller).
    reference : LiveReference
        The reference the user's commands build; the path the loop is run on.
    """

    def __init__(
        self, design: Controller2D, user: MyoelectricUser, reference: LiveReference
    ) -> None:
        self.design = design
        self.user = user
        self.reference = reference
        self.Ts = design.Ts
        self._next = 0.0
        self._seen = reference.start.copy()

    def reset(self, path: PathLike) -> None:
        """Restart the reference, the user (same target) and the design on the reference
        (``path`` is the loop's: it must be :attr:`reference`)."""
        if path is not self.reference:
            raise ConfigError("a user-driven design runs on its own live reference")
        self.reference.reset()
        self.user.reset(self.user.target)
        self._next = 0.0
        self._seen = self.reference.start.copy()
        self.design.reset(path)

    def follow(self, path: PathLike) -> None:
        """Not supported: the user's reference is the only one (ConfigError)."""
        raise ConfigError("a user-driven design follows its user's reference only")

    def update(self, t: float, frame: Frame | None) -> Command:
        """Step the user when due (seeing the newest frame), then the design."""
        if frame is not None:
            self._seen = np.asarray(frame.u, dtype=float)
        while t >= self._next - 1e-9:
            self.reference.command(self._next, self.user.step(self._next, self._seen))
            self._next += self.user.period
        return self.design.update(t, frame)
