"""The report's grid tables, from rows written by hand."""

from __future__ import annotations

from softwrist.campaign.spec import parse_spec
from softwrist.campaign.tables import grid_tables, move_cell

SPEC = parse_spec({
    "designs": ["robust", "paper"],
    "study": [
        {"name": "grid", "motions": ["ulnar"], "grid": {"stiffness_scale": [0.7, 1.3]}},
        {"name": "mc", "distributions": {"kb": {"uniform": [0.3, 0.6]}}, "sample": {"n": 2}},
    ],
})  # fmt: skip


def _row(index: int, design: str, k: float, rmse: float | None, settle: float | None,
         diverged: bool = False) -> dict:  # fmt: skip
    return {"index": index, "study": "grid", "design": design, "motion": "ulnar",
            "param_stiffness_scale": k, "status": "ok", "rmse_rad": rmse,
            "steady_state_error_rad": 2.5e-4, "settling_time_s": settle, "diverged": diverged}  # fmt: skip


def test_move_cells() -> None:
    assert move_cell(_row(0, "robust", 1.0, 1.97e-3, 1.134)) == "1.97e-03 / 2.5e-04 / 1.13"
    assert move_cell(_row(0, "paper", 1.0, 0.5712, 3.0, diverged=True)) == "div (0.57)"
    assert move_cell(_row(0, "paper", 1.0, 0.05, None)) == "div (0.05)"  # never settled
    assert move_cell(_row(0, "paper", 1.0, 0.2, 1.0)) == "div (0.2)"  # beyond 0.1 rad
    assert move_cell(_row(0, "paper", 1.0, None, None)) == "div"


def test_one_row_per_grid_point_in_the_runs_order() -> None:
    rows = [_row(3, "paper", 1.3, 0.9, None, True), _row(0, "robust", 0.7, 1e-3, 1.1),
            _row(2, "robust", 1.3, 2e-3, 1.2), _row(1, "paper", 0.7, 0.8, None, True),
            {**_row(4, "robust", 0.5, 1.0, 1.0), "study": "mc"}]  # fmt: skip
    lines = grid_tables(rows, SPEC)
    assert lines[0] == "Study grid, motion ulnar (2 grid points):"
    assert lines[2] == "| stiffness_scale | robust | paper |"
    assert lines[4] == "| 0.7 | 1.00e-03 / 2.5e-04 / 1.10 | div (0.8) |"
    assert lines[5] == "| 1.3 | 2.00e-03 / 2.5e-04 / 1.20 | div (0.9) |"
    assert len(lines) == 7  # the sampled study has no table
