"""``softwrist simulate``: one closed-loop run of the ID-MPC on the wrist model."""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from softwrist.cli.options import (
    AZIMUTH,
    SEED,
    Number,
    add_plant_set_option,
    add_wrist_option,
    check_output_dir,
    deprecated_option,
    plant_wrist,
)
from softwrist.cli.progress import Progress
from softwrist.cli.record import check_fresh_dir, invocation, options, settings_hash
from softwrist.cli.twin import add_twin_options, twin_settings
from softwrist.control.gravity_control import MODES as GRAVITY_MODES
from softwrist.control.gravity_control import GravityReport
from softwrist.control.rate_damping import RateDampingSettings
from softwrist.control.reference import REFERENCE_KINDS, Reference
from softwrist.errors import ConfigError
from softwrist.io.config import load_sensors, load_wrist
from softwrist.io.controller_config import MAX_MOVE_TIME, load_controller
from softwrist.io.export import FORMATS, write_run
from softwrist.io.logs import (
    jsonable,
    read_sidecar,
    read_trajectory,
    write_metrics,
    write_trajectory,
)
from softwrist.io.sensor_log import SENSOR_FILES, write_sensors
from softwrist.model.forearm import FOREARM_MOTIONS, forearm_motion
from softwrist.model.params import MAX_HELD_MASS, with_held_object
from softwrist.simulation.controllers import CONTROLLERS, DEFAULT_CONTROLLER
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.rig import FEEDBACKS
from softwrist.simulation.scenarios import MOTIONS, PAPER_DURATION
from softwrist.simulation.study import (
    Case,
    ControllerFactory,
    case_rig,
    check_gyro_case,
    circle_direction_rmse,
    run_case,
    with_payload,
)
from softwrist.viz.plots import FIGURES

__all__ = ["metrics_table", "register", "run"]

