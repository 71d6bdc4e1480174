"""The virtual rig on the MuJoCo twin: ``VirtualPlant`` with any plant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.hardware.virtual import VirtualPlant
from softwrist.io.config import load_wrist
from softwrist.model.actuation import StepperConfig, TendonSpringConfig
from softwrist.simulation.mjcf import twin_ideal
from softwrist.simulation.twin import WristTwin

MODEL = load_wrist(None)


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
