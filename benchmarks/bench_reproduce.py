"""The paper's simulation study as the README quotes it: the four motions and the paper-printed
model as the controller's model, beside the paper's figures (``softwrist reproduce`` runs the
same cases, with the disturbance test and the hardware experiment).

Deterministic (no noise, no timing): ``tests/test_docs_figures.py`` recomputes the table and
compares it with ``docs/figures/reproduce.json``.

Run: ``.venv/bin/python benchmarks/bench_reproduce.py [--write-figures]``.
"""

from __future__ import annotations

import argparse

from softwrist.control.reference import Reference
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.study import PAPER_FIGURES, paper_study_cases, run_case

COLUMNS = ["run", "RMSE [rad]", "settling [s]", "final error [rad]"]


def sci(x: float | None, digits: int) -> str:
    """``x`` in the docs' short scientific form: 1.94e-3 (``digits`` significant digits)."""
    if x is None:
        return "-"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def cells(m: Metrics) -> list[str]:
    """RMSE, settling time and final error of one run, as the table prints them."""
    settling = "-" if m.settling_time_s is None else f"{m.settling_time_s:.3g}"
    return [sci(m.rmse_rad, 3), settling, sci(m.steady_state_error_rad, 2)]


def table() -> list[list[str]]:
    """The rows: the paper's, the four motions (one row when they print equal), the
    paper-printed model's."""
    settings = load_controller(None)
    ref = Reference(kind=settings.reference.kind, target=settings.reference.target,  # type: ignore[arg-type]
                    duration=settings.reference.move_time)  # fmt: skip
    cases = paper_study_cases(
        load_wrist(None), load_wrist("paper-printed"), settings.controller, ref
    )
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/reproduce.json (the README's table)")  # fmt: skip
    args = ap.parse_args()
    rows = table()
    print("| " + " | ".join(COLUMNS) + " |\n|" + "---|" * len(COLUMNS))
    print("\n".join("| " + " | ".join(r) + " |" for r in rows))
    if args.write_figures:
        from figures import write_figure

        note = ("the paper preset, the controller defaults (controller-paper.toml), 10 s runs; "
                "settling into 2 % of the move")  # fmt: skip
        path = write_figure("reproduce", "benchmarks/bench_reproduce.py --write-figures",
                            columns=COLUMNS, rows=rows, note=note)  # fmt: skip
        print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
