"""The estimator's observability on a hold: what the linearised filter learns along the
directions a still pose cannot show (docs/estimation.md, What is not done).

Run:  .venv/bin/python benchmarks/bench_observability.py [--hold 60] [--seed 2] [--palm "palm up"]

At a still pose the filter's measurements (the tendon residual (2), the no-twist
pseudo-measurement, the accelerometer pair (3)) see ten static states, x = (dtheta (3), c_h (3),
c_b (3), m): six equations, so four directions of x are unobservable in truth, whatever the
hold's length (the gyro biases are held through the propagation and are left out). Among them
is the common-mode accelerometer-bias direction: both parts' biases tilted together
(``c_h = R^T c_b``, unseen by the pair) with the held mass moved to cancel the change of the
tendon channel's gravity. The measurement Jacobian J (6, 10) is taken by central differences
of the measurement model (the model's tendon residual, the rotation, the accelerometer pair),
independently of the filter's analytic Jacobians, once at the true state (true bend, held mass
and gravity) and at each of the filter's estimates over the hold. Over the hold's blocks k
(Phi = I on these states at rest), the information ``Lambda = sum_k J_k^T W J_k`` (W the
filter's measurement weights at rest) is compared along the true unobservable subspace N:
with the true Jacobians it is zero but for the truth's own ringing down after the move; with the filter's, it is what the filter
claims to learn about directions nothing shows. Prints the figures, the filter's posterior
standard deviation along the common-mode direction, and the hold's drift.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

import softwrist.control.proprioception as proprioception
from figures import print_table, sci
from softwrist.control.proprioception import ProprioceptiveEstimator, exp_so3, log_so3
from softwrist.io.config import load_wrist
from softwrist.model.params import PayloadParams
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.scoring import (
    FOREARMS,
    HELD_MASS,
    scenario_model,
    scenario_run,
)

#: The ten static states' columns in the filter's 25-state error (dtheta, c_h, c_b, m).
COLUMNS = proprioception._STATIC
S = proprioception._S


def measurement(
    est: ProprioceptiveEstimator, rot: np.ndarray, c_h: np.ndarray, c_b: np.ndarray, m: float,
    f_b: np.ndarray, x: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The six static measurements (6,) at rest: the tendon residual [N m] at zero rates, the
    twist [rad] and the hand accelerometer's predicted reading [m/s^2], for the socket reading
    ``f_b`` (3,) and the tendons' travel ``x`` (N_t,) [m]."""
    th = log_so3(rot)
    z = np.zeros(2)
    r, _, _ = est._load.residual(S @ th, z, z, x, est.k_t, c_b - f_b, m)
    return np.concatenate([r, [th[2]], rot.T @ (f_b - c_b) + c_h])


