"""``softwrist reproduce``: the paper's simulation study, with a report beside its figures."""

from __future__ import annotations

import argparse
import os
import re
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from softwrist.cli.options import Number, add_wrist_option, check_output_dir
from softwrist.cli.progress import Progress
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.io.logs import write_metrics, write_trajectory
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.mjcf import twin_paper_rig
from softwrist.simulation.study import (
    PAPER_FIGURES,
    PAPER_HARDWARE,
    Case,
    paper_rig_cases,
    paper_study_cases,
    run_case,
)

__all__ = ["register", "report_markdown", "run"]

#: Most worker processes (the study has six runs; more workers only cost memory).
MAX_JOBS = 64


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``reproduce`` subcommand."""
    p = sub.add_parser(
        "reproduce",
        help="run the paper's simulation study and write a report",
        description=(
            "Runs the paper's simulation study: the four motions (straight to 35 deg), the 2 N "
            "disturbance test, and the paper-printed model as the controller's model against "
            "the consistent plant. Prints and writes DIR/report.md with the paper's figures "
            "(RMSE 2.1e-3 rad, settling 1.2 s, final error 0.4e-5 rad) beside this run's, and "
            "each run's trajectory.csv, metrics.json and plots in DIR/<run>/."
        ),
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        default="out/reproduce",
        help="output folder of the report and the runs",
    )
    add_wrist_option(p, "the plant and the controller's model; consistent", ("--config",))
    p.add_argument(
        "--controller",
        metavar="CTRL.toml",
        help="the paper design's MPC settings as TOML (default: the paper's, "
        "src/softwrist/presets/controller-paper.toml)",
    )
    p.add_argument(
        "--jobs",
        type=Number(int, 1, MAX_JOBS),
        default=min(2, os.cpu_count() or 1),
        metavar="N",
        help=f"parallel worker processes, 1..{MAX_JOBS} (default: 2, or 1 on one core)",
    )
    p.add_argument(
        "--no-plots", action="store_true", help="skip the PNG figures (default: written)"
    )
    p.add_argument(
        "--no-hardware",
        action="store_true",
        help="skip the paper's hardware experiment on the virtual rig (the paper's ID-MPC, "
        "steppers, 30 Hz camera, the hand, the MuJoCo twin with the paper-rig imperfections)",
    )
    p.set_defaults(func=run)


def _slug(name: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", name.lower()).strip("-")


def _work(item: tuple[int, Case, Path, bool]) -> tuple[int, Metrics, float]:
    """Run one case and write its files (in a worker process)."""
    t0 = time.perf_counter()
    i, case, folder, plots = item
    result, metrics = run_case(case)
    folder.mkdir(exist_ok=True)
    write_trajectory(result, folder / "trajectory.csv")
    write_metrics(metrics, folder / "metrics.json", {"run": case.name})
    if plots:
        from softwrist.viz.plots import save_figures

        save_figures(result, folder, title=case.name)
    return i, metrics, time.perf_counter() - t0


def _fmt(x: float | None, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def report_markdown(
    rows: list[tuple[Case, Metrics, str]],
    wall_s: float,
    hardware: list[tuple[Case, Metrics, str]] | None = None,
) -> str:
    """The study's report: the paper's figures beside this run's, one row per run, and the
    hardware table (:func:`hardware_markdown`) if ``hardware`` rows are given."""
    paper = PAPER_FIGURES
    lines = [
        "# softwrist: the paper's simulation study reproduced",
        "",
        "Plant: the consistent 2-DOF model (docs/model.md), integrated with error control; "
        "controller: the paper's ID-MPC (Ts 0.1 s, p 10, m 5, MATLAB-default weights, "
        "reference preview, feedback linearisation inside the integrator); reference: "
        "quintic 0 -> 35 deg.",
        "",
        "| run | RMSE [rad] | settling [s] | final error [rad] | recovery [s] "
        "| peak tension [N] | plots |",
        "|---|---|---|---|---|---|---|",
        f"| **paper (Simulink)** | {paper['rmse_rad']:.1e} | {paper['settling_time_s']:.1f} | "
        f"{paper['steady_state_error_rad']:.1e} | - | - | |",
    ]
    for case, m, folder in rows:
        lines.append(
            f"| {case.name} | {m.rmse_rad:.2e} | {_fmt(m.settling_time_s, '.3f')} | "
            f"{m.steady_state_error_rad:.1e} | {_fmt(m.recovery_time_s, '.2f')} | "
            f"{m.peak_tension_N:.1f} | [response]({folder}/response.png), "
            f"[error]({folder}/error.png), [tensions]({folder}/tensions.png) |"
        )
    lines += [
        "",
        "The four motions (ulnar, flexion, radial, extension) give the same figures to every "
        "printed digit, and that is the model's symmetry, not a copy: the default wrist's four "
        "tendons sit at 45, 135, 225 and 315 degrees, so each motion's plane sees the same two "
        "pulling tendons at the same 45 degrees and the same inertia (no gravity); a wrist with "
        "another layout (`--wrist paper-3-tendon`) gives four different rows. Plots are in "
        "degrees; the table's errors in radians, as the paper gives them.",
        "",
        "The disturbance test carries the 0.4 kg hand: on the bare wrist (M = 1.3e-5 kg m^2) the "
        "2 N, 10 ms tip pulse is a velocity kick of about 100 rad/s that saturates the 30 N "
        "tendons (run `softwrist simulate --disturbance` to see it).",
    ]
    if hardware:
        lines += ["", *hardware_markdown(hardware)]
    lines += ["", f"Wall time: {wall_s:.1f} s."]
    return "\n".join(lines) + "\n"


def hardware_markdown(rows: list[tuple[Case, Metrics, str]]) -> list[str]:
    """The hardware table: the paper's rig beside its experiment on the virtual rig."""
    hw = PAPER_HARDWARE
    tw = twin_paper_rig()
    pose = rows[0][0].pose if rows else "reference"
    lines = [
        "## The paper's hardware experiment on the virtual rig",
        "",
        "The paper's ID-MPC with the hand on steppers, series-elastic tendons and a 30 Hz camera "
        f"with 33 ms latency; the steppers go to the tensions' travel at the {pose} pose, "
        "x = B^T u + F / k_t (the paper's rig had no tension sensor); the wrist is the MuJoCo "
        f"twin with the paper-rig imperfections: springs {tw.stiffness_scale:g} x the model's, "
        f"capstan friction {tw.friction:g}, damping ratio {tw.damping_ratio}, "
        f'+-{100 * tw.stiffness_spread:g} % spring spread (docs/twin.md, "The paper\'s rig"). '
        "Settling and recovery are measured to the response's own final value (the paper's "
        "figures: its response ends 6e-2 rad off the target; its push at t = 2 s settles at "
        "t = 5 to 8.6 s), settling to target to within 2 % of the move of the target.",
        "",
        "| run | RMSE [rad] | settling to final [s] | settling to target [s] "
        "| final error [rad] | recovery to final [s] |",
        "|---|---|---|---|---|---|",
        f"| **paper (hardware)** | {hw['rmse_rad']:.0e} | {hw['settling_time_s']:.2f} | - | "
        f"{hw['steady_state_error_rad']:.0e} | {hw['recovery_min_s']:g} to "
        f"{hw['recovery_max_s']:g} |",
    ]
    for case, m, _ in rows:
        lines.append(
            f"| {case.name} | {m.rmse_rad:.2e} | {_fmt(m.settling_time_to_final_s, '.2f')} | "
            f"{_fmt(m.settling_time_s, '.2f')} | {m.steady_state_error_rad:.1e} | "
            f"{_fmt(m.recovery_time_to_final_s, '.2f')} |"
        )
    lines += [
        "",
        'docs/twin.md ("The paper\'s rig") has the settings tried, each with these figures, '
        "and why the push recovers faster here than on the paper's rig.",
    ]
    return lines


