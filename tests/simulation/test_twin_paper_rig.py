"""The paper's hardware experiment on the virtual rig: its cases, and settling to the final value."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace

import numpy as np
import pytest

from softwrist.cli.reproduce import hardware_markdown
from softwrist.control.inverse_dynamics import IDMPCSettings
from softwrist.control.reference import Reference
from softwrist.model.params import WristParams
from softwrist.simulation.metrics import compute_metrics, settling_time, settling_time_to_final
from softwrist.simulation.mjcf import twin_paper_rig, twin_preset
from softwrist.simulation.results import SimResult
from softwrist.simulation.scenarios import MOTIONS
from softwrist.simulation.study import PAPER_HARDWARE, paper_rig_cases


def first_order(final: float, target: float, tau: float) -> SimResult:
    t = np.linspace(0.0, 10.0, 100001)
    n = t.size
    z = np.zeros(n)
    a = final * (1 - np.exp(-t / tau))
    return SimResult(
        t=t, alpha=a, alpha_dot=z, gamma=z, ux=a, uy=z,
        alpha_ref=np.where(t > 0, target, 0.0), alpha_dot_ref=z, alpha_meas=a, alpha_est=a, v=z,
        tensions=np.ones((n, 4)), tendon_labels=(1, 2, 5, 4), tip_force=z,
        step_t=np.array([0.0]), step_solve_time_s=np.array([1e-5]), step_slack=np.array([0.0]),
        step_iterations=np.array([1]), step_ok=np.array([True]), disturbance_start=None,
    )  # fmt: skip


def test_settling_to_the_final_value_of_a_response_that_ends_off_the_target() -> None:
    # alpha = 0.9 F (1 - e^(-t/tau)): never within 2 % of F of the target F, but within
    # 0.02 F of its own end 0.9 F once 0.9 F e^(-t/tau) <= 0.02 F, t = tau ln 45.
    r = first_order(final=0.9 * 0.6, target=0.6, tau=0.5)
    assert settling_time(r) is None
    assert settling_time_to_final(r) == pytest.approx(0.5 * math.log(45.0), abs=2e-4)
    on_target = first_order(final=0.6, target=0.6, tau=0.5)
    assert settling_time_to_final(on_target) == pytest.approx(0.5 * math.log(50.0), abs=2e-4)
    assert compute_metrics(r).settling_time_to_final_s == settling_time_to_final(r)


def test_a_response_still_oscillating_at_the_end_settles_only_at_the_end() -> None:
    r = first_order(final=0.6, target=0.6, tau=0.5)
    wobble = r.alpha + 0.05 * np.sin(2 * math.pi * r.t)
    r = replace(r, alpha=wobble)
    assert settling_time_to_final(r) == pytest.approx(10.0, abs=0.6)


def test_the_paper_rig_cases_are_its_experiment() -> None:
    ref = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)
    cases = paper_rig_cases(WristParams(), IDMPCSettings(), ref)
    assert [c.motion for c in cases] == [*MOTIONS, "ulnar"]
    assert [c.disturbance for c in cases] == [False] * 4 + [True]
    for c in cases:
        assert c.design == "paper" and c.preset == "rig" and c.twin == twin_paper_rig()
        assert c.plant.payload is not None and c.model == c.plant
    assert repr(pickle.loads(pickle.dumps(cases))) == repr(cases)  # reproduce's workers
    assert twin_preset("paper-rig") == twin_paper_rig()


def test_the_hardware_table_puts_the_paper_beside_the_run() -> None:
    ref = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)
    case = paper_rig_cases(WristParams(), IDMPCSettings(), ref)[0]
    m = compute_metrics(first_order(final=0.55, target=0.6, tau=0.3))
    text = "\n".join(hardware_markdown([(case, m, "rig-ulnar")]))
    assert f"| **paper (hardware)** | {PAPER_HARDWARE['rmse_rad']:.0e} | 1.35 |" in text
    row = next(line for line in text.splitlines() if line.startswith("| rig: ulnar"))
    assert f"{m.settling_time_to_final_s:.2f}" in row and f"{m.rmse_rad:.2e}" in row
