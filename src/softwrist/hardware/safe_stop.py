"""The rig loop's one safe stop: host targets, ramp to pretension at the estimated pose, disable.

:class:`SafeStop` is the part of :class:`~.loop.RigLoop` that ends every run, whichever its
commander (the host's controller or the board's) and whatever ended it: the motors
are handed back to the host's targets (:meth:`SafeStop._host_targets`; the on-board loop's
``$M``), the targets ramp from where the motors were commanded to the pretension at the last
finite estimate of the pose over ``limits.ramp_s`` (:func:`~.safety.ramp_targets`, one cycle
of the loop per step, each logged with :data:`~softwrist.io.rig_log.FLAG_STOPPING`), then the
drivers are disabled and the log says whether the device confirmed it. Nothing raises out of
it; when the host cannot command the ramp or the disable, the log says the device's watchdog is
relied on.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from softwrist.control.angle_estimator import AngleEstimator
from softwrist.errors import DeviceError
from softwrist.hardware.clock import Clock
from softwrist.hardware.loop_types import LoopConfig, Rig, one_line, stop_cause
from softwrist.hardware.safety import StopSignal, pretension_steps, ramp_targets
from softwrist.io.rig_log import RigLogWriter
from softwrist.io.run_stats import RunMetrics
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import TendonParams

__all__ = ["SafeStop"]


class SafeStop:
    """The safe stop (module docstring); mixed into the loop, whose state it uses.

    The loop provides :meth:`_act`, :meth:`_note` and :meth:`_stop_cycle`, and may override
    :meth:`_host_targets`.
    """

    rig: Rig
    clock: Clock
    config: LoopConfig
    estimator: AngleEstimator
    log: RigLogWriter | None
    dt: float
    e: NDArray[np.float64]
    _targets: NDArray[np.float64]
    _alpha_ok: float
    _stage: str
    _stopping_logged: bool
    _log_failed: bool = False
    metrics: RunMetrics

    def _log_row(self, values: Callable[[], list[object]]) -> str | None:
        """Add one log row (``values()``, in the order of
        :func:`~softwrist.io.rig_log.log_columns`) to the metrics and the log; the reason to stop
        the first time that fails (a full disk, a write error), else None. Never raises an
        Exception: a log that failed must not keep the safe stop from the motors, and after the
        first failure nothing accumulates (the log's reserve takes the safe stop's rows).
        """
        try:
            row = values()
            self.metrics.add(row)
            if self.log is not None:  # after a failure its reserve takes the stop's rows
                self.log.write(row)
        except Exception as exc:
            if self._log_failed:
                return None
            self._log_failed = True
            err = self.log.error if self.log is not None else None
            return err or f"log failed: {type(exc).__name__}: {one_line(exc)}"
        return None

    def _act(self) -> tuple[TendonParams, StepperConfig, TendonSpringConfig]:
        raise NotImplementedError

    def _note(self, text: str) -> None:
        """A log row with the time, :data:`~softwrist.io.rig_log.FLAG_STOPPING` and ``text``."""
        raise NotImplementedError

    def _stop_cycle(self, t_sched: float, target: NDArray[np.float64], event: str) -> None:
        """One cycle of the ramp at ``t_sched`` [s]: the world advances (if it can), ``target``
        [microsteps, shape (N_t,)] goes out, the cycle is logged with ``event`` and
        :data:`~softwrist.io.rig_log.FLAG_STOPPING` (then ``_stopping_logged`` is set)."""
        raise NotImplementedError

    def _host_targets(self) -> None:
        """Before the ramp: make the device follow the host's targets, with ``_targets`` where
        the motors were last commanded (the loop asks its commander; host-side: nothing)."""

    def _safe_stop(self, t0: float, reason: str) -> tuple[bool, bool, str]:
        """Ramp to pretension at the estimated pose, then disable; log the stop and its cause.

        Returns (ramped to the end, disable confirmed by the device, what went wrong or "").
        Nothing raises out of it: a second Ctrl-C or signal cuts the ramp short and disables.
        """
        self._stopping_logged = False
        problem = ""
        ramped = False
        if self.rig.link.is_open:
            try:
                self._ramp(t0, reason)
                ramped = True
            except (Exception, KeyboardInterrupt, StopSignal) as exc:
                problem = f"the ramp failed: {stop_cause(self._stage, exc)[0]}"
        else:
            problem = "the link is closed, no ramp could be commanded"
        if not self._stopping_logged:
            self._note(f"safe stop: {reason}")
        disabled, why = self._disable()
        if disabled:
            self._note("motors disabled: confirmed by the device")
        else:
            problem = "; ".join(p for p in (problem, why) if p)
            self._note(f"motors_disabled_confirmed=false: {problem}; the host could not command "
                       "the safe stop, the device watchdog is relied on")  # fmt: skip
        if self.log is not None:
            self.log.flush()
        return ramped, disabled, problem

    def _ramp(self, t0: float, reason: str) -> None:
        alpha = self._alpha_ok
        try:
            alpha = self.estimator.predict(self.clock.now()).alpha
        except Exception:
            pass
        alpha = alpha if math.isfinite(alpha) else self._alpha_ok
        self._host_targets()
        goal = pretension_steps(self.config.pretension, alpha * self.e, *self._act())
        if not np.all(np.isfinite(goal)):
            goal = self._targets  # nowhere sensible to go: hold, then disable
        n = max(round(self.config.limits.ramp_s * self.config.rate_hz), 1)
        for i, target in enumerate(ramp_targets(self._targets, goal, n)):
            self._stop_cycle(t0 + i * self.dt, target, f"safe stop: {reason}" if i == 0 else "")

    def _disable(self) -> tuple[bool, str]:
        """Disable the drivers; (confirmed by the device's reply, why not)."""
        link = self.rig.link
        why = ""
        for _ in range(2):  # a second attempt only after an interrupt
            if not link.is_open:
                return False, why or "the link is closed, no disable could be commanded"
            try:
                status = link.disable()
            except DeviceError as exc:
                return False, f"the disable failed: {exc}"
            except (KeyboardInterrupt, StopSignal):
                why = "the disable was interrupted"
                continue
            if status.enabled:
                return False, f"the device still reports the drivers enabled (flags {status.flags})"
            return True, ""
        return False, why