def jacobian(
    est: ProprioceptiveEstimator, rot: np.ndarray, c_h: np.ndarray, c_b: np.ndarray, m: float,
    f_b: np.ndarray, x: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """d measurement / d (dtheta, c_h, c_b, m) (6, 10) by central differences (dtheta the
    right error of the rotation, R = R_hat Exp(dtheta), as the filter's)."""
    cols = []
    for j in range(10):
        h = 1e-6 if j < 9 else 1e-5
        pair = []
        for sign in (1.0, -1.0):
            d = np.zeros(10)
            d[j] = sign * h
            pair.append(measurement(est, rot @ exp_so3(d[0:3]), c_h + d[3:6], c_b + d[6:9],
                                    m + d[9], f_b, x))  # fmt: skip
        cols.append((pair[0] - pair[1]) / (2 * h))
    return np.column_stack(cols)


def common_mode(null: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """The unit direction (10,) of ``null`` (10, k) closest to a common-mode accelerometer-bias
    tilt (c_h = R^T c_b, no rotation): the least-squares member of the subspace."""
    # residual of the constraint c_h - R^T c_b = 0 and dtheta = 0, minimised over the subspace
    a = np.zeros((6, 10))
    a[0:3, 0:3] = np.eye(3)
    a[3:6, 3:6] = np.eye(3)
    a[3:6, 6:9] = -rot.T
    _, _, vt = np.linalg.svd(a @ null)
    v = null @ vt[-1]
    return np.asarray(v / np.linalg.norm(v), dtype=float)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold", type=float, default=60.0, help="hold length [s]")
    ap.add_argument("--seed", type=int, default=2, help="seed of the sensors' errors")
    ap.add_argument("--palm", default="palm up", choices=list(FOREARMS))
    ap.add_argument("--every", type=int, default=10, help="blocks between Jacobians")
    ap.add_argument(
        "--unconstrained",
        action="store_true",
        help="the plain EKF update (the still pose's subspace not held out)",
    )
    args = ap.parse_args()
    if args.unconstrained:
        proprioception._STILL_BLOCKS = 1 << 62  # never still: the update as before
    model = scenario_model(replace(load_wrist(), payload=PayloadParams()), args.palm)
    run = scenario_run("hold", model, args.hold, SensorSet(seed=args.seed), args.palm)
    est = ProprioceptiveEstimator(model, run.steps_per_metre, run.k_t)
    b = est.block
    nb = run.t.size // b
    means = [a[: nb * b].reshape(nb, b, 3).mean(axis=1)
             for a in (run.hand_gyro, run.hand_accel, run.base_gyro, run.base_accel)]  # fmt: skip
    n = est.noise
    dt_b = b * est.dt
    bq = est._load.b * (est.k_t / est.spm)
    w = np.linalg.inv(np.diag(np.r_[0.0, 0.0, n.twist**2, [2 * n.accel_white**2 / dt_b
                                                          + n.accel_model**2] * 3])
                      + np.pad(bq @ bq.T / 12.0 + n.model_torque**2 * np.eye(2),
                               ((0, 4), (0, 4))))  # fmt: skip
    still_from = 4.0  # s: the move ends at 3 s, the ringing has died to the gyros' noise
    g_true = np.asarray(model.gravity, dtype=float)
    lam_true = np.zeros((10, 10))
    lam_filt = np.zeros((10, 10))
    null0 = None
    first = None
    drift: list[tuple[float, float, float, float]] = []
    for i in range(nb):
        k = (i + 1) * b - 1
        est.step(means[0][i], means[1][i], means[2][i], means[3][i], run.steps[k])
        if run.t[k] < still_from or i % args.every:
            continue
        x = run.steps[k] / run.steps_per_metre
        u = run.u[k]
        rot_true = exp_so3(np.array([-u[1], u[0], 0.0]))
        j_true = jacobian(est, rot_true, np.zeros(3), np.zeros(3), HELD_MASS, -g_true, x)
        j_filt = jacobian(est, est.rot, est.accel_bias, est.accel_bias_base, est.mass,
                          means[3][i], x)  # fmt: skip
        if null0 is None:
            _, sv, vt = np.linalg.svd(j_true)
            null0 = vt[6:].T  # the true static pose's unobservable subspace (10, 4)
            cm = common_mode(null0, rot_true)
            p = est.P[np.ix_(COLUMNS, COLUMNS)]
            first = (run.t[k], sv, float(np.sqrt(cm @ p @ cm)), est.mass)
        lam_true += j_true.T @ w @ j_true
        lam_filt += j_filt.T @ w @ j_filt
        p = est.P[np.ix_(COLUMNS, COLUMNS)]
        err = float(np.hypot(*(est.u - u)))
        drift.append((run.t[k], err, float(np.sqrt(cm @ p @ cm)), est.mass))
    assert null0 is not None and first is not None
    t0, sv, sd0, m0 = first
    obs = np.linalg.eigvalsh(lam_true)[-1]
    rows = [
        ["true Jacobian's singular values at the still pose", " ".join(sci(s) for s in sv)],
        ["largest information (true Jacobians, any direction)", sci(obs)],
        ["information along N, true Jacobians (max eigenvalue)",
         sci(np.linalg.eigvalsh(null0.T @ lam_true @ null0)[-1])],
        ["information along N, filter's Jacobians (max eigenvalue)",
         sci(np.linalg.eigvalsh(null0.T @ lam_filt @ null0)[-1])],
        ["information along the common mode, true Jacobians", sci(cm @ lam_true @ cm)],
        ["information along the common mode, filter's Jacobians", sci(cm @ lam_filt @ cm)],
        [f"filter's sd along the common mode at {t0:.0f} s", sci(sd0)],
        [f"filter's sd along the common mode at {drift[-1][0]:.0f} s", sci(drift[-1][2])],
        [f"held mass at {t0:.0f} s -> {drift[-1][0]:.0f} s (kg; true {HELD_MASS:g})",
         f"{m0:.3f} -> {drift[-1][3]:.3f}"],
        [f"bend error at {drift[0][0]:.0f} s -> {drift[-1][0]:.0f} s (rad)",
         f"{sci(drift[0][1])} -> {sci(drift[-1][1])}"],
        ["bend error's ramp over the hold (rad/s)",
         sci((drift[-1][1] - drift[0][1]) / (drift[-1][0] - drift[0][0]))],
    ]  # fmt: skip
    update = "plain EKF update" if args.unconstrained else "still subspace held out"
    print(f"hold {args.hold:g} s, seed {args.seed}, {args.palm}, {update}; Jacobians every "
          f"{args.every} blocks from {still_from:g} s")  # fmt: skip
    print_table(["figure", "value"], rows)


if __name__ == "__main__":
    main()
