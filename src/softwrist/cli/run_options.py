"""The command line of ``softwrist run``: its arguments, their checks, and the loop's settings.

Every check that needs no device runs before anything starts (:func:`check_arguments`), so bad
input is one line and exit status 2 with the motors never enabled.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from softwrist.cli.options import (
    SEED,
    Angle,
    Number,
    add_base_option,
    add_calib_option,
    add_marker_option,
    add_plant_set_option,
    add_renamed,
    add_wrist_option,
    check_output_file,
    plant_wrist,
)
from softwrist.cli.record import check_fresh_file
from softwrist.cli.twin import add_twin_options, twin_settings
from softwrist.control.angle_estimator import EstimatorConfig
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.mpc_settings import TS_RANGE
from softwrist.control.planar_adapter import DEFAULT_POSE, POSE_POLICIES
from softwrist.errors import ConfigError
from softwrist.hardware.loop import (
    LoopConfig,
)
from softwrist.hardware.safety import SafetyLimits
from softwrist.hardware.serial_link import LinkConfig
from softwrist.io.command_file import read_command_file
from softwrist.io.export import FORMATS, check_format
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.model.params import MAX_TENSION, WristParams
from softwrist.simulation.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from softwrist.simulation.plant import Plant
from softwrist.simulation.scenarios import MOTIONS

__all__ = [
    "add_rig_arguments",
    "add_run_arguments",
    "check_arguments",
    "check_live",
    "link_config",
    "live_source",
    "loop_config",
    "occlusions",
    "virtual_wrist",
]


#: The ``--target`` move's options and their defaults (``--live`` replaces the move).
MOVE_DEFAULTS = {"target": math.radians(35.0), "start": 0.5, "move_time": 1.3}

#: The options of the virtual rig only (and ``--plant twin``), refused with ``--port``.
VIRTUAL_ONLY = ("plant_set", "fast", "occlude")


def _design(name: str) -> str:
    """``--design NAME``; the deprecated name ``idmpc`` is ``paper`` (with one warning line)."""
    if name != "idmpc":
        return name
    print("softwrist run: warning: --design idmpc is deprecated and goes in the next release; "
          "use --design paper", file=sys.stderr)  # fmt: skip
    return "paper"


def add_rig_arguments(p: argparse.ArgumentParser) -> None:
    """Where the loop runs: the port or ``--virtual``, the camera, calibrations, the virtual rig."""
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--port",
        metavar="DEV",
        help="serial port of the board, e.g. /dev/ttyACM0 (no default: it or --virtual)",
    )
    where.add_argument(
        "--virtual", action="store_true", help="run against the emulator and the simulated wrist"
    )
    add_renamed(
        p,
        "--source",
        "--camera",
        dest="source",
        default="0",
        metavar="SRC",
        help="hardware: camera index, video file or image directory, as softwrist track's "
        "--source (recordings are replayed at their frame rate; default 0)",
    )
    add_calib_option(p, default_help="default: the packaged 640x480 example")
    add_base_option(p)
    add_marker_option(p)
    add_wrist_option(p, "the controller's model", ("--config",))
    add_plant_set_option(p, "virtual: a parameter of the simulated wrist differing from the model")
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
        help="virtual: hide the marker from T0 to T1 [s] (repeatable; default: never)",
    )
    p.add_argument(
        "--camera-rate",
        type=Number(float, 0.0, 240.0, low_open=True, unit="Hz"),
        default=30.0,
        metavar="HZ",
        help="virtual camera frame rate [Hz] (default 30)",
    )
    p.add_argument(
        "--seed",
        type=SEED,
        default=0,
        help="virtual: seed of the frame noise, 0..2^32-1 (default 0)",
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


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """What the loop does: the motion, the design, rates, limits, the log, ROS 2, ``--onboard``."""
    p.add_argument(
        "--onboard",
        action="store_true",
        help="the board runs the exported paper design at 1 kHz and drives the motors; the "
        "host tracks the marker and streams frames and the reference (protocol 3; not with "
        "--fast, --ros or --design; default: the host runs the design)",
    )
    p.add_argument(
        "--motion", choices=tuple(MOTIONS), default="ulnar", help="bending plane (default ulnar)"
    )
    p.add_argument(
        "--target",
        type=Angle(-math.pi / 2, math.pi / 2),
        default=MOVE_DEFAULTS["target"],
        metavar="ANGLE",
        help="final bending angle, e.g. 35deg or 0.61rad (bare: rad; default 35deg)",
    )
    p.add_argument(
        "--move-time",
        type=Number(float, 0.0, 600.0, low_open=True, unit="s"),
        default=MOVE_DEFAULTS["move_time"],
        metavar="S",
        help="quintic move duration [s] (default 1.3)",
    )
    p.add_argument(
        "--start",
        type=Number(float, 0.0, 600.0, unit="s"),
        default=MOVE_DEFAULTS["start"],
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
    add_renamed(
        p,
        "--design",
        "--controller",
        dest="design",
        type=_design,
        default=DEFAULT_CONTROLLER,
        metavar="NAME",
        help=f"controller design, as in simulate: {', '.join(CONTROLLERS)}, or "
        f"package.module:factory (default {DEFAULT_CONTROLLER}, as in every command; the "
        "name idmpc for paper is deprecated)",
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
        help="per-cycle log, a CSV file (default softwrist-run.csv), its metadata in LOG.json "
        "and the timing in LOG.timing.json beside it; an existing log is refused unless "
        "--overwrite",
    )
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing log (LOG.csv and its LOG.json)")  # fmt: skip
    p.add_argument("--format", choices=FORMATS, default="csv",
                   help="also write the log as LOG.mcap (ROS 2, Foxglove, PlotJuggler; needs "
                   "the logs extra) or LOG.mat (MATLAB) after the run (default csv: the log "
                   "only)")  # fmt: skip
    p.add_argument(
        "--ros",
        nargs="?",
        const="softwrist",
        default=None,
        metavar="NODE",
        help="publish on ROS 2 the tracked pose (NODE/tip_pose, tip_transform, bending) and each "
        "cycle's tensions, reference, error and loop_timing, and move to each "
        "std_msgs/Float64 [rad] received on NODE/alpha_ref (node name default softwrist; "
        "needs the ros extra; default: no ROS)",
    )
    p.add_argument(
        "--live",
        default=None,
        metavar="SOURCE",
        help="follow live commands, target poses or velocity commands in (ux, uy), with no "
        "preview (docs/live.md): 'ros' (NODE/live_pose and NODE/live_velocity, "
        "geometry_msgs/Vector3Stamped; implies --ros), 'serial:PORT' (an EMG front-end's $U "
        "frames, docs/protocol.md) or 'file:PATH' (a CSV of t,kind,ux,uy replayed against "
        "the loop's clock); ros and serial need real time (no --fast); the host's design only "
        "(no --onboard); default: the --target move",
    )


def occlusions(specs: list[str]) -> tuple[tuple[float, float], ...]:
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


def check_arguments(args: argparse.Namespace, model: WristParams) -> None:
    """Every check of the command line that needs no device: before anything starts."""
    check_output_file(args.log, "--log")
    if args.log.suffix.lower() in tuple(f".{f}" for f in FORMATS if f != "csv"):
        raise ConfigError(f"--log {args.log}: the log is a CSV file; name it "
                          f"{args.log.with_suffix('.csv')} (--format writes the "
                          f"{args.log.suffix} beside it)")  # fmt: skip
    check_fresh_file(args.log, "--log", args.overwrite)
    check_format(args.format)
    if not args.virtual:
        virtual = [f"--{n.replace('_', '-')}" for n in VIRTUAL_ONLY if getattr(args, n)]
        virtual += ["--plant twin"] * (args.plant == "twin")
        if virtual:
            verb = "needs" if len(virtual) == 1 else "need"
            raise ConfigError(f"{', '.join(virtual)} {verb} --virtual (the virtual rig's options)")
    plant_wrist(model, args.plant_set)
    if args.plant != "twin" and (args.twin_set or args.twin != "default"):
        raise ConfigError("--twin and --twin-set need --plant twin")
    twin_settings(args.twin, args.twin_set)
    occlusions(args.occlude)
    if args.design not in CONTROLLERS and ":" not in args.design:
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
    if args.live is not None:
        check_live(args)
    if args.port is not None and args.port.startswith("/") and not Path(args.port).exists():
        raise ConfigError(f"cannot open serial port {args.port}: no such device")


def live_source(text: str) -> tuple[str, str]:
    """``--live`` as (kind, where): ("ros", ""), ("serial", PORT) or ("file", PATH)."""
    kind, sep, where = text.partition(":")
    if (kind == "ros" and not sep) or (kind in ("serial", "file") and where):
        return kind, where
    raise ConfigError(f"--live {text!r}: expected ros, serial:PORT or file:PATH")


def check_live(args: argparse.Namespace) -> None:
    """``--live``: its spelling, its file (read and validated: :attr:`live_commands`), and
    the options it cannot go with."""
    kind, where = live_source(args.live)
    moved = [f"--{k.replace('_', '-')}" for k, v in MOVE_DEFAULTS.items() if getattr(args, k) != v]
    if moved:
        raise ConfigError(f"--live replaces the --target move: it takes no {', '.join(moved)}")
    if args.onboard:
        raise ConfigError("--live runs the host's design: it takes no --onboard")
    if kind != "file" and args.fast:
        raise ConfigError(f"--live {kind} takes commands in real time: it takes no --fast "
                          "(--live file:PATH replays in simulated time too)")  # fmt: skip
    if kind == "serial" and where.startswith("/") and not Path(where).exists():
        raise ConfigError(f"--live serial:{where}: no such device")
    if kind == "file":
        args.live_commands = read_command_file(where)
    if kind == "ros" and args.ros is None:
        args.ros = "softwrist"


def virtual_wrist(args: argparse.Namespace, model: WristParams) -> WristParams | Plant:
    """The virtual rig's wrist: the model with ``--plant-set``, as ``--plant`` simulates it
    (the parameters of the constant-curvature wrist, or the MuJoCo twin built from them)."""
    wrist = plant_wrist(model, args.plant_set)
    if args.plant != "twin":
        return wrist
    from softwrist.simulation.twin import WristTwin  # MuJoCo loads with the twin only

    return WristTwin(wrist, twin_settings(args.twin, args.twin_set))


def loop_config(args: argparse.Namespace, model: WristParams) -> LoopConfig:
    """The loop's rates, limits and actuators from the command line."""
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


def link_config(reply_timeout: float | None, fast: bool) -> LinkConfig:
    """Short attempts (a pty's round trip is 0.2-0.3 ms), retried within half the device
    watchdog: 0.25 s of the firmware's 0.5 s, or 2.5 s of the 5 s the virtual rig gives the
    board in simulated time (``--fast``: its loop time is not wall time, so a wall-clock
    hiccup of a shared machine costs retries, never the run)."""
    timeout = reply_timeout if reply_timeout is not None else (0.05 if fast else 0.005)
    budget = 2.5 if fast else 0.25
    return LinkConfig(reply_timeout_s=timeout, retries=50, retry_budget_s=max(budget, timeout))
