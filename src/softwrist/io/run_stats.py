"""Running statistics of a rig run: timing and tracking metrics in memory that does not grow.

The end-of-run report of ``softwrist run`` never reads the log back (a 24 h run at 100 Hz has
8.6 million rows). :class:`TimingStats` keeps counts, sums, extrema and a logarithmic histogram
per quantity; :class:`RunMetrics` is fed the same rows as the log and gives the
:class:`~softwrist.simulation.metrics.Metrics` that ``compute_metrics(read_rig_log(LOG))``
gives (percentiles to 0.05 %, everything else exactly; see :class:`RunMetrics` for the one
case that differs).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from softwrist.simulation.metrics import Metrics

__all__ = ["Quantiles", "RunMetrics", "TimingStats"]

_LO, _HI, _RATIO = 1e-9, 1e6, 1.001  # histogram range (|x| in any unit) and bin ratio
_NBINS = math.ceil(math.log(_HI / _LO) / math.log(_RATIO))
_FLAG_OUTER, _FLAG_STOPPING, _FLAG_UNREACHABLE = 8, 16, 32  # as rig_log.FLAG_*


class Quantiles:
    """Count, mean, standard deviation, extrema and approximate percentiles of a stream.

    Values are binned by magnitude in bins of ratio 1.001 from 1e-9 to 1e6 (one per sign;
    smaller magnitudes count as 0), so a percentile is within 0.05 % of the exact one (clipped
    to the exact extrema) and the memory is fixed (2 x 34,544 counters).
    """

    def __init__(self) -> None:
        self.n = 0
        self._mean = self._m2 = 0.0
        self.min, self.max = math.inf, -math.inf
        self._pos = np.zeros(_NBINS + 1, dtype=np.int64)
        self._neg = np.zeros(_NBINS + 1, dtype=np.int64)
        self._zero = 0

    def add(self, x: float) -> None:
        """Add one finite value (NaN and inf are ignored)."""
        if not math.isfinite(x):
            return
        self.n += 1
        d = x - self._mean
        self._mean += d / self.n
        self._m2 += d * (x - self._mean)
        self.min, self.max = min(self.min, x), max(self.max, x)
        a = abs(x)
        if a < _LO:
            self._zero += 1
            return
        k = min(int(math.log(a / _LO) / math.log(_RATIO)), _NBINS)
        (self._pos if x > 0 else self._neg)[k] += 1

    @property
    def mean(self) -> float:
        """Mean (NaN if empty)."""
        return self._mean if self.n else math.nan

    @property
    def std(self) -> float:
        """Population standard deviation (NaN if empty)."""
        return math.sqrt(self._m2 / self.n) if self.n else math.nan

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile, q in [0, 100], numpy's linear one to 0.05 % (NaN if empty)."""
        if not self.n:
            return math.nan
        rank = q / 100.0 * (self.n - 1)
        lo = self._value(math.floor(rank))
        return lo + (rank - math.floor(rank)) * (self._value(math.ceil(rank)) - lo)

    def _value(self, i: int) -> float:  # the i-th smallest value (from 0), to its bin
        if i <= 0 or i >= self.n - 1:
            return self.min if i <= 0 else self.max
        m = _NBINS + 1
        counts = np.concatenate([self._neg[::-1], [self._zero], self._pos])
        k = int(np.searchsorted(np.cumsum(counts), i + 1))
        if k == m:
            return 0.0
        j = m - 1 - k if k < m else k - m - 1
        v = _LO * _RATIO ** (j + 0.5) * (-1.0 if k < m else 1.0)
        return min(max(v, self.min), self.max)

    def summary(self, scale: float = 1.0) -> dict[str, float]:
        """mean, std, min, p50, p99, max times ``scale`` (all 0 if empty)."""
        if not self.n:
            return dict.fromkeys(("mean", "std", "min", "p50", "p99", "max"), 0.0)
        return {
            "mean": self.mean * scale,
            "std": self.std * scale,
            "min": self.min * scale,
            "p50": self.percentile(50) * scale,
            "p99": self.percentile(99) * scale,
            "max": self.max * scale,
        }


