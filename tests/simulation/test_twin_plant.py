"""The MuJoCo twin as a Plant of the simulators: its state, its drives, the closed loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.paths import LinePath
from softwrist.control.reference import Reference
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.metrics import compute_metrics
from softwrist.simulation.mjcf import TwinSettings, twin_ideal, twin_paper_rig
from softwrist.simulation.plant import CCPlant, Drive, Plant
from softwrist.simulation.rig import rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.twin import WristTwin, bending_from_rotation, bending_rate

K_T = 2000.0
WRIST = WristParams()
HAND = replace(WRIST, payload=PayloadParams())


def test_bending_rate_is_the_derivative_of_the_bending() -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        t = rng.normal(size=3)
        t /= np.linalg.norm(t)
        td = np.cross(rng.normal(size=3), t)  # a unit vector moves normal to itself
        h = 1e-6

        def u(s: float, t: np.ndarray = t, td: np.ndarray = td) -> np.ndarray:
            v = t + s * td
            v /= np.linalg.norm(v)
            rot = np.column_stack([np.zeros(3), np.zeros(3), v])
            return bending_from_rotation(rot)

        fd = (u(h) - u(-h)) / (2 * h)
        np.testing.assert_allclose(bending_rate(t, td), fd, rtol=1e-6, atol=1e-8)


def test_state_rate_matches_the_motion_of_the_tip() -> None:
    # Free vibration with the hand, on a fine step (the chain's fastest mode is near 600 Hz):
    # the reported rate is the difference quotient of the bending.
    fine = replace(twin_ideal(), timestep=1e-5, integrator="RK4")
    tw = WristTwin(replace(WRIST, payload=PayloadParams()), fine)
    drive = Drive(tensions=(0.0,) * 4)
    tw.data.qpos[:] = np.tile([0.08, -0.05], 5)
    tw.step(0.0, 1e-3, drive)
    for k in range(1, 40):
        before = tw.state()
        tw.step(k * 1e-3, tw.dt, drive)
        after = tw.state()
        np.testing.assert_allclose(
            (after[:2] - before[:2]) / tw.dt, (after[2:] + before[2:]) / 2, rtol=1e-3, atol=1e-4
        )
        tw.step(k * 1e-3, 1e-3 - tw.dt, drive)


def test_travel_drive_is_the_series_elastic_law_on_the_chains_shortening() -> None:
    tw = WristTwin(replace(WRIST, damping_ratio=1.0), replace(twin_ideal(), tendon_slack=1e-4))
    drive = Drive(travel=(1.2e-3, 0.0, 0.0, 0.0), k_t=K_T)
    for k in range(400):
        tw.step(k * 1e-3, 1e-3, drive)
    s = tw.tendon_shortening()
    expect = K_T * np.maximum(np.asarray(drive.travel) - s - 1e-4, 0.0)
    np.testing.assert_allclose(tw.tensions(drive), expect, rtol=1e-12)
    assert expect[0] > 1.0 and expect[1] == 0.0 and expect[3] == 0.0
    # Balance: the pulled tendon's tension holds the bend; the CC statics r F / kb within 5 %.
    net = expect[0] - expect[2]
    assert math.hypot(*tw.state()[:2]) == pytest.approx(
        WRIST.tendons.radius * net / WRIST.stiffness, rel=0.05
    )
    assert tw.tensions(Drive(tensions=(50.0, -1.0, 2.0, 3.0))) == [30.0, 0.0, 2.0, 3.0]


def test_tip_force_is_a_follower_load_of_time() -> None:
    seen: list[float] = []

    def push(t: float, u: np.ndarray) -> np.ndarray | None:
        seen.append(t)
        return np.array([0.5, 0.0, 0.0]) if 0.01 <= t < 0.02 else None

    tw = WristTwin(replace(WRIST, damping_ratio=0.5), twin_ideal())
    drive = Drive(tensions=(0.0,) * 4)
    for k in range(20):
        tw.step(k * 1e-3, 1e-3, drive, push)
    kicked = tw.state()
    assert seen == pytest.approx([k * 1e-3 for k in range(20)])
    assert kicked[0] > 1e-3 and abs(kicked[1]) < 1e-9  # a push along +x bends towards +x
    for k in range(20, 400):
        tw.step(k * 1e-3, 1e-3, drive, push)
    assert np.all(tw.data.xfrc_applied == 0.0)  # the push ends
    assert math.hypot(*tw.state()[:2]) < 0.5 * math.hypot(*kicked[:2])


def _open_loop_move(tw: WristTwin, duration: float = 2.0) -> np.ndarray:
    """alpha [rad] every 1 ms of the 35 deg move's CC feedforward on the simulator's steppers."""
    from softwrist.model.dynamics import actuation_matrix
    from softwrist.simulation.rig import ActuationSettings, StepperBank

    p = tw.params
    ref = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)
    b = actuation_matrix(p)
    alpha = ref(np.arange(0.0, duration, 1e-3))[0]
    force = np.outer(p.stiffness * alpha / (2 * b[0, 2]), [0.0, 0.0, 1.0, 1.0])
    bank = StepperBank(ActuationSettings(mode="stepper"), p.tendons.count)
    out = []
    for k, row in enumerate(np.outer(alpha, b[0]) + force / K_T):
        bank.command(row)
        bank.advance(1e-3)
        tw.step(k * 1e-3, 1e-3, bank.drive)
        out.append(math.hypot(*tw.state()[:2]))
    return np.asarray(out)


@pytest.mark.parametrize("settings", [TwinSettings(), twin_paper_rig()], ids=["default", "paper"])
def test_the_automatic_step_and_friction_period_follow_a_fine_step(settings: TwinSettings) -> None:
    # The damped wrist's automatic 5e-4 s step and the 5 ms friction update against 2.5e-5 s
    # and an update every step: measured 3.1e-4 rad (default), 2.5e-4 (paper-rig) at most.
    p = replace(WRIST, damping_ratio=0.05)
    fast = WristTwin(p, settings)
    assert fast.dt == 5e-4
    fine = WristTwin(p, replace(settings, timestep=2.5e-5), friction_period=2.5e-5)
    np.testing.assert_allclose(_open_loop_move(fast), _open_loop_move(fine), rtol=0, atol=5e-4)


def _move(plant: Plant) -> tuple[float, float, float]:
    rig = rig_preset(0)
    ref = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)
    ctrl = make_controller("robust", WRIST, 0.0, rig)
    r = simulate_rig(plant, ctrl, LinePath(ref, 0.0), rig, 2.5)
    m = compute_metrics(r)
    return m.rmse_rad, float(np.mean(r.alpha[r.t >= 2.0])), m.peak_tension_N


def test_the_default_design_tracks_the_35_degree_move_on_the_twin_as_on_the_cc_plant() -> None:
    # The rig (steppers, 30 Hz camera with latency and noise): the twin-ideal chain and the CC
    # wrist are two physics of one wrist; the design tracks both. Measured (2.5 s): RMSE
    # 9.1e-4 rad on the twin, 1.0e-3 on the CC plant; final angle within 1e-3 rad.
    twin = _move(WristTwin(WRIST, twin_ideal()))
    cc = _move(CCPlant(WRIST))
    target = math.radians(35.0)
    for rmse, final, peak in (twin, cc):
        assert rmse < 2e-3
        assert final == pytest.approx(target, abs=3e-3)
        assert 5.0 < peak < WRIST.tendons.tension_max
    assert twin[0] == pytest.approx(cc[0], rel=0.3)
    assert twin[1] == pytest.approx(cc[1], abs=2e-3)


def _feedforward(p: WristParams, duration: float) -> np.ndarray:
    """Motor targets [m] every 1 ms of the 35 deg move's CC statics (as _open_loop_move)."""
    from softwrist.model.dynamics import actuation_matrix

    ref = Reference(kind="quintic", target=math.radians(35.0), duration=1.3)
    b = actuation_matrix(p)
    alpha = ref(np.arange(0.0, duration, 1e-3))[0]
    force = np.outer(p.stiffness * alpha / (2 * b[0, 2]), [0.0, 0.0, 1.0, 1.0])
    return np.asarray(np.outer(alpha, b[0]) + force / K_T)


