"""``softwrist simulate`` and ``softwrist reproduce`` end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from softwrist.io.logs import read_trajectory

REQUIRED = [
    "t",
    "alpha_ref",
    "alpha_dot_ref",
    "alpha",
    "alpha_dot",
    "gamma",
    "v",
    "F1",
    "F2",
    "F4",
    "F5",
    "tip_force",
]
METRICS = [
    "rmse_rad",
    "settling_time_s",
    "steady_state_error_rad",
    "peak_error_rad",
    "recovery_time_s",
    "solve_time_median_us",
    "solve_time_p99_us",
    "solver_failures",
]


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_simulate_writes_the_files(tmp_path: Path) -> None:
    out = cli("simulate", "--motion", "radial", "--duration", "3", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    data = read_trajectory(tmp_path / "trajectory.csv")
    assert all(c in data for c in REQUIRED)
    np.testing.assert_allclose(np.diff(data["t"]), 1e-3, atol=1e-9)  # uniform 1 kHz grid
    assert data["t"][-1] == pytest.approx(3.0)
    # radial: tendons 1 and 2 pull, 4 and 5 stay at the pretension
    assert data["F1"].max() > 10 and data["F4"].max() == pytest.approx(1.0)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert all(k in metrics for k in METRICS)
    assert metrics["recovery_time_s"] is None
    assert (tmp_path / "response.png").stat().st_size > 1000 and (tmp_path / "error.png").exists()
    assert (tmp_path / "tensions.png").stat().st_size > 1000
    assert "RMSE" in out.stdout


def test_user_reference_and_controller_file(tmp_path: Path) -> None:
    ref = tmp_path / "ref.csv"
    ref.write_text("t,alpha\n0,0\n0.5,0\n2.0,0.3\n4.0,0.3\n")
    ctrl = tmp_path / "c.toml"
    ctrl.write_text("[mpc]\nTs_s = 0.05\np = 20\nm = 5\n")
    out = cli(
        "simulate",
        "--reference-csv",
        str(ref),
        "--controller",
        str(ctrl),
        "--duration",
        "4",
        "--out",
        str(tmp_path / "o"),
        "--no-plots",
    )
    assert out.returncode == 0, out.stderr
    data = read_trajectory(tmp_path / "o" / "trajectory.csv")
    assert abs(data["alpha"][-1] - 0.3) < 1e-3


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--motion", "sideways"], "invalid choice"),
        (["--controller", "{badtoml}"], "invalid TOML"),
        (["--controller", "{pm}"], "m"),
        (["--controller", "{ts}"], "Ts"),
        (["--wrist", "/no/such.toml"], "no such file"),
        (["--duration", "-1"], "duration"),
    ],
)
def test_bad_input_exits_2_with_one_line(tmp_path: Path, args: list[str], fragment: str) -> None:
    files = {"badtoml": "[mpc\n", "pm": "[mpc]\np = 3\nm = 5\n", "ts": "[mpc]\nTs_s = 0.0\n"}
    for name, text in files.items():
        (tmp_path / f"{name}.toml").write_text(text)
    args = [a.format(**{k: str(tmp_path / f"{k}.toml") for k in files}) for a in args]
    out = cli("simulate", *args, "--out", str(tmp_path / "o"))
    assert out.returncode == 2
    assert len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert fragment in out.stderr and "Traceback" not in out.stderr


def test_reproduce_writes_the_report(tmp_path: Path) -> None:
    out = cli("reproduce", "--out", str(tmp_path), "--no-plots")
    assert out.returncode == 0, out.stderr
    report = (tmp_path / "report.md").read_text()
    assert "paper (Simulink)" in report and "paper-printed" in report
    for motion in ("ulnar", "flexion", "radial", "extension"):
        m = json.loads((tmp_path / motion / "metrics.json").read_text())
        assert (
            m["rmse_rad"] <= 2.1e-3
            and m["settling_time_s"] <= 1.2
            and m["steady_state_error_rad"] <= 4e-6
        )


@pytest.mark.parametrize(
    ("item", "fragment"),
    [("kb", "NAME=VALUE"), ("spring=1", "unknown parameter"), ("kb=-2", "wrist.stiffness")],
)
def test_bad_plant_set(tmp_path: Path, item: str, fragment: str) -> None:
    out = cli("simulate", "--plant-set", item, "--out", str(tmp_path))
    assert out.returncode == 2 and fragment in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_rig_preset_with_a_softer_plant(tmp_path: Path) -> None:
    """The plant changes, the controller keeps its model; the log separates truth from camera."""
    out = cli(
        "simulate",
        "--preset",
        "rig",
        "--plant-set",
        "kb=0.35",
        "--duration",
        "4",
        "--out",
        str(tmp_path),
        "--no-plots",
    )
    assert out.returncode == 0, out.stderr
    data = read_trajectory(tmp_path / "trajectory.csv")
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["plant_set"] == ["kb=0.35"] and m["preset"] == "rig"
    # the camera samples at 30 Hz with 33 ms latency and 1 mrad noise: measured != true
    moving = (data["t"] > 0.3) & (data["t"] < 1.2)
    lag = np.abs(data["alpha_meas"][moving] - data["alpha"][moving])
    assert lag.max() > 5e-3
    assert m["rmse_rad"] < 6e-3
    # static check of the softer spring: at rest the net tendon moment balances kb_plant * alpha
    end = data["t"] > 3.5
    r = 0.015 / np.sqrt(2)
    moment = r * (data["F4"][end] + data["F5"][end] - data["F1"][end] - data["F2"][end])
    np.testing.assert_allclose(np.mean(moment), 0.35 * np.mean(data["alpha"][end]), rtol=0.05)