class TimingStats:
    """Per-cycle timing of a run, accumulated cycle by cycle (seconds).

    Parameters
    ----------
    nominal_period : float
        The scheduled period [s].

    Attributes
    ----------
    period, jitter, compute : Quantiles
        Start-to-start period, start minus scheduled start, and work time of the cycles.
    deadline_misses : int
        Cycles whose work ended after the next cycle's scheduled start.
    skipped : int
        Cycles not run because the loop was more than a full period late (overruns).
    """

    def __init__(self, nominal_period: float) -> None:
        self.nominal_period = float(nominal_period)
        self.period, self.jitter, self.compute = Quantiles(), Quantiles(), Quantiles()
        self.deadline_misses = 0
        self.skipped = 0
        self._last_start: float | None = None

    @property
    def cycles(self) -> int:
        """Cycles added."""
        return self.jitter.n

    def add(self, start: float, jitter: float, compute: float) -> None:
        """One cycle: its start time, jitter and work time [s]."""
        if self._last_start is not None:
            self.period.add(start - self._last_start)
        self._last_start = start
        self.jitter.add(jitter)
        self.compute.add(compute)
        self.deadline_misses += int(jitter + compute > self.nominal_period)

    @classmethod
    def from_cycles(
        cls, starts: ArrayLike, jitter: ArrayLike, compute: ArrayLike, dt: float, skipped: int = 0
    ) -> TimingStats:
        """From arrays of cycle start times, jitters and work times [s] at period ``dt`` [s]."""
        out = cls(dt)
        s_, j_, c_ = (np.asarray(x, dtype=float) for x in (starts, jitter, compute))
        for s, j, c in zip(s_, j_, c_, strict=True):
            out.add(float(s), float(j), float(c))
        out.skipped = int(skipped)
        return out

    def summary(self) -> dict[str, object]:
        """JSON-ready statistics: mean, std, min, p50, p99, max in ms, and the miss count."""
        out: dict[str, object] = {
            "cycles": self.cycles,
            "nominal_period_ms": self.nominal_period * 1e3,
        }
        for name in ("period", "jitter", "compute"):
            out[f"{name}_ms"] = getattr(self, name).summary(1e3)
        out["deadline_misses"] = self.deadline_misses
        out["skipped_cycles"] = self.skipped
        return out

    def table(self, simulated: bool = False) -> str:
        """A fixed-width text table of :meth:`summary`.

        ``simulated``: the loop ran in simulated time (``softwrist run --fast``), whose cycles
        have no deadline; the misses are then not judged (their count stays in :meth:`summary`).
        """
        s = self.summary()
        lines = [
            f"timing: {self.cycles} cycles at {self.nominal_period * 1e3:.3f} ms nominal",
            f"{'[ms]':10s}{'mean':>9s}{'std':>9s}{'min':>9s}{'p50':>9s}{'p99':>9s}{'max':>9s}",
        ]
        for name in ("period", "jitter", "compute"):
            st = s[f"{name}_ms"]
            assert isinstance(st, dict)
            vals = "".join(f"{st[k]:9.3f}" for k in ("mean", "std", "min", "p50", "p99", "max"))
            lines.append(f"{name:10s}{vals}")
        n = max(self.cycles, 1)
        misses = (
            "not judged (simulated time: no cycle has a deadline)"
            if simulated
            else f"{self.deadline_misses} of {self.cycles} "
            f"({100.0 * self.deadline_misses / n:.2f} %)"
        )
        lines.append(f"deadline misses: {misses}, skipped cycles: {self.skipped}")
        return "\n".join(lines)

    def save(self, path: str | Path, extra: Mapping[str, object] | None = None) -> None:
        """Write :meth:`summary` (plus ``extra``) as JSON."""
        data = {**self.summary(), **(dict(extra) if extra else {})}
        Path(path).write_text(json.dumps(data, indent=2, allow_nan=False, default=str) + "\n")


