"""The README's deterministic simulations: the paper's study and the designs on the rig preset.

``reproduce``: the four motions and the paper-printed model as the controller's model, beside
the paper's figures (``softwrist reproduce`` runs the same cases, with the disturbance test and
the hardware experiment). ``rig-design``: the README's ``softwrist simulate --preset rig``
commands, parsed by the command line's own parser: the default design and the paper's ID-MPC on
the nominal wrist and with a 30 % softer spring. ``paper-rig``: the paper's hardware experiment
on the virtual rig with the twin (``softwrist reproduce``'s hardware rows): the four motions'
ranges and the push's recovery.

Deterministic (seeded camera noise, no timing): ``tests/test_docs_figures.py`` recomputes each
and compares it with ``docs/figures/NAME.json``.

Run: ``.venv/bin/python benchmarks/bench_reproduce.py [--write-figures]``.
"""

from __future__ import annotations

import argparse

from figures import fixed_span, sci, span, write_figure
from softwrist.cli.main import build_parser
from softwrist.cli.simulate import build_case
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.reference import Reference
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.study import PAPER_FIGURES, paper_rig_cases, paper_study_cases, run_case

COLUMNS = ["run", "RMSE [rad]", "settling [s]", "final error [rad]"]


def cells(m: Metrics) -> list[str]:
    """RMSE, settling time and final error of one run, as the table prints them."""
    settling = "-" if m.settling_time_s is None else f"{m.settling_time_s:.3g}"
    return [sci(m.rmse_rad, 3), settling, sci(m.steady_state_error_rad, 2)]


def _study_settings() -> tuple[IDMPCSettings, Reference]:
    """The controller defaults and their reference move (controller-paper.toml)."""
    settings = load_controller(None)
    ref = Reference(kind=settings.reference.kind, target=settings.reference.target,  # type: ignore[arg-type]
                    duration=settings.reference.move_time)  # fmt: skip
    return settings.controller, ref


def table() -> list[list[str]]:
    """The rows: the paper's, the four motions (one row when they print equal), the
    paper-printed model's."""
    controller, ref = _study_settings()
    cases = paper_study_cases(load_wrist(None), load_wrist("paper-printed"), controller, ref)
    motions = [c for c in cases if not c.disturbance and c.model == c.plant]
    printed = [c for c in cases if c.model != c.plant]
    paper = PAPER_FIGURES
    rows = [["paper (Simulink)", sci(paper["rmse_rad"], 2), f"{paper['settling_time_s']:g}",
             sci(paper["steady_state_error_rad"], 1)]]  # fmt: skip
    motion_rows = [[c.name, *cells(run_case(c)[1])] for c in motions]
    if all(r[1:] == motion_rows[0][1:] for r in motion_rows):
        motion_rows = [[", ".join(r[0] for r in motion_rows), *motion_rows[0][1:]]]
    rows += motion_rows
    rows += [
        ["ulnar, controller with the paper-printed model", *cells(run_case(c)[1])] for c in printed
    ]
    return rows


#: The README's rig runs: key -> the ``softwrist simulate`` options.
RIG_RUNS = {
    "robust-kb035": "--motion ulnar --preset rig --plant-set kb=0.35",
    "paper": "--motion ulnar --preset rig --design paper",
    "paper-kb035": "--motion ulnar --preset rig --design paper --plant-set kb=0.35",
}


def rig_values() -> dict[str, str]:
    """RMSE, settling and final error of each of :data:`RIG_RUNS`, as the README quotes them
    (``KEY-rmse``, ``KEY-settling``, ``KEY-final`` [rad, s, rad])."""
    out = {}
    for key, options in RIG_RUNS.items():
        case = build_case(build_parser().parse_args(["simulate", *options.split()]))
        m = run_case(case)[1]
        out[f"{key}-rmse"] = sci(m.rmse_rad, 3)
        out[f"{key}-settling"] = "-" if m.settling_time_s is None else f"{m.settling_time_s:.3f}"
        out[f"{key}-final"] = sci(m.steady_state_error_rad, 2)
    return out


def paper_rig_values() -> dict[str, str]:
    """The paper's hardware experiment on the virtual rig: over the four motions the RMSE
    [rad], settling to the response's final value [s] and steady-state error [rad] (ranges),
    and the push's recovery to the final value [s]."""
    controller, ref = _study_settings()
    cases = paper_rig_cases(load_wrist(None), controller, ref)
    moves = [run_case(c)[1] for c in cases if not c.disturbance]
    push = [run_case(c)[1] for c in cases if c.disturbance]
    settling = [m.settling_time_to_final_s for m in moves]
    return {
        "rmse": span([m.rmse_rad for m in moves]),
        "settling": fixed_span([s for s in settling if s is not None], ".2f"),
        "final": span([m.steady_state_error_rad for m in moves]),
        "recovery": fixed_span([m.recovery_time_to_final_s or float("nan") for m in push], ".2f"),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/reproduce.json (the README's table)")  # fmt: skip
    args = ap.parse_args()
    rows = table()
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    print("\n".join("| " + " | ".join(r) + " |" for r in rows))
    if args.write_figures:
        note = ("the paper preset, the controller defaults (controller-paper.toml), 10 s runs; "
                "settling into 2 % of the move")  # fmt: skip
        command = "benchmarks/bench_reproduce.py --write-figures"
        print(
            f"\nwrote {write_figure('reproduce', command, columns=COLUMNS, rows=rows, note=note)}"
        )
    values = rig_values()
    for key, options in RIG_RUNS.items():
        print(f"softwrist simulate {options}: RMSE {values[key + '-rmse']} rad, settling "
              f"{values[key + '-settling']} s, final error {values[key + '-final']} rad")  # fmt: skip
    if args.write_figures:
        note = "softwrist simulate with the options of RIG_RUNS: RMSE [rad], 2 % settling [s], final error [rad]"
        print(f"wrote {write_figure('rig-design', command, values=values, note=note)}")
    values = paper_rig_values()
    print(f"paper-rig: {values}")
    if args.write_figures:
        note = ("softwrist reproduce's hardware rows (the paper's ID-MPC with the hand on the twin's "
                "paper-rig imperfections): ranges over the four motions, the push's recovery")  # fmt: skip
        print(f"wrote {write_figure('paper-rig', command, values=values, note=note)}")


if __name__ == "__main__":
    main()
