"""Metrics of a run, as pure functions of a :class:`SimResult` (the paper's definitions).

* RMSE of alpha_ref - alpha over the whole run on the uniform grid [rad];
* settling time: from the start of the move until |alpha - alpha_final| stays within
  ``band`` (2 %) of the move [s];
* settling time to the response's own final value: the same, with alpha(end) in place of the
  target (the paper's hardware figure: a response that ends off the target still settles) [s];
* steady-state error |alpha_ref(end) - alpha(end)| [rad];
* peak |error| [rad];
* recovery time after the disturbance: until |error| is back within the same band [s];
* recovery time to the response's own final value: until |alpha - alpha(end)| stays within the
  band (the paper's hardware push test: its error "stabilises" off the target) [s];
* peak and RMS tendon tension [N]; solver statistics;
* whether, and when, the run diverged (it then ends there).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from softwrist.simulation.results import SimResult

__all__ = [
    "Metrics",
    "compute_metrics",
    "recovery_time",
    "recovery_time_to_final",
    "rmse",
    "settling_time",
    "settling_time_to_final",
]


def rmse(result: SimResult) -> float:
    """Root-mean-square tracking error over the whole run [rad]."""
    return float(np.sqrt(np.mean(result.error**2)))


def _last_exit(t: np.ndarray, outside: np.ndarray, since: float) -> float | None:
    """Time after ``since`` of the last sample outside the band (None if it never settles)."""
    idx = np.flatnonzero(outside & (t >= since))
    if idx.size == 0:
        return since
    if idx[-1] == t.size - 1:
        return None
    return float(t[idx[-1] + 1])


def settling_time(result: SimResult, band: float = 0.02) -> float | None:
    """Time from the move start until |alpha - alpha_final| stays within ``band`` of the move."""
    final = float(result.alpha_ref[-1])
    move = abs(final - float(result.alpha_ref[0])) or 1.0
    outside = np.abs(result.alpha - final) > band * move
    end = _last_exit(result.t, outside, result.motion_start)
    return None if end is None else end - result.motion_start


def settling_time_to_final(result: SimResult, band: float = 0.02) -> float | None:
    """Time from the move start until |alpha - alpha(end)| stays within ``band`` of the move
    [s]: settling to where the response ends, not to the target (a response that still
    oscillates by more than the band at the end settles only near the end)."""
    move = abs(float(result.alpha_ref[-1]) - float(result.alpha_ref[0])) or 1.0
    outside = np.abs(result.alpha - float(result.alpha[-1])) > band * move
    end = _last_exit(result.t, outside, result.motion_start)
    return None if end is None else end - result.motion_start


def recovery_time(result: SimResult, band: float = 0.02) -> float | None:
    """Time after the disturbance until |error| is back within ``band`` of the move [s]."""
    if result.disturbance_start is None:
        return None
    move = abs(float(result.alpha_ref[-1]) - float(result.alpha_ref[0])) or 1.0
    start = result.disturbance_start
    outside = np.abs(result.error) > band * move
    end = _last_exit(result.t, outside, start)
    return None if end is None else end - start


def recovery_time_to_final(result: SimResult, band: float = 0.02) -> float | None:
    """Time after the disturbance until |alpha - alpha(end)| stays within ``band`` of the move
    [s]: the recovery to where the response ends (None without a disturbance, or if the
    response is still outside the band at the end)."""
    if result.disturbance_start is None:
        return None
    move = abs(float(result.alpha_ref[-1]) - float(result.alpha_ref[0])) or 1.0
    start = result.disturbance_start
    outside = np.abs(result.alpha - float(result.alpha[-1])) > band * move
    end = _last_exit(result.t, outside, start)
    return None if end is None else end - start


@dataclass(frozen=True)
class Metrics:
    """The metrics of one run (units in the names)."""

    rmse_rad: float
    settling_time_s: float | None
    steady_state_error_rad: float
    peak_error_rad: float
    recovery_time_s: float | None
    peak_tension_N: float
    rms_tension_N: float
    solve_time_median_us: float
    solve_time_p99_us: float
    solver_failures: int
    qp_iterations_max: int
    unreachable_points: int
    diverged: bool = False
    diverged_at_s: float | None = None
    #: settling into 2 % of the move around the response's own final value (the paper's
    #: hardware figure); None where it is not computed (the rig loop's running statistics)
    settling_time_to_final_s: float | None = None
    #: recovery after the disturbance to within 2 % of the move of the response's own final
    #: value (the paper's push test); None without a disturbance or where not computed
    recovery_time_to_final_s: float | None = None

    def as_dict(self) -> dict[str, float | int | None]:
        """JSON-ready dictionary (NaN becomes None)."""
        out = asdict(self)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in out.items()}


def compute_metrics(result: SimResult, band: float = 0.02) -> Metrics:
    """All metrics of a run (module docstring)."""
    solve_us = result.step_solve_time_s * 1e6
    return Metrics(
        rmse_rad=rmse(result),
        settling_time_s=settling_time(result, band),
        settling_time_to_final_s=settling_time_to_final(result, band),
        steady_state_error_rad=float(abs(result.alpha_ref[-1] - result.alpha[-1])),
        peak_error_rad=float(np.max(np.abs(result.error))),
        recovery_time_s=recovery_time(result, band),
        recovery_time_to_final_s=recovery_time_to_final(result, band),
        peak_tension_N=float(np.max(result.tensions)),
        rms_tension_N=float(np.sqrt(np.mean(result.tensions**2))),
        solve_time_median_us=float(np.median(solve_us)) if solve_us.size else math.nan,
        solve_time_p99_us=float(np.percentile(solve_us, 99)) if solve_us.size else math.nan,
        solver_failures=int(np.count_nonzero(~result.step_ok)),
        qp_iterations_max=int(result.step_iterations.max()) if result.step_iterations.size else 0,
        unreachable_points=int(result.unreachable),
        diverged=result.diverged,
        diverged_at_s=result.diverged_at,
    )