def _cases(args: argparse.Namespace) -> list[Case]:
    wrist = load_wrist(args.wrist)
    if wrist.variant != "consistent":
        raise ConfigError(
            "--wrist must be a consistent wrist; the study adds the paper-printed model itself"
        )
    printed = load_wrist("paper-printed")
    settings = load_controller(args.controller)
    ref = Reference(
        kind=settings.reference.kind,  # type: ignore[arg-type]
        target=settings.reference.target,
        duration=settings.reference.move_time,
    )
    return paper_study_cases(wrist, printed, settings.controller, ref)


def _hardware_cases(args: argparse.Namespace) -> list[Case]:
    """The paper's hardware experiment on the virtual rig (none with ``--no-hardware``)."""
    if getattr(args, "no_hardware", False):
        return []
    settings = load_controller(args.controller)
    ref = Reference(
        kind=settings.reference.kind,  # type: ignore[arg-type]
        target=settings.reference.target,
        duration=settings.reference.move_time,
    )
    return paper_rig_cases(load_wrist(args.wrist), settings.controller, ref)


def run(args: argparse.Namespace) -> int:
    """Run the study, write the report and the runs' files; returns 0."""
    t_start = time.perf_counter()
    study = _cases(args)
    cases = study + _hardware_cases(args)
    out = Path(args.out)
    check_output_dir(out, "--out")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    results: dict[int, Metrics] = {}
    items = [(i, c, out / _slug(c.name), not args.no_plots) for i, c in enumerate(cases)]
    # The platform's default start method (spawn on Windows and macOS): cases and _work pickle.
    with (
        ProcessPoolExecutor(max_workers=args.jobs) as pool,
        Progress(len(cases), "reproduce", unit="run") as bar,
    ):
        for future in as_completed([pool.submit(_work, item) for item in items]):
            i, metrics, dt = future.result()
            results[i] = metrics
            bar.update_to(len(results), f"{cases[i].name} ({dt:.1f} s)")
    rows = [(case, results[i], _slug(case.name)) for i, case in enumerate(cases)]
    n = len(study)
    report = report_markdown(rows[:n], time.perf_counter() - t_start, rows[n:])
    (out / "report.md").write_text(report)
    print(report)
    print(f"wrote {out}/report.md")
    return 0
