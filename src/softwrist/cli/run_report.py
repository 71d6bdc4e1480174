"""The end of ``softwrist run``: the log's metadata, the report, the exit status.

The timing table and the tracking metrics are printed, the timing file LOG.timing.json and the
outcome in the log's metadata written, the log exported as ``--format`` asks; anything but a
clean run gets one line on stderr (exit status: :mod:`softwrist.cli.run`).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from softwrist.cli.options import plant_wrist
from softwrist.cli.record import options
from softwrist.cli.twin import twin_settings
from softwrist.errors import ConfigError
from softwrist.hardware.loop import (
    LoopConfig,
    RunOutcome,
)
from softwrist.hardware.safety import StopSignals
from softwrist.io.export import Format, export_log
from softwrist.io.rig_log import record_outcome
from softwrist.model.params import WristParams

__all__ = ["final_status", "log_meta", "report"]


def log_meta(
    args: argparse.Namespace, model: WristParams, cfg: LoopConfig, design: str
) -> dict[str, object]:
    """The log's metadata: the run's resolved settings (the model wrist, the virtual wrist
    with ``--plant-set``, the twin, the loop) and every option as parsed."""
    return {
        "motion": args.motion,
        "gamma": cfg.gamma,
        "motion_start": args.start,
        "rate_hz": cfg.rate_hz,
        "design": design,
        "virtual": bool(args.virtual),
        "fast": bool(args.fast),
        "plant": args.plant if args.virtual else "hardware",
        "plant_set": list(args.plant_set),
        "twin": twin_settings(args.twin, args.twin_set) if args.plant == "twin" else None,
        "wrist": model,
        "plant_wrist": plant_wrist(model, args.plant_set) if args.virtual else None,
        "loop": cfg,
        "seed": args.seed,
        "options": options(args),
    }


def report(args: argparse.Namespace, outcome: RunOutcome, signals: StopSignals) -> int:
    """Print the timing table and the metrics, write LOG.timing.json, the outcome in the log's
    metadata and ``--format``'s export; the exit status (:func:`final_status`).

    ``signals`` is deferred (the motors are off): a Ctrl-C, SIGTERM or SIGHUP while the report
    is written is recorded, the report finished (the log and its sidecar complete), and the
    exit status is then 128 + the signal."""
    print(outcome.timing.table(simulated=bool(args.virtual and args.fast)))
    if outcome.priority:
        print(f"scheduling priority: {outcome.priority}")
    extra: dict[str, object] = {
        "reason": outcome.reason,
        "motors_disabled_confirmed": outcome.disabled,
        "ramp_completed": outcome.ramped,
        "stop_problem": outcome.stop_problem,
        "log_error": outcome.log_error,
        "warnings": list(outcome.warnings),
        "frames": outcome.frames,
        "valid_frames": outcome.valid_frames,
        "priority": outcome.priority,
    }
    if outcome.link is not None:
        extra["link"] = vars(outcome.link)
    m = outcome.metrics
    extra["metrics"] = m.as_dict() if m is not None else None
    timing_path = args.log.with_suffix(".timing.json")
    saved = ""
    try:
        outcome.timing.save(timing_path, extra)
    except OSError as exc:
        saved = f"; timing file {timing_path} not written: {' '.join(str(exc).split())}"
    saved += record_outcome(args.log, extra) + _export(args.log, args.format)
    if m is not None:
        settle = "not settled" if m.settling_time_s is None else f"{m.settling_time_s:.3f} s"
        truth = "true" if args.virtual else "estimated"
        print(
            f"frames: {outcome.frames} ({outcome.valid_frames} valid); tracking RMSE ({truth} "
            f"alpha) {m.rmse_rad:.4f} rad, settling {settle}, final error "
            f"{m.steady_state_error_rad:.4f} rad; log {args.log}"
        )
    sys.stdout.flush()  # the report is out before the status is decided
    return final_status(outcome, saved, signals.pending)


def _export(log: Path, fmt: Format) -> str:
    """Write the log as ``--format`` asks; "" or why it could not (for the final line)."""
    try:
        export_log(log, fmt)
    except ConfigError as exc:
        return f"; {exc}"
    return ""


def final_status(outcome: RunOutcome, saved: str, pending: int | None = None) -> int:
    """One line on stderr for anything but a clean run; the exit status (module docstring).

    ``pending``: a signal that came after the loop, while the report was written: 128 + it (a
    run stopped by a signal keeps that signal's status), named at the end of the line."""
    log = f"; {outcome.log_error}" if outcome.log_error and outcome.completed else ""
    late = ""
    if pending and not outcome.interrupted_by:
        name = "Ctrl-C" if pending == signal.SIGINT else signal.Signals(pending).name
        late = f"interrupted ({name}) while the report was written; the log and its sidecar " \
               "are complete"  # fmt: skip
    status = 128 + pending if late and pending else 1
    if outcome.completed and not (outcome.warnings or saved or log):
        if late:
            print(f"softwrist run: completed; {late}", file=sys.stderr)
            return status
        return 0
    late = f"; {late}" if late else ""
    if outcome.completed:
        warned = "; ".join(outcome.warnings) or "completed"
        print(f"softwrist run: warning: {warned}{log}{saved}{late}", file=sys.stderr)
        return status
    motors = "motors disabled (confirmed by the device)"
    if not outcome.disabled:
        motors = (
            f"motors_disabled_confirmed: false ({outcome.stop_problem}): the host could not "
            "command the ramp, the device watchdog is relied on to disable the motors"
        )
    print(f"softwrist run: safe stop: {outcome.reason}; {motors}{saved}{late}", file=sys.stderr)
    return 128 + outcome.interrupted_by if outcome.interrupted_by else status