#: Longest simulated run [s] (the paper's runs are 10 s).
MAX_DURATION = 600.0


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``simulate`` subcommand."""
    p = sub.add_parser(
        "simulate",
        help="simulate a controller design on the wrist for one of the paper's motions",
        description=(
            "One closed-loop run of a controller design on a simulated wrist. --preset paper: "
            "the paper's ID-MPC on the 2-DOF model as the paper's Simulink study ran it "
            "(error-controlled integration, ideal tension source, exact measurement); --preset "
            "rig: any design on steppers pulling series-elastic tendons and a 30 Hz camera with "
            "latency, noise and dropped frames; --preset ideal: the rig loop with ideal parts. "
            "The plant is the constant-curvature wrist (--plant cc) or the MuJoCo twin (--plant "
            "twin), and may differ from the controller's model (--plant-set). Writes "
            "DIR/trajectory.csv (1 kHz grid, SI units) with its JSON sidecar, DIR/metrics.json "
            "and the response, error and tension figures, and prints the metrics; a diverged "
            "run is stopped and exits 1."
        ),
    )
    p.add_argument(
        "--motion",
        choices=list(MOTIONS),
        default="ulnar",
        help="straight to 35 deg in the plane gamma = 0 deg (ulnar), 90 deg (flexion), 180 deg "
        "(radial) or 270 deg (extension) (default ulnar)",
    )
    add_wrist_option(p, "the controller's model, and the plant before --plant-set", ("--config",))
    p.add_argument(
        "--controller",
        metavar="CTRL.toml",
        help="the paper design's MPC settings (Ts, horizons, weights, scales, bounds, ECRs, "
        "estimator, preview, reference) as TOML; default: the settings that reproduce the "
        "paper (src/softwrist/presets/controller-paper.toml)",
    )
    p.add_argument(
        "--disturbance",
        action="store_true",
        help="a 2 N tip force pulse for 10 ms at t = 2 s (default: none)",
    )
    p.add_argument(
        "--payload",
        action="store_true",
        help="add the 0.4 kg hand at the tip, to the plant and the model (default: none)",
    )
    p.add_argument(
        "--forearm",
        metavar="MOTION",
        help="move the wrist's base with the forearm, gravity on in the world (--preset rig "
        f"or ideal; either --plant): {', '.join(FOREARM_MOTIONS)} (default: a fixed base, "
        "gravity as the wrist file says)",
    )
    p.add_argument(
        "--gravity-ff",
        action="store_true",
        help="the robust design adds gravity's torque from the socket IMU's gravity and the "
        "held mass, and clamps references to the holdable set (docs/gravity-control.md; "
        "default: off)",
    )
    p.add_argument(
        "--mode",
        choices=list(GRAVITY_MODES),
        help="what the reference holds under gravity: relative (the wrist's bend against the "
        "forearm) or hand-level (the hand's tilt in the world; the reference bend fixes it at "
        "the forearm's starting orientation); either clamps to the holdable set (default: the "
        "reference as it is)",
    )
    p.add_argument(
        "--payload-mass",
        type=Number(float, 0.0, MAX_HELD_MASS, unit="kg"),
        metavar="KG",
        help="an object of KG [kg] held in the hand (implies --payload; a point mass at the "
        "hand's centre of mass, in the plant only: the controller's model has the hand "
        "alone; default: none)",
    )
    p.add_argument(
        "--duration",
        type=Number(float, 0.0, MAX_DURATION, low_open=True, unit="s"),
        default=PAPER_DURATION,
        metavar="S",
        help=f"run length [s], up to {MAX_DURATION:g} (default {PAPER_DURATION:g}, the paper's)",
    )
    p.add_argument(
        "--reference",
        choices=[k for k in REFERENCE_KINDS if k != "table"],
        help="reference shape (default from the controller file: quintic)",
    )
    p.add_argument(
        "--move-time",
        type=Number(float, 0.0, MAX_MOVE_TIME, low_open=True, unit="s"),
        metavar="S",
        help="reference move time Tr [s] (default: the controller file's, 1.3 s for the paper)",
    )
    p.add_argument(
        "--reference-csv",
        metavar="FILE",
        help="user reference: CSV of t [s], alpha [rad] (default: the --reference shape)",
    )
    p.add_argument(
        "--preset",
        choices=["paper", "rig", "ideal"],
        default="paper",
        help="paper: ideal tension source, exact continuous measurement (the paper's "
        "simulation); rig: steppers on series-elastic tendons, camera 30 Hz with 33 ms "
        "latency, 1 mrad noise and dropped frames; ideal: the rig loop, ideal parts",
    )
    p.add_argument(
        "--design",
        choices=list(CONTROLLERS),
        metavar="NAME",
        help=f"controller design: {', '.join(CONTROLLERS)} (default {DEFAULT_CONTROLLER}, as "
        "in every command; "
        "--preset paper without --circle is the paper's own study and runs its design, paper)",
    )
    add_plant_set_option(p, "change the simulated wrist only, not the controller's model")
    p.add_argument(
        "--gamma",
        type=AZIMUTH,
        metavar="ANGLE",
        help="bending direction overriding the motion's, e.g. 45deg for a diagonal (bare: rad; "
        "default: the motion's)",
    )
    p.add_argument(
        "--plant",
        choices=["cc", "twin"],
        default="cc",
        help="the simulated physics: cc (the constant-curvature Lagrangian wrist) or twin "
        "(the MuJoCo chain of discs, an independent physics; --twin, --twin-set)",
    )
    add_twin_options(p)
    gamma_deg = p.add_argument(
        "--gamma-deg",
        type=Number(float, -360.0, 360.0, unit="deg"),
        metavar="DEG",
        help="deprecated: use --gamma DEGdeg (angle [deg]; default: none)",
    )
    deprecated_option(gamma_deg, "--gamma DEGdeg")
    p.add_argument(
        "--circle",
        action="store_true",
        help="circumduction: 30 deg of bending circling at 0.5 Hz (rig/ideal presets; "
        "default: the straight move)",
    )
    p.add_argument(
        "--seed",
        type=SEED,
        default=0,
        help="seed of the camera noise and dropouts, 0..2^32-1 (default 0)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="output folder (default: one per run, named from every setting that changes it: "
        "out/simulate-MOTION-PRESET-DESIGN[-twin[-TWIN]][-NAME=VALUE of --twin-set...][-hand]"
        "[-circle][-push][-gammaGdeg][-seedN][-backend-c][-NAME=VALUE of --plant-set...]"
        "[-HASH of --config, --controller, --duration and the reference]); a folder holding "
        "files is refused unless --overwrite",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="write into an output folder that holds an earlier run's files (the files "
        "simulate writes are removed from it first, so none is left from the earlier run; "
        "other files are kept)",
    )
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--gyro-damping",
        type=Number(float, 0.0, 1.0, low_open=True),
        nargs="?",
        const=0.1,
        default=None,
        metavar="ZETA",
        help="damp the hand's S-bend mode (16-22 Hz, above the camera's Nyquist rate) from the "
        "hand gyro at 1 kHz: the robust design feeds the band-passed gyro rate back as tendon "
        "tension for a target damping ratio ZETA of the mode (bare flag: 0.1; needs --payload, "
        "--preset rig or ideal; the gyros are the [sensors] table's, with its error model; "
        "default: off; docs/damping.md)",
    )
    p.add_argument(
        "--feedback",
        choices=list(FEEDBACKS),
        default="camera",
        help="what the design is fed: camera (the rig's camera, default) or imu (the "
        "proprioceptive estimate of the two IMUs and the motor step counts, no camera; the "
        "camera is still logged as ground truth; needs --preset rig and --payload; the IMUs "
        "are the [sensors] table's; docs/imu-feedback.md)",
    )
    p.add_argument(
        "--sensors",
        action="store_true",
        help="also write DIR/sensors.csv: the onboard IMU streams (gyro rad/s, accelerometer "
        "m/s^2, measured and true, at each IMU's jittered instants) of the [sensors] table of "
        "--wrist (default: an ICM-42688-P on the hand and one on the socket, 1 kHz), and "
        "DIR/load_cells.csv where it fits load cells (docs/sensors.md)",
    )
    p.add_argument(
        "--backend",
        choices=("python", "c"),
        default="python",
        help="python: the controller in Python; c: the exported C library of the design "
        "(softwrist export), compiled on the fly and cached, software in the loop (the "
        "paper's and the robust design; rig and ideal presets)",
    )
    p.add_argument("--format", choices=FORMATS, default="csv", help="also write the run as "
                   "DIR/trajectory.mcap (ROS 2; needs the logs extra) or .mat (MATLAB) "
                   "(default csv: trajectory.csv only)")  # fmt: skip
    p.set_defaults(func=run)


def _csv_reference(path: str) -> Reference:
    data = read_trajectory(path)
    cols = list(data)
    if len(cols) < 2:
        raise ConfigError(f"{path}: a reference CSV needs two columns, t [s] and alpha [rad]")
    t, alpha = data[cols[0]], data[cols[1]]
    if not (np.all(np.isfinite(alpha)) and np.all(np.abs(alpha) <= math.pi / 2)):
        raise ConfigError(f"{path}: the reference alpha must be finite, within [-pi/2, pi/2] rad")
    try:
        return Reference.from_samples(t, alpha)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def build_case(args: argparse.Namespace) -> Case:
    """The case described by the command-line options."""
    hand = args.payload or args.payload_mass is not None
    model = with_payload(load_wrist(args.wrist), hand)
    settings = load_controller(args.controller)
    wrist = plant_wrist(model, args.plant_set, settings.plant)
    if args.payload_mass is not None:
        wrist = with_held_object(wrist, args.payload_mass)
    if args.forearm is not None:
        forearm_motion(args.forearm)  # an unknown name fails here, before any work
        if args.preset == "paper":
            raise ConfigError(
                "--forearm runs in the rig loop: add --preset rig (steppers, camera) or "
                "--preset ideal (ideal source, exact measurement)"
            )
        if wrist.gravity_on:
            raise ConfigError(
                "--forearm brings its own gravity: the wrist file's gravity_on must be false"
            )
    if (args.gravity_ff or args.mode is not None) and (
        args.preset == "paper" or not resolved_design(args).startswith("robust")
        or args.backend != "python"
    ):  # fmt: skip
        raise ConfigError(
            "--gravity-ff and --mode run the Python robust design in the rig loop: use "
            "--preset rig or ideal with the default design (or --design robust)"
        )
    if wrist.variant != "consistent":
        raise ConfigError(
            "the paper-printed variant is not a valid plant; use it as a controller model"
        )
    ref = settings.reference
    if args.reference_csv and (args.reference or args.move_time is not None):
        raise ConfigError("--reference-csv is the whole reference: it takes no --reference "
                          "or --move-time")  # fmt: skip
    if args.reference_csv:
        reference = _csv_reference(args.reference_csv)
    else:
        reference = Reference(
            kind=args.reference or ref.kind,  # type: ignore[arg-type]
            target=ref.target,
            duration=args.move_time if args.move_time is not None else ref.move_time,
        )
    gamma = args.gamma
    if args.gamma_deg is not None:
        if gamma is not None:
            raise ConfigError(
                "--gamma and --gamma-deg (deprecated) give the same angle: use --gamma"
            )
        gamma = math.radians(args.gamma_deg)
    if args.circle and args.preset == "paper" and args.design in (None, "paper"):
        raise ConfigError("--circle needs --preset rig or ideal (the paper's ID-MPC is planar)")
    if args.plant != "twin" and (args.twin_set or args.twin != "default"):
        raise ConfigError("--twin and --twin-set need --plant twin")
    if args.plant == "twin" and args.preset == "paper":
        raise ConfigError(
            "--plant twin runs in the rig loop: add --preset rig (steppers, camera) or "
            "--preset ideal (ideal source, exact measurement)"
        )
    twin = twin_settings(args.twin, args.twin_set) if args.plant == "twin" else None
    onboard = args.gyro_damping is not None or args.feedback == "imu"
    return Case(
        "circle" if args.circle else args.motion, args.motion, wrist, model, settings.controller,
        reference, args.duration,
        args.disturbance, args.preset, args.design, gamma, args.circle, args.seed, twin,
        forearm=args.forearm, gyro_damping=gyro_damping(args),
        imus=load_sensors(args.wrist) if onboard else None,
        gravity_ff=args.gravity_ff, gravity_mode=args.mode, feedback=args.feedback,
    )  # fmt: skip


def gyro_damping(args: argparse.Namespace) -> RateDampingSettings | None:
    """The gyro damping of ``--gyro-damping`` (None: off)."""
    if args.gyro_damping is None:
        return None
    return RateDampingSettings(zeta=args.gyro_damping)


def metrics_table(rows: list[tuple[str, Metrics]]) -> str:
    """A fixed-width table of the main metrics, one row per run."""

    def f(x: float | None, fmt: str) -> str:
        """``x`` in ``fmt``; "-" for a value the run has not (None, or nan: the exported C
        controller's QP solve time is not measured)."""
        return "-".rjust(int(fmt.split(".")[0])) if x is None or math.isnan(x) else format(x, fmt)

    lines = [
        f"{'run':34s} {'RMSE [rad]':>11s} {'settle [s]':>10s} {'final err [rad]':>15s} "
        f"{'peak err':>9s} {'recover [s]':>11s} {'F max [N]':>9s} {'QP med [us]':>11s}"
    ]
    for name, m in rows:
        lines.append(
            f"{name:34s} {m.rmse_rad:11.3e} {f(m.settling_time_s, '10.3f')} "
            f"{m.steady_state_error_rad:15.2e} {m.peak_error_rad:9.2e} "
            f"{f(m.recovery_time_s, '11.3f')} {m.peak_tension_N:9.2f} "
            f"{f(m.solve_time_median_us, '11.1f')}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run the simulation and write its files; 0, or 1 when the run diverged."""
    case = build_case(args)
    out = Path(args.out) if args.out else default_out(args, case)
    check_output_dir(out, "--out")
    check_fresh_dir(out, "--out", args.overwrite)
    make = backend(args, case)  # its conflicts and its compiler fail before --out is made
    check_gyro_case(case, make is not None)
    sensors = load_sensors(args.wrist) if args.sensors else None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    for name in OUTPUTS:  # --overwrite: no earlier run's file is left beside this run's
        (out / name).unlink(missing_ok=True)
    reports: list[GravityReport] = []
    with Progress(case.duration, f"simulate {out.name}", unit="s") as bar:
        result, metrics = run_case(case, progress=bar.update_to, make=make,
                                   on_gravity=reports.append)  # fmt: skip
    log = out / "trajectory.csv"
    write_trajectory(result, log, {"command": invocation(args), "settings": settings(args, case)})
    if args.format != "csv":
        write_run(result, out / f"trajectory.{args.format}", length=case.plant.length,
                  sidecar=read_sidecar(log))  # fmt: skip
    extra: dict[str, object] = {
        "motion": args.motion,
        "preset": args.preset,
        "design": resolved_design(args),
        "plant_set": args.plant_set,
        "plant": args.plant,
    }
    if case.twin is not None:
        extra["twin"] = dataclasses.asdict(case.twin)
    if case.gyro_damping is not None:
        extra["gyro_damping"] = dataclasses.asdict(case.gyro_damping)
    extra["feedback"] = case.feedback
    circle = circle_direction_rmse(result, case)
    if circle is not None:
        extra["tip_direction_rmse_deg"] = circle
    write_metrics(metrics, out / "metrics.json", extra)
    written = write_sensors(result, case.plant, sensors, out) if sensors is not None else []
    if not args.no_plots:
        from softwrist.viz.plots import save_figures

        save_figures(result, out, title=f"{run_label(case)}: {resolved_design(args)} design")
    print(metrics_table([(case.name, metrics)]))
    if circle is not None:
        print(f"tip direction RMSE after spin-up: {circle:.3f} deg")
    for rep in reports:
        print(
            f"reference clamped to the holdable set for {rep.clamped_time:.2f} s "
            f"(at most {math.degrees(rep.max_shortfall):.1f} deg short)"
            if rep.clamped_time > 0
            else "reference within the holdable set throughout"
        )
    print(
        f"wrote {out}/trajectory.csv, metrics.json"
        + ("" if args.no_plots else "".join(f", {name}" for name, _ in FIGURES))
        + "".join(f", {p.name}" for p in written)
    )
    if result.diverged:
        print(
            f"softwrist simulate: the run diverged at t = {result.diverged_at:.3f} s "
            f"({result.divergence}) and was stopped",
            file=sys.stderr,
        )
        return 1
    return 0


#: The files simulate writes into its folder.
OUTPUTS = (
    "trajectory.csv", "trajectory.json", *(f"trajectory.{f}" for f in FORMATS if f != "csv"),
    "metrics.json", *(name for name, _ in FIGURES), *SENSOR_FILES,
)  # fmt: skip


def settings(args: argparse.Namespace, case: Case) -> dict[str, object]:
    """The run's resolved settings for its sidecar: the options as parsed, the design, and the
    case (plant and model wrists, controller, reference, twin, seed) with the rig it ran on."""
    return {"options": options(args), "design": resolved_design(args),
            "case": dataclasses.replace(case, rig=case_rig(case))}  # fmt: skip


def run_label(case: Case) -> str:
    """What a figure's title calls the run: the motion, or the circle, and its azimuth."""
    label = "circle" if case.circle else case.motion
    return label if case.gamma is None else f"{label} at gamma {math.degrees(case.gamma):g} deg"


#: Options of simulate that change the run and have no readable part in the default folder
#: name (a hash of the resolved case stands for them, :func:`default_out`).
_HASHED = ("wrist", "controller", "reference", "move_time", "reference_csv")
_NAME_MAX = 100  #: longest default folder name before its tail becomes a hash [characters]


def default_out(args: argparse.Namespace, case: Case) -> Path:
    """One folder per run, named from every setting that changes it: the motion, preset and
    design, the twin and its changes, the hand, the circle, the IMU feedback and the
    disturbance, the azimuth,
    the seed, the backend and every plant change (``--plant-set``, in order); the other
    settings (the wrist and controller files, the duration, the reference) by a short hash
    of the resolved case. A name longer than 100 characters keeps the motion, preset and
    design and ends with the hash."""
    head = [args.motion, args.preset, resolved_design(args)]
    parts: list[str] = []
    if args.plant == "twin":
        parts += ["twin" if args.twin == "default" else f"twin-{args.twin}", *args.twin_set]
    parts += ["hand"] * bool(args.payload and args.payload_mass is None)
    if args.payload_mass is not None:
        parts.append(f"held{args.payload_mass:g}kg")
    if args.forearm is not None:
        parts.append(f"forearm-{args.forearm}")
    parts += ["gravity-ff"] * bool(args.gravity_ff)
    parts += [f"mode-{args.mode}"] * (args.mode is not None)
    parts += ["circle"] * bool(args.circle)
    parts += ["imu"] * (args.feedback == "imu")
    parts += ["push"] * bool(args.disturbance)
    if case.gamma is not None:
        parts.append(f"gamma{math.degrees(case.gamma):.6g}deg")
    parts += [f"seed{args.seed}"] * (args.seed != 0 and args.preset == "rig")
    parts += [f"backend-{args.backend}"] * (args.backend != "python")
    parts += args.plant_set
    resolved = jsonable(dataclasses.replace(case, name=""))
    if case.forearm is None:  # a fixed base hashes as it did before Case had a forearm
        del resolved["forearm"]
    for key in ("gravity_ff", "gravity_mode"):  # and without them as before they existed
        if not resolved[key]:
            del resolved[key]
    if resolved["feedback"] == "camera":
        del resolved["feedback"]
    digest = settings_hash(resolved)
    hashed = args.duration != PAPER_DURATION or any(getattr(args, k) is not None for k in _HASHED)
    name = "-".join(head + parts + [digest] * hashed).replace(" ", "")
    if len(name) > _NAME_MAX:
        name = "-".join([*head, digest])
    return Path("out") / (
        "simulate-" + "".join(c if c.isalnum() or c in "-_.=" else "_" for c in name)
    )


def backend(args: argparse.Namespace, case: Case) -> ControllerFactory | None:
    """The controller factory of ``--backend c`` (None: the Python registry's design)."""
    if args.backend == "python":
        return None
    if case.preset == "paper" or case.circle:
        raise ConfigError(
            "--backend c runs in the rig loop: use --preset rig or ideal, no --circle"
        )
    from softwrist.export.registry import c_factory

    return c_factory(resolved_design(args))


def resolved_design(args: argparse.Namespace) -> str:
    """The design that runs: ``--design``, or the default of the preset (the paper's ID-MPC
    for ``--preset paper`` without ``--circle``, the default design otherwise)."""
    if args.design is not None:
        return str(args.design)
    return "paper" if args.preset == "paper" and not args.circle else DEFAULT_CONTROLLER
