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
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.metrics import (
    compute_metrics,
    recovery_time,
    recovery_time_to_final,
    settling_time,
    settling_time_to_final,
)
from softwrist.simulation.mjcf import twin_paper_rig, twin_preset
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import ideal_preset
from softwrist.simulation.scenarios import MOTIONS
from softwrist.simulation.study import PAPER_HARDWARE, Case, paper_rig_cases, run_case

QUINTIC = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)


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


def test_recovery_to_the_final_value_of_a_push_that_settles_off_the_target() -> None:
    # Pushed at t = 2 s to 0.5 + 0.1 and decaying back to 0.5 (target 0.6): within 0.02 x 0.6
    # of 0.5 once 0.1 e^(-(t-2)/tau) <= 0.012, t - 2 = tau ln(0.1 / 0.012); never on target.
    r = first_order(final=0.5, target=0.6, tau=1e-3)
    kick = np.where(r.t >= 2.0, 0.1 * np.exp(-(r.t - 2.0) / 0.8), 0.0)
    r = replace(r, alpha=r.alpha + kick, disturbance_start=2.0)
    assert recovery_time(r) is None
    assert recovery_time_to_final(r) == pytest.approx(0.8 * math.log(0.1 / 0.012), abs=5e-4)
    assert compute_metrics(r).recovery_time_to_final_s == recovery_time_to_final(r)
    assert recovery_time_to_final(replace(r, disturbance_start=None)) is None


def test_the_paper_rig_cases_are_its_experiment() -> None:
    cases = paper_rig_cases(WristParams(), IDMPCSettings(), QUINTIC)
    assert [c.motion for c in cases] == [*MOTIONS, "ulnar"]
    assert [c.disturbance for c in cases] == [False] * 4 + [True]
    for c in cases:
        assert c.design == "paper" and c.preset == "rig" and c.twin == twin_paper_rig()
        assert c.pose == "reference" and c.rig is None
        assert c.plant.payload is not None and c.model == c.plant
    assert repr(pickle.loads(pickle.dumps(cases))) == repr(cases)  # reproduce's workers
    assert twin_preset("paper-rig") == twin_paper_rig()


def test_the_hardware_table_puts_the_paper_beside_the_run() -> None:
    case = paper_rig_cases(WristParams(), IDMPCSettings(), QUINTIC)[0]
    m = compute_metrics(first_order(final=0.55, target=0.6, tau=0.3))
    text = "\n".join(hardware_markdown([(case, m, "rig-ulnar")]))
    assert f"| **paper (hardware)** | {PAPER_HARDWARE['rmse_rad']:.0e} | 1.35 |" in text
    row = next(line for line in text.splitlines() if line.startswith("| rig: ulnar"))
    assert f"{m.settling_time_to_final_s:.2f}" in row and f"{m.rmse_rad:.2e}" in row


def _cc_case(plant_kb: float, pose: str, duration: float = 6.0) -> Case:
    hand = replace(WristParams(), payload=PayloadParams())
    return Case(
        "cc",
        "ulnar",
        replace(hand, stiffness=plant_kb),
        hand,
        IDMPCSettings(),
        QUINTIC,
        duration,
        preset="rig",
        design="paper",
        pose=pose,
    )  # type: ignore[arg-type]


def test_reference_pose_holds_softer_springs_past_the_target_by_the_tendon_stiffness() -> None:
    # Travel x = B^T u_ref + F / k_t with F cancelling the model's spring kb_m a: at rest
    # kb a = kb_m a + K_t (a_ref - a), K_t = k_t r^2 sum cos^2(gamma - phi_i) (all four taut),
    # so a = a_ref K_t / (K_t + kb - kb_m): past the target when the springs are softer.
    p = WristParams()
    k_t = 2000.0
    K_t = k_t * p.tendons.radius**2 * float(np.sum(np.cos(np.asarray(p.tendons.angles)) ** 2))
    a_ref = QUINTIC.target
    for kb in (0.5, 0.4):
        result, m = run_case(_cc_case(kb, "reference"))
        expected = a_ref * K_t / (K_t + kb - p.stiffness)
        assert float(np.mean(result.alpha[result.t >= 5.0])) == pytest.approx(expected, abs=3e-3)
        assert m.settling_time_to_final_s is not None and m.settling_time_to_final_s < 1.6


def test_the_estimated_pose_lags_the_move_by_the_cameras_delay() -> None:
    # The same wrist with the travel at the camera's delayed angle: the tendons pull short by
    # k_t r (a - a_meas) during the move, a brake that the MPC's inertial term (M v ~ 0.5 N a
    # tendon) cannot overcome, so the move is still far from the target at the move's end.
    result, m = run_case(_cc_case(0.5, "estimated", duration=3.0))
    at_end = float(np.interp(QUINTIC.duration, result.t, result.alpha))
    assert at_end < 0.5 * QUINTIC.target
    assert m.rmse_rad > 0.15


def test_a_case_rig_replaces_the_preset_rig() -> None:
    exact = replace(_cc_case(0.5, "reference", duration=0.3), rig=ideal_preset())
    result, _ = run_case(exact)
    assert np.array_equal(result.alpha_meas, result.alpha)  # exact feedback, no camera


@pytest.mark.slow
def test_the_paper_rig_preset_reproduces_the_papers_move_within_twice() -> None:
    case = replace(paper_rig_cases(WristParams(), IDMPCSettings(), QUINTIC)[0], duration=10.0)
    _, m = run_case(case)
    hw = PAPER_HARDWARE
    assert hw["rmse_rad"] / 2 < m.rmse_rad < 2 * hw["rmse_rad"]
    assert hw["steady_state_error_rad"] / 2 < m.steady_state_error_rad < 2 * hw["rmse_rad"]
    assert m.settling_time_to_final_s is not None
    assert abs(m.settling_time_to_final_s - hw["settling_time_s"]) < 0.3
