"""The paper's simulator and the rig simulator run the same controller on the same plant alike.

The paper's ID-MPC sampled at 1 kHz (the paper's simulator with a 1 kHz sensor: zero-order
hold of the inner loop, the rate from the finite difference of the samples, error-controlled
DOP853 between the samples) and the same controller through the one controller contract
(:class:`PlanarAdapter` in the rig simulator, ideal preset: exact 1 kHz frames, fixed-step RK4)
must give the same trajectory to the integrators' tolerance, and the difference must shrink as
RK4's h^4 when the rig simulator's step is refined. So the two simulators cannot drift apart.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.control.paths import LinePath
from softwrist.control.planar_adapter import PlanarAdapter
from softwrist.model.params import WristParams
from softwrist.simulation.closed_loop import simulate
from softwrist.simulation.rig import ideal_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import SensorSettings, paper_scenario

WRIST = replace(WristParams(), damping_ratio=0.1)
DURATION = 2.0


@pytest.fixture(scope="module")
def paper_run():  # type: ignore[no-untyped-def]
    sc = replace(paper_scenario("ulnar", duration=DURATION), sensor=SensorSettings(rate_hz=1000.0))
    return sc, simulate(WRIST, IDMPC(WRIST, IDMPCSettings()), sc)


def _rig_run(sc, dt: float):  # type: ignore[no-untyped-def]
    ctrl = PlanarAdapter(IDMPC(WRIST, IDMPCSettings()), WRIST)
    return simulate_rig(
        WRIST, ctrl, LinePath(sc.reference), replace(ideal_preset(), dt=dt), DURATION
    )


def test_same_controller_same_trajectory_in_both_simulators(paper_run) -> None:  # type: ignore[no-untyped-def]
    sc, a = paper_run
    diffs = []
    for dt in (5e-4, 1e-4):
        b = _rig_run(sc, dt)
        assert np.allclose(a.t, b.t, rtol=0, atol=1e-12)
        diffs.append(float(np.max(np.abs(a.alpha - b.alpha))))
        assert np.max(np.abs(a.tensions - b.tensions)) < 1e-3 * np.max(a.tensions)
    assert np.max(a.alpha) > 0.2  # the wrist really moved (towards the 0.61 rad target)
    assert diffs[0] < 1e-6 and diffs[1] < 1e-8  # measured: 1.5e-7 and 3.7e-10 rad
    assert diffs[0] / diffs[1] > 5**4 / 4  # RK4's h^4 (625 for a step 5 times finer)
