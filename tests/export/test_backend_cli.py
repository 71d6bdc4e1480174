"""``softwrist simulate --backend c``: the exported C controller in the loop reproduces the
Python run (software in the loop)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from softwrist.cli.main import main
from softwrist.io.logs import read_trajectory

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="no C compiler")  # fmt: skip


@pytest.mark.parametrize(
    ("preset", "design"), [("rig", "paper"), ("ideal", "paper"), ("rig", "robust"), ("ideal", None)]
)
def test_c_backend_reproduces_the_python_run(
    tmp_path: Path, preset: str, design: str | None
) -> None:
    runs = {}
    for backend in ("python", "c"):
        out = tmp_path / backend
        argv = ["simulate", "--preset", preset, "--plant-set", "kb=0.45", "--duration", "2",
                "--no-plots", "--backend", backend, "--out", str(out)]  # fmt: skip
        argv += ["--design", design] if design else []  # None: the default design (robust)
        assert main(argv) in (0, 1)
        runs[backend] = read_trajectory(out / "trajectory.csv")
    py, c = runs["python"], runs["c"]
    assert np.array_equal(py["t"], c["t"]) and np.ptp(py["alpha"]) > 0.01
    for col, unit in (("alpha", "alpha"), ("ux", "alpha"), ("uy", "alpha"), ("F1", "F1"),
                      ("F2", "F1"), ("F4", "F1"), ("F5", "F1")):  # fmt: skip
        scale = float(np.max(np.abs(py[unit])))  # uy is rounding noise in an ulnar move
        assert np.max(np.abs(py[col] - c[col])) <= 1e-9 * scale, col  # the CSV's 12 digits


def test_c_backend_needs_an_exported_design_and_the_rig_loop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = [
        "simulate",
        "--duration",
        "1",
        "--no-plots",
        "--backend",
        "c",
        "--out",
        str(tmp_path / "x"),
    ]
    assert main([*base, "--preset", "rig", "--design", "pi-travel"]) == 2
    assert "exports the designs paper, robust" in capsys.readouterr().err
    assert main([*base, "--preset", "paper", "--design", "paper"]) == 2
    assert "rig loop" in capsys.readouterr().err
