"""``softwrist run``: the real-time loop on the rig, or on the virtual rig.

Hardware: ``softwrist run --port /dev/ttyACM0 --camera 0 --calib CAM.yaml --base BASE.yaml
--motion ulnar --log LOG.csv``. Virtual: ``softwrist run --virtual --motion ulnar --log LOG.csv``
runs the same loop against the device emulator, the simulated wrist and frames rendered from
its pose (``--fast``: simulated time, as fast as it can). Every cycle is logged to LOG.csv (each
row written at once, synced to disk every 100 ms); the timing table and the tracking metrics,
kept as running statistics, are printed at the end and written to LOG.timing.json. Anything that
ends a run early stops safely (tendons ramp to pretension, motors disabled): a lost marker, a
serial failure, a limit, a NaN, an error in any part of the loop, a full disk, Ctrl-C, SIGTERM
or SIGHUP. The log and the timing file record the stop, its cause and whether the device
confirmed the motors disabled (``motors_disabled_confirmed``); when the host could not command
the stop, the device's watchdog disables them and the message says so. Exit status: 0 completed,
1 after a safe stop or a warning (a target clamped to the bending limit), 2 bad input, 128 + the
signal after Ctrl-C (130), SIGTERM (143) or SIGHUP (129).

The controller is the robust design by default (``--design robust``); ``--design paper`` runs
the paper's ID-MPC, both from the one registry of designs (``softwrist simulate`` takes the same
names). ``--plant-set NAME=VALUE`` makes the virtual
wrist differ from the controller's model; ``--plant twin`` makes it the MuJoCo twin (a chain of
discs, an independent physics; ``--twin PRESET``, ``--twin-set NAME=VALUE``) instead of the
constant-curvature wrist.

``--onboard`` runs the controller on the board (protocol version 3, ``firmware/arm``): the
exported paper design at 1 kHz on the board's clock, the host only tracking the marker and
sending the frames and the reference (:mod:`softwrist.hardware.onboard`); with ``--virtual`` the
emulated board runs the exported library (real time only, the board keeps its own clock).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from softwrist.cli.options import SEED, Angle, Number, check_output_file, plant_wrist
from softwrist.cli.progress import Progress
from softwrist.cli.run_controllers import make_controller
from softwrist.cli.twin import add_twin_options, twin_settings
from softwrist.control.angle_estimator import EstimatorConfig
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.mpc_settings import TS_RANGE
from softwrist.control.planar_adapter import DEFAULT_POSE, POSE_POLICIES
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.hardware.camera_model import (
    default_base_path,
    default_camera_path,
    default_marker_path,
    load_calibration,
    load_marker_config,
    load_transform,
)
from softwrist.hardware.emulated_controller import board_controller
from softwrist.hardware.live import CameraThread, HardwareRig
from softwrist.hardware.loop import (
    Clock,
    LoopConfig,
    RealTimeClock,
    RigLoop,
    RunOutcome,
    SimulatedClock,
)
from softwrist.hardware.onboard import OnboardLink, OnboardLoop
from softwrist.hardware.onboard_virtual import OnboardVirtualRig
from softwrist.hardware.ros_bridge import RosBridge
from softwrist.hardware.safety import SafetyLimits, StopSignal, StopSignals, stop_signals
from softwrist.hardware.serial_link import LinkConfig, SerialLink
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.hardware.video import open_source
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant, VirtualRig
from softwrist.io.config import load_wrist
from softwrist.io.export import FORMATS, Format, check_format, export_log
from softwrist.io.rig_log import RigLogWriter, record_outcome
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import MAX_TENSION, WristParams
from softwrist.simulation.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from softwrist.simulation.plant import Plant
from softwrist.simulation.scenarios import MOTIONS

__all__ = ["CameraThread", "HardwareRig", "make_controller", "register", "run"]


def _add_rig_arguments(p: argparse.ArgumentParser) -> None:
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--port", metavar="DEV", help="serial port of the board (e.g. /dev/ttyACM0)")
    where.add_argument(
        "--virtual", action="store_true", help="run against the emulator and the simulated wrist"
    )
    p.add_argument(
        "--camera",
        default="0",
        metavar="SRC",
        help="camera index, video file or image directory (hardware; recordings are replayed "
        "at their frame rate; default 0)",
    )
    p.add_argument(
        "--calib",
        type=Path,
        default=None,
        metavar="CAM.yaml",
        help="camera calibration (OpenCV YAML/JSON); default: the packaged 640x480 example",
    )
    p.add_argument(
        "--base",
        type=Path,
        default=None,
        metavar="BASE.yaml",
        help="camera_T_base 4x4 [m]; default: the packaged side view",
    )
    p.add_argument(
        "--marker",
        type=Path,
        default=None,
        metavar="MARKER.yaml",
        help="tip marker config; default: the packaged DICT_4X4_50 id 0, 25 mm",
    )
    p.add_argument(
        "--config",
        metavar="FILE",
        help="wrist TOML or preset of the controller's model (default: the default wrist)",
    )
    p.add_argument(
        "--plant-set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="virtual plant parameter differing from the model (e.g. zeta=0.05, kb=0.6)",
    )
    p.add_argument(
        "--plant",
        choices=["cc", "twin"],
        default="cc",
        help="virtual: the simulated physics, cc (the constant-curvature wrist) or twin (the "
        "MuJoCo chain of discs, an independent physics; --twin, --twin-set) (default cc)",
    )
    add_twin_options(p)
    p.add_argument(
        "--fast",
        action="store_true",
        help="virtual: simulated time, as fast as it can (default: real time)",
    )
    p.add_argument(
        "--occlude",
        action="append",
        default=[],
        metavar="T0:T1",
        help="virtual: hide the marker from T0 to T1 [s] (repeatable)",
    )
    p.add_argument(
        "--camera-rate",
        type=Number(float, 0.0, 240.0, low_open=True, unit="Hz"),
        default=30.0,
        metavar="HZ",
        help="virtual camera frame rate [Hz] (default 30)",
    )
    p.add_argument(
        "--seed", type=SEED, default=0, help="virtual: seed of the frame noise (0..2^32-1)"
    )
    p.add_argument(
        "--reply-timeout",
        type=Number(float, 0.0, 10.0, low_open=True, unit="s"),
        default=None,
        metavar="S",
        help="serial reply timeout of one attempt [s] (default 0.005, or 0.05 with --fast); "
        "a lost reply is retried at once, within 0.25 s (2.5 s with --fast, whose loop time is "
        "not wall time), half the device watchdog",
    )


def _add_run_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--onboard",
        action="store_true",
        help="the board runs the exported paper design at 1 kHz and drives the motors; the "
        "host tracks the marker and streams frames and the reference (protocol 3; not with "
        "--fast, --ros or --design)",
    )
    p.add_argument(
        "--motion", choices=tuple(MOTIONS), default="ulnar", help="bending plane (default ulnar)"
    )
    p.add_argument(
        "--target",
        type=Angle(-math.pi / 2, math.pi / 2),
        default=math.radians(35.0),
        metavar="ANGLE",
        help="final bending angle, e.g. 35deg or 0.61rad (bare: rad; default 35deg)",
    )
    p.add_argument(
        "--move-time",
        type=Number(float, 0.0, 600.0, low_open=True, unit="s"),
        default=1.3,
        metavar="S",
        help="quintic move duration [s] (default 1.3)",
    )
    p.add_argument(
        "--start",
        type=Number(float, 0.0, 600.0, unit="s"),
        default=0.5,
        metavar="S",
        help="move start time [s] (default 0.5)",
    )
    p.add_argument(
        "--duration",
        type=Number(float, 0.0, 3600.0, low_open=True, unit="s"),
        default=5.0,
        metavar="S",
        help="run length [s], up to an hour (default 5)",
    )
    p.add_argument(
        "--rate",
        type=Number(float, 1.0, 1000.0, unit="Hz"),
        default=100.0,
        metavar="HZ",
        help="control rate [Hz], 1..1000 (default 100)",
    )
    p.add_argument(
        "--design",
        "--controller",
        dest="design",
        default=DEFAULT_CONTROLLER,
        metavar="NAME",
        help=f"controller design, as in simulate: {', '.join(CONTROLLERS)}, or "
        f"package.module:factory (default {DEFAULT_CONTROLLER}; --controller and the name "
        "idmpc for paper are deprecated)",
    )
    p.add_argument(
        "--ts",
        type=Number(float, TS_RANGE[0], TS_RANGE[1], unit="s"),
        default=None,
        metavar="S",
        help="outer-loop (MPC) sample time of the paper's design [s] (default: the paper's "
        f"{IDMPCSettings().Ts:g})",
    )
    p.add_argument(
        "--alpha-max",
        type=Angle(0.0, math.pi / 2, low_open=True),
        default=math.pi / 4,
        metavar="ANGLE",
        help="bending limit, e.g. 45deg (bare: rad; default 45deg)",
    )
    p.add_argument(
        "--tension-max",
        type=Number(float, 0.0, MAX_TENSION, low_open=True, unit="N"),
        default=None,
        metavar="N",
        help="tension limit [N] (default: the model's)",
    )
    p.add_argument(
        "--pretension",
        type=Number(float, 0.0, MAX_TENSION, unit="N"),
        default=1.0,
        metavar="N",
        help="tendon pretension [N] (default 1)",
    )
    p.add_argument(
        "--lost-marker-timeout",
        type=Number(float, 0.0, 60.0, low_open=True, unit="s"),
        default=0.5,
        metavar="S",
        help="hold this long without a valid frame, then stop [s] (default 0.5)",
    )
    p.add_argument(
        "--k-tendon",
        type=Number(float, 0.0, 1e6, low_open=True, unit="N/m"),
        default=2000.0,
        metavar="N/M",
        help="tendon stiffness [N/m] (default 2000)",
    )
    p.add_argument(
        "--pose-source",
        choices=POSE_POLICIES,
        default=None,
        help="pose at which the paper's design evaluates the tendon path of its travel "
        f"(default {DEFAULT_POSE}, as in simulation)",
    )
    p.add_argument(
        "--log",
        type=Path,
        default=Path("softwrist-run.csv"),
        metavar="LOG.csv",
        help="per-cycle log (default softwrist-run.csv), its metadata in LOG.json beside it",
    )
    p.add_argument("--format", choices=FORMATS, default="csv",
                   help="also write the log as LOG.mcap (ROS 2, Foxglove, PlotJuggler) or "
                   "LOG.mat (MATLAB) after the run (default csv: the log only)")  # fmt: skip
    p.add_argument(
        "--ros",
        nargs="?",
        const="softwrist",
        default=None,
        metavar="NODE",
        help="publish on ROS 2 the tracked pose (NODE/tip_pose, tip_transform, bending) and each "
        "cycle's tensions, reference, error and loop_timing, and move to each "
        "std_msgs/Float64 [rad] received on NODE/alpha_ref (node name default softwrist; "
        "needs rclpy)",
    )


def register(subparsers: Any) -> None:
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser(
        "run",
        help="run the real-time control loop on the rig or the virtual rig",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_rig_arguments(p)
    _add_run_arguments(p)
    p.set_defaults(func=run)


def _occlusions(specs: list[str]) -> tuple[tuple[float, float], ...]:
    """``--occlude T0:T1`` items: finite times with 0 <= T0 < T1 [s]."""
    out = []
    for s in specs:
        try:
            a, b = (float(x) for x in s.split(":"))
        except ValueError:
            raise ConfigError(f"--occlude {s!r}: expected T0:T1 in s") from None
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
            raise ConfigError(f"--occlude {s!r}: T0 and T1 must be finite, 0 <= T0 < T1 [s]")
        out.append((a, b))
    return tuple(out)


def _check_arguments(args: argparse.Namespace, model: WristParams) -> None:
    """Every check of the command line that needs no device: before anything starts."""
    check_output_file(args.log, "--log")
    check_format(args.format)
    if args.plant_set and not args.virtual:
        raise ConfigError("--plant-set changes the virtual wrist only; it needs --virtual")
    plant_wrist(model, args.plant_set)
    if args.plant == "twin" and not args.virtual:
        raise ConfigError("--plant twin is the virtual wrist; it needs --virtual")
    if args.plant != "twin" and (args.twin_set or args.twin != "default"):
        raise ConfigError("--twin and --twin-set need --plant twin")
    twin_settings(args.twin, args.twin_set)
    _occlusions(args.occlude)
    if args.design not in (*CONTROLLERS, "idmpc") and ":" not in args.design:
        raise ConfigError(f"unknown design {args.design!r}; allowed: "
                          f"{', '.join(CONTROLLERS)} or module:function")  # fmt: skip
    if args.tension_max is not None and args.tension_max > model.tendons.tension_max:
        raise ConfigError(f"--tension-max {args.tension_max:g} N is above the wrist's "
                          f"tension_max_N ({model.tendons.tension_max:g} N)")  # fmt: skip
    if args.pretension >= (args.tension_max or model.tendons.tension_max):
        raise ConfigError(f"--pretension {args.pretension:g} N must be below the tension limit")
    if args.onboard and (args.fast or args.ros or args.design not in (DEFAULT_CONTROLLER, "paper")):
        raise ConfigError("--onboard runs the board's exported paper design in real time: "
                          "it takes no --fast, --ros or --design")  # fmt: skip
    if args.port is not None and args.port.startswith("/") and not Path(args.port).exists():
        raise ConfigError(f"cannot open serial port {args.port}: no such device")


def _virtual_wrist(args: argparse.Namespace, model: WristParams) -> WristParams | Plant:
    """The virtual rig's wrist: the model with ``--plant-set``, as ``--plant`` simulates it
    (the parameters of the constant-curvature wrist, or the MuJoCo twin built from them)."""
    wrist = plant_wrist(model, args.plant_set)
    if args.plant != "twin":
        return wrist
    from softwrist.simulation.twin import WristTwin  # MuJoCo loads with the twin only

    return WristTwin(wrist, twin_settings(args.twin, args.twin_set))


def _loop_config(args: argparse.Namespace, model: WristParams) -> LoopConfig:
    limits = SafetyLimits(
        args.alpha_max, args.tension_max or model.tendons.tension_max, args.lost_marker_timeout
    )
    return LoopConfig(
        rate_hz=args.rate,
        duration_s=args.duration,
        gamma=MOTIONS[args.motion],
        pretension=args.pretension,
        stepper=StepperConfig(),
        spring=TendonSpringConfig(args.k_tendon),
        estimator=EstimatorConfig(),
        limits=limits,
    )


def _link_config(reply_timeout: float | None, fast: bool) -> LinkConfig:
    """Short attempts (a pty's round trip is 0.2-0.3 ms), retried within half the device
    watchdog: 0.25 s of the firmware's 0.5 s, or 2.5 s of the 5 s the virtual rig gives the
    board in simulated time (``--fast``: its loop time is not wall time, so a wall-clock
    hiccup of a shared machine costs retries, never the run)."""
    timeout = reply_timeout if reply_timeout is not None else (0.05 if fast else 0.005)
    budget = 2.5 if fast else 0.25
    return LinkConfig(reply_timeout_s=timeout, retries=50, retry_budget_s=max(budget, timeout))


def _execute(
    args: argparse.Namespace,
    rig: Any,
    clock: Clock,
    model: WristParams,
    cfg: LoopConfig,
    tracker: ArcTracker,
    signals: StopSignals,
) -> RunOutcome:
    ref = Reference(start=0.0, target=args.target, t0=args.start, duration=args.move_time)
    if args.onboard:
        return _execute_onboard(args, rig, clock, model, cfg, tracker, signals, ref)
    ctrl = make_controller(
        args.design,
        model,
        cfg.gamma,
        ts=args.ts,
        alpha_max=cfg.limits.alpha_max,
        pretension=cfg.pretension,
        rate_hz=cfg.rate_hz,
        camera_hz=args.camera_rate,
        stepper=cfg.stepper,
        spring=cfg.spring,
        pose=args.pose_source,
    )
    bridge = RosBridge(model.length, args.ros) if args.ros else None
    log = RigLogWriter(args.log, model.tendons.labels, _meta(args, model, cfg, args.design))
    try:
        loop = RigLoop(rig, tracker, ctrl, model, ref, cfg, clock, log)
        if bridge is not None:
            bridge.attach(loop)
        with Progress(cfg.duration_s, "run", unit="s") as bar:
            loop.progress = bar.update_to
            outcome = loop.run()  # every failure and signal in it ends in its safe stop
        signals.defer()  # the motors are off: let the clean-up and the report finish
        return outcome
    finally:
        log.close()
        if bridge is not None:
            bridge.close()


def _execute_onboard(
    args: argparse.Namespace,
    rig: Any,
    clock: Clock,
    model: WristParams,
    cfg: LoopConfig,
    tracker: ArcTracker,
    signals: StopSignals,
    ref: Reference,
) -> RunOutcome:
    """The loop of ``--onboard`` (:class:`~softwrist.hardware.onboard.OnboardLoop`)."""
    log = RigLogWriter(args.log, model.tendons.labels, _meta(args, model, cfg, "paper (on-board)"))
    try:
        loop = OnboardLoop(rig, tracker, model, ref, cfg, clock, log)
        with Progress(cfg.duration_s, "run", unit="s") as bar:
            loop.progress = bar.update_to
            outcome = loop.run()  # every failure and signal in it ends in its safe stop
        signals.defer()
        return outcome
    finally:
        log.close()


def _meta(
    args: argparse.Namespace, model: WristParams, cfg: LoopConfig, design: str
) -> dict[str, object]:
    """The log's metadata."""
    return {
        "motion": args.motion,
        "gamma": cfg.gamma,
        "motion_start": args.start,
        "rate_hz": cfg.rate_hz,
        "design": design,
        "virtual": bool(args.virtual),
        "plant": args.plant if args.virtual else "hardware",
        "plant_set": list(args.plant_set),
        "twin": twin_settings(args.twin, args.twin_set) if args.plant == "twin" else None,
        "wrist": model,
        "loop": cfg,
    }


def _report(args: argparse.Namespace, outcome: RunOutcome) -> int:
    print(outcome.timing.table())
    extra: dict[str, object] = {
        "reason": outcome.reason,
        "motors_disabled_confirmed": outcome.disabled,
        "ramp_completed": outcome.ramped,
        "stop_problem": outcome.stop_problem,
        "log_error": outcome.log_error,
        "warnings": list(outcome.warnings),
        "frames": outcome.frames,
        "valid_frames": outcome.valid_frames,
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
    return _final_status(outcome, saved)


def _export(log: Path, fmt: Format) -> str:
    """Write the log as ``--format`` asks; "" or why it could not (for the final line)."""
    try:
        export_log(log, fmt)
    except ConfigError as exc:
        return f"; {exc}"
    return ""


def _final_status(outcome: RunOutcome, saved: str) -> int:
    """One line on stderr for anything but a clean run; the exit status (module docstring)."""
    log = f"; {outcome.log_error}" if outcome.log_error and outcome.completed else ""
    if outcome.completed and not outcome.warnings and not saved and not log:
        return 0
    if outcome.completed:
        warned = "; ".join(outcome.warnings) or "completed"
        print(f"softwrist run: warning: {warned}{log}{saved}", file=sys.stderr)
        return 1
    motors = "motors disabled (confirmed by the device)"
    if not outcome.disabled:
        motors = (
            f"motors_disabled_confirmed: false ({outcome.stop_problem}): the host could not "
            "command the ramp, the device watchdog is relied on to disable the motors"
        )
    print(f"softwrist run: safe stop: {outcome.reason}; {motors}{saved}", file=sys.stderr)
    return 128 + outcome.interrupted_by if outcome.interrupted_by else 1


def run(args: argparse.Namespace) -> int:
    """Run the loop (module docstring); returns the exit status.

    SIGTERM and SIGHUP are handled as Ctrl-C from here on; an interrupt before the motors are
    enabled ends the program with one line and 128 + the signal.
    """
    try:
        with stop_signals() as signals:
            return _run(args, signals)
    except (KeyboardInterrupt, StopSignal) as exc:
        name = "Ctrl-C" if isinstance(exc, KeyboardInterrupt) else str(exc)[13:-1]
        print(f"softwrist run: interrupted ({name}) while starting; the motors were not "
              "enabled", file=sys.stderr)  # fmt: skip
        return 128 + (exc.signum if isinstance(exc, StopSignal) else 2)


def _run(args: argparse.Namespace, signals: StopSignals) -> int:
    calib = load_calibration(args.calib or default_camera_path())
    base = load_transform(args.base or default_base_path(), "camera_T_base")
    marker = load_marker_config(args.marker or default_marker_path())
    model = load_wrist(args.config)
    _check_arguments(args, model)
    cfg = _loop_config(args, model)
    tracker = ArcTracker(calib, base, marker, TrackerConfig(length=model.length))
    link_cfg = _link_config(args.reply_timeout, args.fast)
    if args.virtual:
        plant = VirtualPlant(_virtual_wrist(args, model), cfg.stepper, cfg.spring)
        cam = VirtualCamera(
            calib, base, marker, args.camera_rate, occlusions=_occlusions(args.occlude)
        )
        clock: Clock = SimulatedClock() if args.fast else RealTimeClock()
        rng = np.random.default_rng(args.seed)
        if args.onboard:
            board = board_controller(model, cfg.gamma, cfg.limits.alpha_max)
            rig: VirtualRig = OnboardVirtualRig(
                plant, cam, rng, realtime=True, link_config=link_cfg, controller=board
            )
        else:
            rig = VirtualRig(plant, cam, rng, realtime=not args.fast, link_config=link_cfg)
        with rig:
            outcome = _execute(args, rig, clock, model, cfg, tracker, signals)
        return _report(args, outcome)
    link = (OnboardLink if args.onboard else SerialLink)(args.port, link_cfg)
    link.open()
    clock = RealTimeClock()
    camera = CameraThread(open_source(str(args.camera)), clock)
    try:
        outcome = _execute(args, HardwareRig(link, camera), clock, model, cfg, tracker, signals)
    finally:
        camera.close()
        link.close()
    return _report(args, outcome)