class RunMetrics:
    """The tracking metrics of a rig log, accumulated row by row (module docstring).

    Fed every log row (the values in the order of ``columns``); the safe stop's rows are left
    out, as :func:`~softwrist.io.rig_log.read_rig_log` leaves them out. The settling time needs
    the final reference before it can judge a sample, so the samples since the reference last
    changed are kept (at most one move's worth) and judged when it holds still or the run ends.
    The one difference from the whole-log computation: after a second move (a retarget), the
    samples from the end of the first move to the retarget are taken as outside the new band.

    Parameters
    ----------
    columns : sequence of str
        The log's columns (:func:`~softwrist.io.rig_log.log_columns`).
    labels : sequence of int
        Tendon numbers.
    motion_start : float
        Start of the move [s] (the settling time counts from it).
    band : float
        Settling band, a fraction of the move.
    """

    def __init__(
        self,
        columns: Sequence[str],
        labels: Sequence[int],
        motion_start: float,
        band: float = 0.02,
    ) -> None:
        ix = {c: i for i, c in enumerate(columns)}
        self._i = [ix[c] for c in ("t", "alpha_ref", "alpha", "alpha_est", "flags", "solve_us",
                                   "qp_ok")]  # fmt: skip
        self._f = [(ix[f"Ftrue{k}"], ix[f"F{k}"]) for k in labels]
        self.motion_start, self.band = float(motion_start), float(band)
        self.n = 0
        self._sq = self._peak = self._f_sq = 0.0
        self._f_peak = -math.inf
        self._f_n = self._failures = self._unreachable = 0
        self._first_ref = self._last_ref = self._last_alpha = math.nan
        self._pending: list[tuple[float, float]] = []  # (t, alpha) since the reference moved
        self._last_out: float | None = None  # t of the sample after the last one outside
        self._end_outside = False
        self.solve_us = Quantiles()

    def add(self, values: Sequence[object]) -> None:
        """One log row."""
        t, ref, a_true, a_est, flags, solve, ok = (float(values[i]) for i in self._i)  # type: ignore[arg-type]
        if int(flags) & _FLAG_STOPPING:
            return
        alpha = a_true if math.isfinite(a_true) else a_est
        if not self.n:
            self._first_ref = ref
        elif ref != self._last_ref:  # the reference moved: judge the samples once it stops
            self._pending.append((t, alpha))
        self.n += 1
        err = ref - alpha
        self._sq += err * err
        self._peak = max(self._peak, abs(err)) if not math.isnan(err) else math.nan
        for i_true, i_cmd in self._f:
            f_true = float(values[i_true])  # type: ignore[arg-type]
            f = f_true if math.isfinite(f_true) else float(values[i_cmd])  # type: ignore[arg-type]
            self._f_sq += f * f
            self._f_peak = max(self._f_peak, f) if not math.isnan(f) else math.nan
            self._f_n += 1
        if int(flags) & _FLAG_OUTER:
            self.solve_us.add(solve)
            self._failures += int(ok == 0)
        self._unreachable += int(bool(int(flags) & _FLAG_UNREACHABLE))
        if ref == self._last_ref or self.n == 1:
            self._judge_pending(ref)
            self._judge(t, alpha, ref)
        self._last_ref, self._last_alpha = ref, alpha

    def _width(self, final: float) -> float:
        return self.band * (abs(final - self._first_ref) or 1.0)

    def _judge(self, t: float, alpha: float, final: float) -> None:
        if t < self.motion_start:
            return
        if self._end_outside:
            self._last_out = t
        self._end_outside = abs(alpha - final) > self._width(final)

    def _judge_pending(self, final: float) -> None:
        if not self._pending:
            return
        self._end_outside = True  # before the move: at the old target, outside the new band
        for t, alpha in self._pending:
            self._judge(t, alpha, final)
        self._pending.clear()

    def metrics(self) -> Metrics:
        """The metrics so far (as ``compute_metrics`` of the log read back)."""
        self._judge_pending(self._last_ref)
        settle: float | None
        if self._end_outside:
            settle = None
        elif self._last_out is None:
            settle = 0.0
        else:
            settle = self._last_out - self.motion_start
        n = max(self.n, 1)
        solve_n = self.solve_us.n
        return Metrics(
            rmse_rad=math.sqrt(self._sq / n),
            settling_time_s=settle,
            steady_state_error_rad=abs(self._last_ref - self._last_alpha),
            peak_error_rad=self._peak,
            recovery_time_s=None,
            peak_tension_N=self._f_peak,
            rms_tension_N=math.sqrt(self._f_sq / max(self._f_n, 1)),
            solve_time_median_us=self.solve_us.percentile(50) if solve_n else math.nan,
            solve_time_p99_us=self.solve_us.percentile(99) if solve_n else math.nan,
            solver_failures=self._failures,
            qp_iterations_max=0,
            unreachable_points=self._unreachable,
        )