@pytest.mark.parametrize(("dt", "every"), [(1e-3, 1), (5e-4, 2), (5e-4, 7)])
def test_many_steps_are_the_steps_of_the_rig_simulator_to_the_last_bit(
    dt: float, every: int
) -> None:
    # step_many (the MultiStepPlant call of simulate_rig) against the simulator's own loop:
    # the bank's advance, then step on its drive, a step at a time; a new target every 1 ms,
    # the calls of `every` steps; default imperfections (friction updates inside the calls).
    from softwrist.simulation.rig import ActuationSettings, StepperBank
    from softwrist.simulation.rig_loop import MultiStepPlant

    p = replace(WRIST, damping_ratio=0.05)
    targets = _feedforward(p, 1.6)
    per_ms = round(1e-3 / dt)
    out = []
    for many in (False, True):
        tw = WristTwin(p, TwinSettings())
        assert isinstance(tw, MultiStepPlant)
        bank = StepperBank(ActuationSettings(mode="stepper"), p.tendons.count)
        k, n = 0, targets.shape[0] * per_ms
        while k < n:
            bank.command(targets[k // per_ms])
            m = min(every, n - k, per_ms - k % per_ms) if every < per_ms else min(every, n - k)
            if many:
                done, diverged = tw.step_many(k, m, dt, bank.drive, bank)
                assert (done, diverged) == (m, False)
            else:
                for j in range(k, k + m):
                    bank.advance(dt)
                    tw.step(j * dt, dt, bank.drive)
            k += m
        out.append((tw.joint_state, tw.state(), np.array(bank.motors()), tw.tension_now()))
    for a, b in zip(*out, strict=True):
        np.testing.assert_array_equal(a, b)
    assert math.hypot(*out[1][1][:2]) > math.radians(30.0)  # the move was made


def test_many_steps_stop_past_the_divergence_limit_and_end_a_held_push() -> None:
    # The wrist with the hand bent to 1.5 rad and swinging on at 2 rad/s a hinge passes pi / 2
    # (the divergence limit) within a few steps (11 ms): step_many stops at the first step past
    # it, one step after one that is not. A push held from a step before is let go (step_many
    # has no tip force), as step without one does.
    from softwrist.simulation.divergence import divergence

    def swinging() -> WristTwin:
        tw = WristTwin(replace(HAND, damping_ratio=0.05), twin_ideal())
        tw.data.qpos[0::2], tw.data.qvel[0::2] = 0.3, 2.0  # the y hinges
        return tw

    drive = Drive(tensions=(0.0,) * 4)
    tw = swinging()
    done, diverged = tw.step_many(0, 2000, 1e-3, drive)
    assert diverged and 1 < done < 100
    assert divergence(tw.state()) is not None
    tw = swinging()
    assert tw.step_many(0, done - 1, 1e-3, drive) == (done - 1, False)
    assert divergence(tw.state()) is None
    tw.reset()
    tw.step(0.0, 1e-3, drive, lambda t, u: np.array([1.0, 0.0, 0.0]))
    assert np.any(tw.data.xfrc_applied != 0.0)
    assert tw.step_many(1, 5, 1e-3, drive) == (5, False)
    assert np.all(tw.data.xfrc_applied == 0.0)
