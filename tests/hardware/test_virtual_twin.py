"""The virtual rig on the MuJoCo twin: ``VirtualPlant`` with any plant, ``run --plant twin``."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from softwrist.hardware.virtual import VirtualPlant
from softwrist.io.config import load_wrist
from softwrist.io.rig_log import read_rig_log
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.simulation.mjcf import twin_ideal
from softwrist.simulation.twin import WristTwin

MODEL = load_wrist(None)


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def pulled(plant: VirtualPlant, until: float) -> VirtualPlant:
    """Enable the drivers, pull the two ulnar tendons (F5, F4) by 300 microsteps, settle."""
    plant.command(None, True)
    plant.command([0, 0, 300, 300], True)
    plant.advance_to(until)
    return plant


def test_the_twin_settles_where_the_constant_curvature_wrist_does() -> None:
    """Two independent physics of the same ideal wrist under the same motor travel: the
    static bend and tensions agree (the chain of discs is not constant curvature: within
    2 %, 1.1 % measured) and the plane of bending is the pulled tendons'."""
    stepper, spring = StepperConfig(), TendonSpringConfig()
    cc = pulled(VirtualPlant(MODEL, stepper, spring), 1.5)
    twin = pulled(VirtualPlant(WristTwin(MODEL, twin_ideal()), stepper, spring), 1.5)
    assert np.array_equal(twin.motor_pos, cc.motor_pos)
    x_cc, x_tw = cc.x, twin.x
    assert x_cc[0] > 0.05 and abs(x_tw[1]) < 1e-6
    assert x_tw[0] == pytest.approx(x_cc[0], rel=0.02)
    assert np.allclose(twin.tensions(), cc.tensions(), rtol=0.02)
    twin.command(None, False)
    assert np.all(twin.tensions() == 0.0)  # disabled drivers: slack tendons


@pytest.mark.parametrize("until", [0.0123, 0.25, 1.0 / 3.0])
def test_the_twin_keeps_its_own_time_step(until: float) -> None:
    """Advanced to any rig time, the twin has taken whole steps of its own and is at most
    one of them behind; the next advance catches it up without skipping or repeating."""
    twin = WristTwin(MODEL, twin_ideal())
    plant = pulled(VirtualPlant(twin, StepperConfig(), TendonSpringConfig()), until)
    steps = twin.time / twin.dt
    assert steps == pytest.approx(round(steps), abs=1e-6)
    assert until - twin.dt - 1e-12 <= twin.time <= until + 1e-12
    plant.advance_to(until + 0.01)
    assert twin.time == pytest.approx(math.floor((until + 0.01) / twin.dt + 1e-9) * twin.dt)


def test_run_on_the_virtual_twin_reaches_the_target(tmp_path: Path) -> None:
    log = tmp_path / "run.csv"
    r = cli("run", "--virtual", "--fast", "--plant", "twin", "--twin", "ideal",
            "--duration", "3", "--log", str(log))  # fmt: skip
    assert r.returncode == 0, r.stderr + r.stdout[-3000:]
    data = read_rig_log(log)
    assert abs(data.alpha[-1] - math.radians(35.0)) < 0.01  # the true angle, default target
    summary = json.loads(log.with_suffix(".timing.json").read_text())
    assert summary["reason"] == "completed" and summary["metrics"]["rmse_rad"] < 0.03


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--port", "COM7", "--plant", "twin"], "needs --virtual"),
        (["--virtual", "--twin", "ideal"], "need --plant twin"),
        (["--virtual", "--plant", "twin", "--twin-set", "friction=much"], "not a number"),
        (["--virtual", "--plant", "twin", "--twin-set", "colour=red"], "unknown setting"),
    ],
)
def test_bad_twin_options_of_run_exit_2_with_one_line(
    argv: list[str], fragment: str, tmp_path: Path
) -> None:
    log = tmp_path / "run.csv"
    r = cli("run", *argv, "--log", str(log))
    assert r.returncode == 2, r.stderr
    assert fragment in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not log.exists()
