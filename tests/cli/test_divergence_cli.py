"""A diverged simulation says so on screen and in metrics.json, stops, and exits 1."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_run_cli import messages

import softwrist
from softwrist.cli.main import main
from softwrist.io.logs import read_trajectory
from softwrist.simulation.divergence import DIVERGENCE_ALPHA_RAD


def test_paper_design_on_a_soft_plant_diverges(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # an ideal tension source: feedback linearisation over-cancels the 30 % softer spring
    out = tmp_path / "run"
    argv = [
        "simulate",
        "--preset",
        "ideal",
        "--design",
        "paper",
        "--plant-set",
        "kb=0.35",
        "--no-plots",
        "--out",
        str(out),
    ]
    assert main(argv) == 1
    err = messages(capsys.readouterr().err).strip().splitlines()
    assert len(err) == 1 and "diverged at t =" in err[0] and "Traceback" not in err[0]
    m = json.loads((out / "metrics.json").read_text())
    assert m["diverged"] is True and 0.0 < m["diverged_at_s"] < 10.0
    assert m["design"] == "paper"
    traj = read_trajectory(out / "trajectory.csv")
    assert traj["t"][-1] < m["diverged_at_s"] and traj["alpha"].max() <= DIVERGENCE_ALPHA_RAD


def test_default_design_records_its_name(tmp_path: Path) -> None:
    out = tmp_path / "run"
    assert (
        main(
            ["simulate", "--preset", "ideal", "--duration", "0.5", "--no-plots", "--out", str(out)]
        )
        == 0
    )
    m = json.loads((out / "metrics.json").read_text())
    assert m["design"] == "robust" and m["diverged"] is False
    assert m["provenance"]["softwrist"] == softwrist.__version__ and m["provenance"]["numpy"]
