"""``softwrist run``: the real-time loop on the rig, or on the virtual rig.

Hardware: ``softwrist run --port /dev/ttyACM0 --source 0 --calib CAM.yaml --base BASE.yaml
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
signal after Ctrl-C (130), SIGTERM (143) or SIGHUP (129); a signal once the loop has ended lets
the report finish (the log and its sidecar complete) and then gives the same status.

The controller is the robust design by default (``--design robust``); ``--design paper`` runs
the paper's ID-MPC, both from the one registry of designs (``softwrist simulate`` takes the same
names). ``--plant-set NAME=VALUE`` makes the virtual
wrist differ from the controller's model; ``--plant twin`` makes it the MuJoCo twin (a chain of
discs, an independent physics; ``--twin PRESET``, ``--twin-set NAME=VALUE``) instead of the
constant-curvature wrist.

``--live SOURCE`` replaces the ``--target`` move by live commands, target poses or velocity
commands in (ux, uy) with no preview (docs/live.md): ``ros`` (the bridge's ``live_pose`` and
``live_velocity`` topics), ``serial:PORT`` (an EMG front-end's ``$U`` frames) or
``file:PATH`` (a recorded CSV of ``t,kind,ux,uy`` replayed against the loop's clock); a
target pose is followed by the online shaper, its bounds from the wrist, the motors and the
tendons (docs/shaper.md), a velocity command integrated.

``--onboard`` runs the controller on the board (protocol version 3, ``firmware/arm``): the
exported paper design at 1 kHz on the board's clock, the host only tracking the marker and
sending the frames and the reference (docs/protocol.md); with ``--virtual`` the
emulated board runs the exported library (real time only, the board keeps its own clock).
"""

# The docstring is the command's --help. In the code: the command line and its checks are
# .run_options, the report and the exit status .run_report, the controller .run_controllers.

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from softwrist.cli.progress import Progress
from softwrist.cli.record import invocation
from softwrist.cli.run_controllers import make_controller
from softwrist.cli.run_options import (
    add_rig_arguments,
    add_run_arguments,
    check_arguments,
    link_config,
    live_source,
    loop_config,
    occlusions,
    virtual_wrist,
)
from softwrist.cli.run_report import log_meta, report
from softwrist.control.live_command import shaped_commands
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
from softwrist.hardware.host_commander import HostCommander
from softwrist.hardware.live import CameraThread, HardwareRig
from softwrist.hardware.live_sources import (
    CommandSource,
    FileReplay,
    LiveDrive,
    SerialCommands,
)
from softwrist.hardware.loop import (
    POSE_MARGIN,
    Clock,
    Commander,
    LoopConfig,
    RealTimeClock,
    RigLoop,
    RunOutcome,
    SimulatedClock,
)
from softwrist.hardware.onboard import OnboardCommander, OnboardLink
from softwrist.hardware.onboard_virtual import OnboardVirtualRig
from softwrist.hardware.ros_bridge import RosBridge
from softwrist.hardware.safety import StopSignal, StopSignals, stop_signals
from softwrist.hardware.serial_link import SerialLink
from softwrist.hardware.tracking import ArcTracker, TrackerConfig
from softwrist.hardware.video import open_source
from softwrist.hardware.virtual import VirtualCamera, VirtualPlant, VirtualRig
from softwrist.io.config import load_wrist
from softwrist.io.rig_log import RigLogWriter
from softwrist.model.params import WristParams

__all__ = ["CameraThread", "HardwareRig", "make_controller", "register", "run"]


