"""``softwrist twin export`` and ``softwrist simulate --plant twin`` end to end."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from softwrist.cli.twin import twin_settings
from softwrist.errors import ConfigError
from softwrist.io.logs import read_trajectory


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_twin_export_writes_the_mjcf_of_the_wrist(tmp_path: Path) -> None:
    out = tmp_path / "wrist.xml"
    r = cli("twin", "export", "--out", str(out), "--payload", "--twin-set", "friction=0.2",
            "--twin-set", "torsion_ratio=none", "--twin-set", "stiffness_spread=0")  # fmt: skip
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.nbody == 8 and m.ntendon == 4 and m.nu == 4  # world, base, 5 links, the hand
    assert m.njnt == 10  # two bending hinges a gap, no twist
    np.testing.assert_allclose(m.jnt_stiffness, 0.5 * 0.075 / 0.015)  # kb l / h, default wrist
    assert str(out) in r.stdout


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--twin-set", "friction=-1"], "twin.friction = -1 is out of range"),
        (["--twin-set", "fric=1"], "--twin-set fric: unknown setting"),
        (["--twin-set", "friction"], "expected NAME=VALUE"),
        (["--twin-set", "disc_contact=maybe"], "must be true or false"),
        (["--twin-set", "seed=1.5"], "must be an integer"),
        (["--twin-set", "timestep=abc"], "is not a number"),
        (["--twin", "best"], "invalid choice"),
    ],
)
def test_bad_twin_options_exit_2_with_one_line(
    argv: list[str], fragment: str, tmp_path: Path
) -> None:
    r = cli("twin", "export", "--out", str(tmp_path / "w.xml"), *argv)
    assert r.returncode == 2
    assert fragment in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "w.xml").exists()


def test_export_checks_the_output_before_anything(tmp_path: Path) -> None:
    r = cli("twin", "export", "--out", str(tmp_path / "missing" / "w.xml"))
    assert r.returncode == 2 and "does not exist" in r.stderr


def test_twin_settings_start_from_the_preset() -> None:
    s = twin_settings("paper-rig", ["friction=0.05", "disc_contact=false"])
    assert s.friction == 0.05 and not s.disc_contact
    assert s.stiffness_scale == twin_settings("paper-rig", []).stiffness_scale
    assert twin_settings("ideal", []).friction == 0.0
    with pytest.raises(ConfigError, match="integrator"):
        twin_settings("default", ["integrator=euler"])


def test_simulate_on_the_twin(tmp_path: Path) -> None:
    r = cli("simulate", "--plant", "twin", "--twin-set", "friction=0.05", "--preset", "rig",
            "--duration", "2.5", "--no-plots", "--out", str(tmp_path))  # fmt: skip
    assert r.returncode == 0, r.stderr
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert metrics["plant"] == "twin" and metrics["twin"]["friction"] == 0.05
    data = read_trajectory(tmp_path / "trajectory.csv")
    assert data["alpha"][-1] == pytest.approx(math.radians(35.0), abs=5e-3)
    assert metrics["rmse_rad"] < 5e-3


def test_twin_options_need_the_twin_plant(tmp_path: Path) -> None:
    r = cli("simulate", "--twin-set", "friction=0.1", "--out", str(tmp_path))
    assert r.returncode == 2 and "need --plant twin" in r.stderr


def test_the_twin_needs_a_rig_loop_preset(tmp_path: Path) -> None:
    r = cli("simulate", "--plant", "twin", "--out", str(tmp_path))
    assert r.returncode == 2 and "--preset rig" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
