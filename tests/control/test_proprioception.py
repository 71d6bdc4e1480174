"""Proprioceptive estimation against the constant-curvature plant's truth (docs/estimation.md).

The runs: the CC plant with gravity (forearm 45 degrees up, palm up or palm down), the hand and a
0.2 kg object picked up at 0.5 s, stepper-driven series-elastic tendons (whole microsteps), both
ICM-42688-P IMUs with their full error model and a fixed seed. The truth is the plant's own
state; the baselines are the Mahony pair and the step-count inverse.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from softwrist.control.proprioception import (
    ProprioceptiveEstimator,
    exp_so3,
    log_so3,
    quasi_static_bending,
)
from softwrist.errors import ConfigError
from softwrist.io.config import load_wrist
from softwrist.model.actuation import StepperConfig
from softwrist.model.dynamics import actuation_matrix
from softwrist.model.holdable import tensions_for
from softwrist.model.kinematics import rotation_from_curvature
from softwrist.model.params import PayloadParams
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.scoring import (
    FOREARMS,
    HELD_MASS,
    estimate_all,
    nees,
    scenario_model,
    scenario_run,
    score,
)

HAND = replace(load_wrist(), payload=PayloadParams())
#: The test's hold [s] (the move ends at 3 s); the 10-minute hold is the benchmark's.
HOLD, LAST = 30.0, 20.0
MODEL = scenario_model(HAND)
MODELS = {palm: scenario_model(HAND, palm) for palm in FOREARMS}


@pytest.fixture(scope="module", params=list(FOREARMS))
def still_move(request):  # type: ignore[no-untyped-def]
    model = MODELS[request.param]
    run = scenario_run("move", model, 5.0, SensorSet(seed=4), request.param, walking=False)
    return run, *estimate_all(run, model)


@pytest.fixture(scope="module")
def circle():  # type: ignore[no-untyped-def]
    run = scenario_run("circle", MODEL, 8.0, SensorSet(seed=2), walking=False)
    return run, *estimate_all(run, MODEL)


@pytest.fixture(scope="module", params=list(FOREARMS))
def hold(request):  # type: ignore[no-untyped-def]
    model = MODELS[request.param]
    run = scenario_run("hold", model, HOLD, SensorSet(seed=3), request.param)
    return run, *estimate_all(run, model)


def test_rotation_vector_is_the_constant_curvature_map() -> None:
    # theta = (-uy, ux, 0) gives the model's own R(u) (kinematics.py), and back
    for ux, uy in ((0.3, -0.2), (1e-9, 2e-9), (-0.9, 0.4)):
        r = exp_so3(np.array([-uy, ux, 0.0]))
        np.testing.assert_allclose(r, rotation_from_curvature(ux, uy), atol=1e-12)
        np.testing.assert_allclose(log_so3(r), [-uy, ux, 0.0], atol=1e-9)


def test_step_count_inverse_recovers_a_static_pose_to_the_step() -> None:
    # the travel that holds u statically, from the tensions of the holdable set's LP (an
    # independent solver), quantised to microsteps: the inverse finds u to a step's worth
    cfg = StepperConfig()
    k_t, spm = 2000.0, cfg.steps_per_metre
    for alpha, gamma in ((0.5, 0.3), (0.2, -2.0)):
        u = alpha * np.array([math.cos(gamma), math.sin(gamma)])
        f = tensions_for(MODEL, alpha, gamma, 2.0)
        assert f is not None
        steps = np.rint((actuation_matrix(MODEL).T @ u + f / k_t) * spm)
        u_hat = quasi_static_bending(MODEL, steps, spm, k_t)
        # one step is 1.6e-5 m; (kb + k_t B B^T) ~ 1 N m/rad turns it into ~5e-4 rad
        assert np.max(np.abs(u_hat - u)) < 1e-3


def _assert_tracks(recorded, rms: float, peak: float) -> None:  # type: ignore[no-untyped-def]
    """The estimator's alpha error RMS and peak [rad] below ``rms`` and ``peak``, gamma within
    1.5 degrees RMS where alpha > 0.2 rad, and half the RMS of either baseline or less."""
    run, index, est, _ = recorded
    s = {m: score(u, run.u[index]) for m, u in est.items()}
    e = s["estimator"]
    print(f"rms {e.alpha_rms:.2e} max {e.alpha_max:.2e} gamma {math.degrees(e.gamma_rms):.2f}")
    assert e.alpha_rms < rms
    assert e.alpha_max < peak
    assert math.degrees(e.gamma_rms) < 1.5
    assert e.alpha_rms < 0.5 * min(s["steps"].alpha_rms, s["mahony"].alpha_rms)


def test_circle_tracks_alpha_and_gamma(circle) -> None:  # type: ignore[no-untyped-def]
    # loose bounds: the circle's numbers on the still and the walking forearm are
    # benchmarks/bench_estimation.py's (docs/estimation.md)
    _assert_tracks(circle, rms=1e-2, peak=2.5e-2)


def test_hold_beats_the_mahony_pair(hold) -> None:  # type: ignore[no-untyped-def]
    # the Mahony pair's rotation about gravity integrates its gyros' biases; the estimator's
    # is held by the tendon channel
    run, index, est, _ = hold
    e, m = score(est["estimator"], run.u[index]), score(est["mahony"], run.u[index])
    print(f"hold final {e.final:.2e} mahony {m.final:.2e}")
    assert e.final < 1e-2
    assert m.final > 3 * e.final


def test_hold_does_not_drift(hold) -> None:  # type: ignore[no-untyped-def]
    # a hold in each forearm convention, the bias random walks on, against the plant's truth.
    # The bound is 3e-3 rad at the end of 10 minutes; what may move the estimate at
    # rest is a random walk (the sensors' biases, the held mass), which moves as sqrt(time),
    # so an estimate that keeps within 3e-3 over 600 s moves by no more than
    # 3e-3 sqrt(LAST / 600) (5.5e-4 rad) over the last LAST seconds: the error's change there
    # is held to that, and the error at the end to the 3e-3. (Without the still pose's
    # unobservable subspace held out of the update the estimate ramped along it, 9.5e-4 rad
    # over these 20 s on seed 2 palm up: benchmarks/bench_observability.py.)
    run, index, est, _ = hold
    e = score(est["estimator"], run.u[index])
    late = run.t[index] > run.t[index[-1]] - LAST
    err = est["estimator"][late] - run.u[index][late]
    moved = float(np.max(np.hypot(*(err - err[0]).T)))
    print(f"hold final {e.final:.2e} moved {moved:.2e}")
    assert e.final < 3e-3
    assert moved < 3e-3 * math.sqrt(LAST / 600.0)


def test_both_forearm_conventions_track_the_move(still_move) -> None:  # type: ignore[no-untyped-def]
    # the same move with gravity mirrored across the bending plane (palm up: towards
    # extension; palm down: towards flexion): the estimator tracks both and beats both
    # baselines in both, within the targets (2.5e-3 rad RMS, 1e-2 rad at most, gamma
    # within 1.5 degrees RMS where alpha > 0.2 rad)
    _assert_tracks(still_move, rms=2.5e-3, peak=1e-2)


def test_the_filter_is_consistent_on_the_move(still_move) -> None:  # type: ignore[no-untyped-def]
    # NEES of u against the plant's truth: chi-square with 2 degrees of freedom for a
    # consistent filter (mean 2). The band allows the filter to be up to 3x overconfident in
    # variance and 8x underconfident (docs/estimation.md gives the measured means): the
    # accelerometer biases' prior (0.3 m/s^2) is wider than the part's zero-g tolerance
    # (+-20 mg, an sd of 0.11 m/s^2), which keeps the filter cautious at rest before the move;
    # a filter that believed its own tilt to the accelerometers' white noise would be far
    # outside the band
    run, index, _, track = still_move
    q = nees(track, run.u[index])
    print(f"NEES mean {np.mean(q):.2f} median {np.median(q):.2f} p99 {np.quantile(q, 0.99):.1f}")
    assert 0.25 < np.mean(q) < 6.0
    # and the filter's standard deviation of u is of the size of its error
    sd = np.sqrt(np.trace(track.u_cov, axis1=1, axis2=2))
    err = np.hypot(*(track.u - run.u[index]).T)
    assert 0.3 < np.sqrt(np.mean(err**2)) / np.sqrt(np.mean(sd**2)) < 3.0


def test_the_held_mass_is_estimated(still_move) -> None:  # type: ignore[no-untyped-def]
    run, track = still_move[0], still_move[3]
    t = run.t[track.index]
    assert abs(np.mean(track.mass[t < 0.45])) < 0.02  # empty hand
    assert abs(np.mean(track.mass[t > 4.0]) - HELD_MASS) < 0.04


def test_bad_records_are_one_line_errors() -> None:
    est = ProprioceptiveEstimator(MODEL, 1e5, 2000.0)
    z = np.zeros((10, 3))
    with pytest.raises(ConfigError, match="same number of samples"):
        est.run(z, z, z[:5], z, np.zeros((10, 4)))
    with pytest.raises(ConfigError, match="block"):
        ProprioceptiveEstimator(MODEL, 1e5, 2000.0, block=0)
    with pytest.raises(ConfigError, match="hand"):
        ProprioceptiveEstimator(replace(MODEL, payload=None), 1e5, 2000.0)


def test_the_gravity_it_loads_the_model_with_is_the_forearms() -> None:
    # the de-biased socket accelerometer against the still forearm's gravity (model.holdable's
    # forearm_gravity through scenario_model), palm down: within the part's zero-g offset and
    # gain errors
    model = MODELS["palm down"]
    run = scenario_run("move", model, 1.0, SensorSet(seed=6), "palm down", walking=False)
    est = ProprioceptiveEstimator(model, run.steps_per_metre, run.k_t)
    est.run(run.hand_gyro, run.hand_accel, run.base_gyro, run.base_accel, run.steps)
    g = np.asarray(model.gravity)
    assert est.gravity.shape == (3,)
    assert np.linalg.norm(est.gravity - g) < 0.4