def register(subparsers: Any) -> None:
    """Add the ``run`` subcommand."""
    p = subparsers.add_parser(
        "run",
        help="run the real-time control loop on the rig or the virtual rig",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_rig_arguments(p)
    add_run_arguments(p)
    p.set_defaults(func=run)


def _execute(
    args: argparse.Namespace,
    rig: Any,
    clock: Clock,
    model: WristParams,
    cfg: LoopConfig,
    tracker: ArcTracker,
    signals: StopSignals,
) -> RunOutcome:
    """The one rig loop, its commander the host's controller or (``--onboard``) the board's."""
    ref = Reference(start=0.0, target=args.target, t0=args.start, duration=args.move_time)
    commander: Commander
    if args.onboard:
        commander, design = OnboardCommander(rig.link), "paper (on-board)"
    else:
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
        commander, design = HostCommander(ctrl, cfg.rate_hz), args.design
    bridge = RosBridge(model.length, args.ros) if args.ros else None
    drive = _live_drive(args, cfg, model)
    log = RigLogWriter(args.log, model.tendons.labels, log_meta(args, model, cfg, design),
                       command=invocation(args))  # fmt: skip
    try:
        loop = RigLoop(rig, tracker, commander, model, ref, cfg, clock, log)
        if bridge is not None:
            bridge.attach(loop)
        if drive is not None:
            drive.attach(loop)  # after the bridge: its hook runs first
        with Progress(cfg.duration_s, "run", unit="s") as bar:
            loop.progress = bar.update_to
            outcome = loop.run()  # every failure and signal in it ends in its safe stop
        signals.defer()  # the motors are off: let the clean-up and the report finish
        return outcome
    finally:
        log.close()
        if drive is not None:
            drive.close()
        if bridge is not None:
            bridge.close()


def _live_drive(args: argparse.Namespace, cfg: LoopConfig, model: WristParams) -> LiveDrive | None:
    """The live path of ``--live`` and its source (the ROS bridge feeds it itself): a target
    pose is followed by the shaper, its bounds from the run's wrist (its hand), motors and
    tendons, its bending limit the loop's less its margin."""
    if args.live is None:
        return None
    kind, where = live_source(args.live)
    bend_max = cfg.limits.alpha_max - POSE_MARGIN
    if bend_max <= 0.0:
        raise ConfigError(f"--alpha-max {cfg.limits.alpha_max:g} rad leaves a live path no room "
                          f"inside the loop's {POSE_MARGIN:g} rad pose margin")  # fmt: skip
    path = shaped_commands(model, cfg.stepper, cfg.spring, bend_max)
    sources: list[CommandSource] = []
    if kind == "file":
        sources.append(FileReplay(args.live_commands))
    elif kind == "serial":
        sources.append(SerialCommands(where))
    return LiveDrive(path, sources)


def run(args: argparse.Namespace) -> int:
    """Run the loop (module docstring); returns the exit status.

    SIGTERM and SIGHUP are handled as Ctrl-C from here on; an interrupt before the motors are
    enabled ends the program with one line and 128 + the signal.
    """
    try:
        with stop_signals() as signals:
            status = _run(args, signals)
            # a signal after the report decided the status, before the handlers are restored
            return 128 + signals.pending if signals.pending and status < 128 else status
    except (KeyboardInterrupt, StopSignal) as exc:
        name = "Ctrl-C" if isinstance(exc, KeyboardInterrupt) else str(exc)[13:-1]
        print(f"softwrist run: interrupted ({name}) while starting; the motors were not "
              "enabled", file=sys.stderr)  # fmt: skip
        return 128 + (exc.signum if isinstance(exc, StopSignal) else 2)


def _run(args: argparse.Namespace, signals: StopSignals) -> int:
    calib = load_calibration(args.calib or default_camera_path())
    base = load_transform(args.base or default_base_path(), "camera_T_base")
    marker = load_marker_config(args.marker or default_marker_path())
    model = load_wrist(args.wrist)
    check_arguments(args, model)
    cfg = loop_config(args, model)
    tracker = ArcTracker(calib, base, marker, TrackerConfig(length=model.length))
    link_cfg = link_config(args.reply_timeout, args.fast)
    if args.virtual:
        plant = VirtualPlant(virtual_wrist(args, model), cfg.stepper, cfg.spring)
        cam = VirtualCamera(
            calib, base, marker, args.camera_rate, occlusions=occlusions(args.occlude)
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
        return report(args, outcome, signals)
    link = (OnboardLink if args.onboard else SerialLink)(args.port, link_cfg)
    link.open()
    clock = RealTimeClock()
    camera = CameraThread(open_source(str(args.source)), clock)
    try:
        outcome = _execute(args, HardwareRig(link, camera), clock, model, cfg, tracker, signals)
    finally:
        camera.close()
        link.close()
    return report(args, outcome, signals)
