"""Proprioceptive estimation: the wrist's bending, its rate and the held load from the onboard
IMUs and the motor step counts, with no camera (docs/estimation.md).

An error-state (multiplicative) extended Kalman filter on the relative rotation R of the hand
(top disc) against the socket (base), R = Exp(theta), theta = (-uy, ux, 0) on the
constant-curvature wrist. Its error state, 25 components::

    dx = [dtheta (3), b_h (3), b_b (3), c_h (3), c_b (3), m (1), E_h (9)]

dtheta the right error of R (R = R_hat Exp(dtheta)), b_h and b_b the gyro biases of the hand
and socket IMUs [rad/s], c_h and c_b their accelerometer biases [m/s^2], m the held object's
mass [kg], E_h the hand gyro's scale and cross-axis error (its gain is I + E_h, row-major) [-].

* **Propagation**, once per block of ``block`` samples on their means: the relative rate in the
  hand frame ``w = (I - E_h)(g_h - b_h) - R^T (g_b - b_b)`` turns R by Exp(w block dt); the
  covariance follows ``dtheta' = -([w]x + [R^T w_b]x) dtheta - b_h + R^T b_b - dE_h w_h`` with
  the gyros' white noise, the biases' random walks and the mass's random walk (the gain error is
  a constant of the part: a move of the hand by an angle a leaves ``E_h a`` in R, which the
  tendon channel and the accelerometers then correct, and so learn E_h); the accelerometer
  biases also walk with the change of their specific force (their scale and cross-axis errors).
* **Tendon kinematics and the model's load**: the step counts give each tendon's travel x_i;
  the series-elastic tendon ``T_i = k_t max(x_i - b_i . u, 0)`` and the equation of motion give
  the residual ``r = B T(x, u) - (M u'' + c(u, u') + kb u + beta u' + grad V(u; g, m))``, zero
  up to the step quantisation (``k_t^2 B B^T / (12 s^2)``) and an unmodelled load
  ``model_torque``, plus the inertial term's error (u'' lags the step counts by about a block:
  ``M (u''_k - u''_(k-1))``). M and grad V carry the held mass (a point mass at the hand's centre of
  mass, :func:`~softwrist.model.params.with_held_object`, linear in it); u'' is the difference
  of successive block rates; g is minus the socket's de-biased specific force, so the load
  follows the forearm's orientation. This anchors u absolutely, given m.
* **No twist**: the constant-curvature map has theta_z = 0, a pseudo-measurement of standard
  deviation ``twist``.
* **Both accelerometers** (block means): ``f_h - c_h = R^T (f_b - c_b)`` up to the hand's own
  acceleration; the noise grows with the estimated ``L (|u''| + |u'|^2)`` (L the wrist's
  length), so fast motion is trusted less.
* **A load change** (an object picked up or put down): when the tendon residual's normalised
  innovation squared exceeds ``load_change_nis``, the mass's variance is raised.
* **At rest, the unobservable subspace is held out** (an observability-constrained update):
  after ``_STILL_BLOCKS`` blocks at rest (the relative rate within the gyros' noise, neither
  accelerometer moved past its gate) the null space of the static columns (dtheta, c_h, c_b,
  m) of the measurement Jacobian at that first estimate is projected out of the Jacobian's
  rows until the wrist moves, so the update cannot learn along what a still pose does not
  show as its estimate moves (without it a hold ramped along the common-mode accelerometer
  bias, ``c_h = R^T c_b`` with the held mass).

The rates u' come from the de-biased relative gyro rate, ``theta' = Jr(theta)^-1 w``. The
filter takes plain arrays (the control layer does not know the simulated sensors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.model.compiled import CompiledWrist
from softwrist.model.dynamics import actuation_matrix, gravity_matrix
from softwrist.model.params import WristParams, check_int, check_range, with_held_object

__all__ = [
    "EstimateTrack",
    "ProprioceptionNoise",
    "ProprioceptiveEstimator",
    "exp_so3",
    "jr_inv",
    "log_so3",
    "quasi_static_bending",
]

FloatArray = NDArray[np.float64]
_N = 25
_TH, _BH, _BB, _CH, _CB, _M = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12),
                                slice(12, 15), 15)  # fmt: skip
_GH = slice(16, 25)
#: The states a still pose's measurements see: dtheta, c_h, c_b, m (10 of the 25).
_STATIC = np.r_[0:3, 9:15, 15]


def _skew(v: FloatArray) -> FloatArray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def exp_so3(v: ArrayLike) -> FloatArray:
    """Rotation matrix (3, 3) of the rotation vector ``v`` (3,) [rad] (Rodrigues)."""
    w = np.asarray(v, dtype=float)
    a = math.sqrt(float(w @ w))
    k = _skew(w)
    if a < 1e-8:
        return np.eye(3) + k + 0.5 * k @ k
    return np.eye(3) + math.sin(a) / a * k + (1.0 - math.cos(a)) / (a * a) * k @ k


def log_so3(r: ArrayLike) -> FloatArray:
    """Rotation vector (3,) [rad] of a rotation matrix (3, 3) with angle below pi."""
    m = np.asarray(r, dtype=float)
    c = max(-1.0, min(1.0, 0.5 * (float(np.trace(m)) - 1.0)))
    a = math.acos(c)
    v = 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return v if a < 1e-8 else v * (a / math.sin(a))


def jr_inv(th: FloatArray) -> FloatArray:
    """Inverse right Jacobian of SO(3) at ``th`` (3,): d Log(Exp(th) Exp(d)) / dd."""
    a = math.sqrt(float(th @ th))
    k = _skew(th)
    if a < 1e-6:
        return np.eye(3) + 0.5 * k + (k @ k) / 12.0
    coef = 1.0 / (a * a) - (1.0 + math.cos(a)) / (2.0 * a * math.sin(a))
    return np.eye(3) + 0.5 * k + coef * (k @ k)


#: theta = S^T u-ish: u = (theta_y, -theta_x) = S theta.
_S = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Blocks at rest in a row before the still pose's unobservable subspace is held.
_STILL_BLOCKS = 50


@dataclass(frozen=True)
class ProprioceptionNoise:
    """The filter's noise model (docs/estimation.md); the defaults fit the ICM-42688-P.

    Attributes
    ----------
    gyro_white : float
        Gyro white-noise density [rad/s/sqrt(Hz)], each IMU.
    gyro_bias_walk : float
        Gyro bias random walk [rad/s/sqrt(s)] (the instability folded in).
    accel_white : float
        Accelerometer white-noise density [m/s^2/sqrt(Hz)], each IMU.
    accel_bias_walk : float
        Accelerometer bias random walk [m/s^2/sqrt(s)].
    accel_model : float
        Standard deviation of what the accelerometer pair cannot explain otherwise, per
        correction [m/s^2]. Small: the parts' scale and cross-axis errors are not white; at a
        fixed specific force they are a constant, which the bias states hold (``accel_gain``).
    accel_gain : float
        RMS of a row of an accelerometer's scale and cross-axis error [-]: the bias states
        walk by ``accel_gain |f - f_ref|`` once f has moved from f_ref (where they last
        walked) by more than the block means' white noise explains, the part of the gain error's
        constant that a change of the specific force f moves.
    mass_walk : float
        Random walk of the held mass [kg/sqrt(s)]. Small: a held object does not change but
        at a load change, which the innovation test catches (``load_change_nis``); a larger
        walk lets the mass trade off with the accelerometer biases on a long hold, and drift.
    model_torque : float
        Unmodelled generalised force in the tendon residual [N m].
    twist : float
        Standard deviation of the no-twist pseudo-measurement [rad]. Loose on purpose: held to
        2e-3 rad it pushed the sensors' errors into the bending plane (on a 60 s hold the gamma
        error was four times as large).
    load_change_nis : float
        Normalised innovation squared of the tendon residual (2 degrees of freedom) above which
        the load is taken to have changed.
    load_change_mass : float
        Standard deviation added to the held mass then [kg].
    gyro_bias0, accel_bias0, mass0, angle0 : float
        Initial standard deviations: gyro bias [rad/s], accelerometer bias [m/s^2], held mass
        [kg], relative rotation [rad].
    gyro_scale, gyro_cross_axis : float
        Initial standard deviations of the hand gyro's gain error E_h [-]: its diagonal (the
        sensitivity error) and its off-diagonal (the cross-axis sensitivity). The defaults are
        the ICM-42688-P's tolerances (+-0.5 %, +-1.25 %) as uniform distributions, half-width
        over sqrt(3).
    """

    gyro_white: float = 4.9e-5
    gyro_bias_walk: float = 3e-5
    accel_white: float = 6.9e-4
    accel_bias_walk: float = 1.5e-4
    accel_model: float = 0.02
    accel_gain: float = 0.01
    mass_walk: float = 1e-4
    model_torque: float = 2e-3
    twist: float = 0.05
    load_change_nis: float = 50.0
    load_change_mass: float = 0.3
    gyro_bias0: float = 5e-3
    accel_bias0: float = 0.3
    mass0: float = 0.01
    angle0: float = 0.05
    gyro_scale: float = 0.005 / math.sqrt(3.0)
    gyro_cross_axis: float = 0.0125 / math.sqrt(3.0)

    def __post_init__(self) -> None:
        for name, v in self.__dict__.items():
            check_range(f"noise.{name}", v, 0.0, 1e4, low_open=True)


@dataclass(frozen=True)
class EstimateTrack:
    """A batch run of the filter: its estimate after each of nb blocks.

    Attributes
    ----------
    index : ndarray of int, shape (nb,)
        The sample each estimate holds at (the last of its block).
    u, ud : ndarray, shape (n, 2)
        Estimated bending [rad] and rate [rad/s].
    twist : ndarray, shape (n,)
        Estimated theta_z, the rotation about the hand's axis [rad].
    mass : ndarray, shape (n,)
        Estimated held mass [kg].
    u_cov : ndarray, shape (n, 2, 2)
        The filter's covariance of u [rad^2] (:attr:`ProprioceptiveEstimator.u_covariance`).
    """

    index: NDArray[np.int64]
    u: FloatArray
    ud: FloatArray
    twist: FloatArray
    mass: FloatArray
    u_cov: FloatArray


class _Load:
    """The model's generalised forces: inertia, elastic, damping and gravity, m-linear."""

    def __init__(self, model: WristParams) -> None:
        if model.payload is None:
            raise ConfigError("the estimator needs the wrist's hand (wrist.payload)")
        heavy = with_held_object(model, 1.0)
        self.fast, self.fast1 = CompiledWrist(model), CompiledWrist(heavy)
        self.b = actuation_matrix(model)
        self._model, self._heavy = model, heavy
        self._memo: dict[tuple[float, float], tuple[FloatArray, FloatArray]] = {}

    def _gravity_matrices(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """G(u) (2, 3) of the model and its change per kg held (grad V = G g, linear in m);
        memoised for the few poses of one correction."""
        key = (float(u[0]), float(u[1]))
        if key not in self._memo:
            if len(self._memo) > 8:
                self._memo.clear()
            g0 = gravity_matrix(self._model, u)
            self._memo[key] = (g0, gravity_matrix(self._heavy, u) - g0)
        return self._memo[key]

    def gravity(self, u: FloatArray, g: FloatArray) -> tuple[FloatArray, FloatArray]:
        """grad V(u; g) of the model and its derivative in the held mass, each (2,) [N m]."""
        g0, dg = self._gravity_matrices(u)
        return np.asarray(g0 @ g, dtype=float), np.asarray(dg @ g, dtype=float)

    def gravity_jacobian(self, u: FloatArray, m: float) -> FloatArray:
        """d r / d c_b (2, 3) [m s^2]: the residual's change with the socket accelerometer's bias
        c_b, through g = -(f_b - c_b) (r has -grad V, linear in g)."""
        g0, dg = self._gravity_matrices(u)
        return np.asarray(-(g0 + m * dg), dtype=float)

    def inertial_change(self, u: FloatArray, dudd: FloatArray, m: float) -> FloatArray:
        """M(u; m) dudd (2,) [N m]: the inertial force of a change ``dudd`` of u'' [rad/s^2]."""
        state = (u[0], u[1], 0.0, 0.0, dudd[0], dudd[1])
        q0 = np.asarray(self.fast.inverse_dynamics(*state))
        q1 = np.asarray(self.fast1.inverse_dynamics(*state))
        z = (u[0], u[1], 0.0, 0.0, 0.0, 0.0)
        s0 = np.asarray(self.fast.inverse_dynamics(*z))
        s1 = np.asarray(self.fast1.inverse_dynamics(*z))
        return np.asarray((q0 - s0) + m * ((q1 - s1) - (q0 - s0)), dtype=float)

    def residual(
        self, u: FloatArray, ud: FloatArray, udd: FloatArray, x: FloatArray, k_t: float,
        g: FloatArray, m: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
        """r (2,) [N m], dr/du (2, 2) and dr/dm (2,) of the tendon residual (module docstring)."""

        def r_of(uu: FloatArray) -> tuple[FloatArray, FloatArray]:
            stretch = x - self.b.T @ uu
            t = k_t * np.maximum(stretch, 0.0)
            state = (uu[0], uu[1], ud[0], ud[1], udd[0], udd[1])
            q0 = np.asarray(self.fast.inverse_dynamics(*state))
            dq = np.asarray(self.fast1.inverse_dynamics(*state)) - q0
            g0, dg = self.gravity(uu, g)
            return self.b @ t - q0 - g0 - m * (dq + dg), dq + dg

        r, dg = r_of(u)
        h = 1e-6
        jac = np.column_stack([(r_of(u + h * e)[0] - r) / h for e in np.eye(2)])
        return r, jac, -dg


def quasi_static_bending(
    model: WristParams,
    steps: ArrayLike,
    steps_per_metre: float,
    k_t: float,
    gravity: ArrayLike | None = None,
    u0: ArrayLike | None = None,
) -> FloatArray:
    """The constant-curvature inverse of the step counts alone: the u (2,) [rad] at which the
    tendons' travel ``steps / s`` holds the model's wrist statically (no held object), solved
    by Newton's method from ``u0`` (default straight). ``gravity`` [m/s^2] (3,) defaults to
    the model's."""
    load = _Load(model)
    g = np.asarray(model.gravity if gravity is None else gravity, dtype=float)
    if not model.gravity_on and gravity is None:
        g = np.zeros(3)
    x = np.asarray(steps, dtype=float) / steps_per_metre
    u = np.zeros(2) if u0 is None else np.asarray(u0, dtype=float).copy()
    z = np.zeros(2)
    for _ in range(20):
        r, jac, _ = load.residual(u, z, z, x, k_t, g, 0.0)
        du = np.linalg.solve(jac, -r)
        u = u + du
        if float(np.max(np.abs(du))) < 1e-10:
            break
    return u


class ProprioceptiveEstimator:
    """The error-state Kalman filter of the module docstring.

    Parameters
    ----------
    model : WristParams
        The wrist as the controller knows it (with its hand; a held object is estimated).
    steps_per_metre : float
        Microsteps per metre of tendon travel.
    k_t : float
        Tendon stiffness [N/m].
    dt : float
        IMU sample period [s].
    block : int
        Samples per correction (the covariance and corrections run at ``1 / (block dt)``).
    noise : ProprioceptionNoise, optional
        The noise model.
    """

    def __init__(
        self,
        model: WristParams,
        steps_per_metre: float,
        k_t: float,
        dt: float = 1e-3,
        block: int = 10,
        noise: ProprioceptionNoise | None = None,
    ) -> None:
        check_range("estimator.dt", dt, 0.0, 0.1, low_open=True, unit="s")
        check_int("estimator.block", block, 1, 1000)
        check_range("estimator.steps_per_metre", steps_per_metre, 0.0, 1e9, low_open=True)
        check_range("estimator.k_t", k_t, 0.0, 1e9, low_open=True, unit="N/m")
        self.model, self.spm, self.k_t, self.dt, self.block = model, steps_per_metre, k_t, dt, block
        self.noise = noise or ProprioceptionNoise()
        self._load = _Load(model)
        self._started = False
        self.rot = np.eye(3)
        self.bias_h = np.zeros(3)
        self.bias_b = np.zeros(3)
        self.accel_bias = np.zeros(3)
        self.accel_bias_base = np.zeros(3)
        self.mass = 0.0
        self.load_changes = 0
        n = self.noise
        gain0 = np.full((3, 3), n.gyro_cross_axis**2)
        np.fill_diagonal(gain0, n.gyro_scale**2)
        self.P = np.diag(
            [n.angle0**2] * 3 + [n.gyro_bias0**2] * 6 + [n.accel_bias0**2] * 6 + [n.mass0**2]
            + list(gain0.ravel())
        )  # fmt: skip
        self.gyro_gain = np.zeros((3, 3))
        self.ud = np.zeros(2)
        self._udd = np.zeros(2)
        self._f_ref: list[FloatArray] | None = None
        self._gravity = np.zeros(3)
        self._sum = np.zeros(12)  # g_h, f_h, g_b, f_b summed over the block
        self._still = 0  # blocks at rest in a row
        self._null: FloatArray | None = None  # the still pose's unobservable subspace (25, 4)
        self._count = 0

    @property
    def theta(self) -> FloatArray:
        """The relative rotation vector (3,) [rad]."""
        return log_so3(self.rot)

    @property
    def u(self) -> FloatArray:
        """Estimated bending (ux, uy) (2,) [rad]."""
        return np.asarray(_S @ self.theta, dtype=float)

    @property
    def gravity(self) -> FloatArray:
        """Gravity less the socket's acceleration, in the socket frame (3,) [m/s^2], at the
        last correction: minus the socket accelerometer's block mean less its estimated bias
        (what the tendon channel loads the model with)."""
        return self._gravity.copy()

    @property
    def u_covariance(self) -> FloatArray:
        """The filter's covariance of u (2, 2) [rad^2]: P's rotation block through
        du = S Jr(theta)^-1 dtheta."""
        h = _S @ jr_inv(self.theta)
        return np.asarray(h @ self.P[_TH, _TH] @ h.T, dtype=float)

    def _start(self, acc_b: FloatArray, steps: FloatArray) -> None:
        u = quasi_static_bending(self.model, steps, self.spm, self.k_t, gravity=-acc_b)
        self.rot = exp_so3(np.array([-u[1], u[0], 0.0]))
        self._started = True

    def update(
        self,
        gyro_hand: ArrayLike,
        accel_hand: ArrayLike,
        gyro_base: ArrayLike,
        accel_base: ArrayLike,
        steps: ArrayLike,
    ) -> bool:
        """One IMU sample: gyros (3,) [rad/s], accelerometers (3,) [m/s^2] in each IMU's frame,
        and the motors' step counts (N_t,) [microsteps] at the same instant. The samples are
        summed; every ``block`` samples the filter steps on their means and the latest step
        counts (:meth:`step`), and True is returned."""
        self._sum += np.concatenate(
            [np.asarray(v, dtype=float) for v in (gyro_hand, accel_hand, gyro_base, accel_base)]
        )
        self._count += 1
        if self._count < self.block:
            return False
        mean = self._sum / self._count
        self._sum[:] = 0.0
        self._count = 0
        self.step(mean[0:3], mean[3:6], mean[6:9], mean[9:12], steps)
        return True

    def step(
        self,
        gyro_hand: ArrayLike,
        accel_hand: ArrayLike,
        gyro_base: ArrayLike,
        accel_base: ArrayLike,
        steps: ArrayLike,
    ) -> None:
        """One filter step over a block of ``block`` samples: their mean gyro rates (3,)
        [rad/s] and specific forces (3,) [m/s^2], and the step counts (N_t,) at its end. The
        rotation turns by Exp(w block dt) for the block's mean relative rate w (the coning
        error of a wrist's rates over 10 ms is far below the gyros' noise)."""
        gh, fh, gb, fb = (
            np.asarray(v, dtype=float) for v in (gyro_hand, accel_hand, gyro_base, accel_base)
        )
        st = np.asarray(steps, dtype=float)
        fb = fb - self.accel_bias_base
        self._gravity = -fb
        if not self._started:
            self._start(fb, st)
        n, dt_b = self.noise, self.block * self.dt
        wb = gb - self.bias_b
        wh = gh - self.bias_h
        wh = wh - self.gyro_gain @ wh
        w = wh - self.rot.T @ wb
        self.rot = self.rot @ exp_so3(w * dt_b)
        rt = self.rot.T
        # propagate the covariance over the block
        f = np.zeros((_N, _N))
        f[_TH, _TH] = -_skew(w) - _skew(rt @ wb)
        f[_TH, _BH] = -np.eye(3)
        f[_TH, _BB] = rt
        f[_TH, _GH] = -np.kron(np.eye(3), wh)
        phi = np.eye(_N) + f * dt_b
        q = np.zeros(_N)
        q[_TH] = 2 * n.gyro_white**2 * dt_b
        q[3:9] = n.gyro_bias_walk**2 * dt_b
        q[9:15] = n.accel_bias_walk**2 * dt_b
        q[_M] = n.mass_walk**2 * dt_b
        # the gain errors' share of the bias moves with the specific force f, once f has moved
        # from where the bias last walked by more than a block mean's white noise explains
        # (5 sd of the difference of two block means): at rest the bias walks by its own walk
        gate = 5.0 * math.sqrt(2.0) * n.accel_white / math.sqrt(dt_b)
        if self._f_ref is None:
            self._f_ref = [fh.copy(), fb.copy()]
        rest = float(np.linalg.norm(w)) < 5.0 * math.sqrt(2.0) * n.gyro_white / math.sqrt(dt_b)
        for i, (f_now, block) in enumerate(((fh, _CH), (fb, _CB))):
            moved = float(np.linalg.norm(f_now - self._f_ref[i]))
            if moved > gate:
                q[block] += (n.accel_gain * moved) ** 2
                self._f_ref[i] = f_now.copy()
                rest = False
        self._still = self._still + 1 if rest else 0
        if not rest:
            self._null = None
        self.P = phi @ self.P @ phi.T + np.diag(q)
        # rates
        th = log_so3(self.rot)
        jinv = jr_inv(th)
        ud = _S @ (jinv @ w)
        udd_prev = self._udd
        self._udd = (ud - self.ud) / dt_b
        self.ud = ud
        u = _S @ th
        # stacked measurements: tendon residual (2), no twist (1), accelerometers (3)
        r, dr_du, dr_dm = self._load.residual(
            u, ud, self._udd, st / self.spm, self.k_t, -fb, self.mass
        )
        h = np.zeros((6, _N))
        innov = np.zeros(6)
        rr = np.zeros((6, 6))
        h[0:2, _TH] = dr_du @ _S @ jinv
        h[0:2, _M] = dr_dm
        h[0:2, _CB] = self._load.gravity_jacobian(u, self.mass)
        innov[0:2] = -r
        bq = self._load.b * (self.k_t / self.spm)
        # the inertial term's error: u'' is a block's difference of mean rates, off the step
        # counts' instant by about a block, so it errs by about one block's change of u''
        lag = self._load.inertial_change(u, self._udd - udd_prev, self.mass)
        rr[0:2, 0:2] = bq @ bq.T / 12.0 + (n.model_torque**2 + float(lag @ lag)) * np.eye(2)
        h[2, _TH] = jinv[2]
        innov[2] = -th[2]
        rr[2, 2] = n.twist**2
        h[3:6, _TH] = _skew(rt @ fb)
        h[3:6, _CH] = np.eye(3)
        h[3:6, _CB] = -rt
        innov[3:6] = fh - (rt @ fb + self.accel_bias)
        dyn = self.model.length * (float(np.hypot(*self._udd)) + float(ud @ ud))
        white = 2 * n.accel_white**2 / dt_b
        rr[3:6, 3:6] = (white + n.accel_model**2 + dyn**2) * np.eye(3)
        if self._still >= _STILL_BLOCKS:
            h = self._constrained(h)
        s = h @ self.P @ h.T + rr
        nis = float(innov[0:2] @ np.linalg.solve(s[0:2, 0:2], innov[0:2]))
        if nis > n.load_change_nis:  # the load changed (an object picked up or put down)
            self.P[_M, _M] += n.load_change_mass**2
            self.load_changes += 1
            s = h @ self.P @ h.T + rr
        k = np.linalg.solve(s, h @ self.P).T
        dx = k @ innov
        ikh = np.eye(_N) - k @ h
        self.P = ikh @ self.P @ ikh.T + k @ rr @ k.T
        self.rot = self.rot @ exp_so3(dx[_TH])
        self.bias_h += dx[_BH]
        self.bias_b += dx[_BB]
        self.accel_bias += dx[_CH]
        self.accel_bias_base += dx[_CB]
        self.mass += float(dx[_M])
        self.gyro_gain += dx[_GH].reshape(3, 3)

    def _constrained(self, h: FloatArray) -> FloatArray:
        """The measurement Jacobian h (6, 25) with the still pose's unobservable subspace
        projected out: the subspace is the null space of h's static columns at the first
        estimate of the rest (first-estimates), kept while the wrist stays still, so that
        the linearised filter cannot learn along it as its estimate moves."""
        if self._null is None:
            _, _, vt = np.linalg.svd(h[:, _STATIC])
            null = np.zeros((_N, vt.shape[0] - 6))
            null[_STATIC] = vt[6:].T
            self._null = null
        return np.asarray(h - (h @ self._null) @ self._null.T, dtype=float)

    def run(
        self,
        gyro_hand: ArrayLike,
        accel_hand: ArrayLike,
        gyro_base: ArrayLike,
        accel_base: ArrayLike,
        steps: ArrayLike,
    ) -> EstimateTrack:
        """:meth:`update` over records of n samples (each (n, 3), steps (n, N_t)), the block
        means taken at once; the estimate after each whole block."""
        arrays = [np.asarray(a, dtype=float) for a in (gyro_hand, accel_hand, gyro_base,
                                                        accel_base, steps)]  # fmt: skip
        m = len(arrays[0])
        if any(len(a) != m for a in arrays):
            raise ConfigError("estimator records must all have the same number of samples")
        if self._count:
            raise ConfigError("run() needs a filter at a block boundary (no samples pending)")
        nb = m // self.block
        means = [a[: nb * self.block].reshape(nb, self.block, 3).mean(axis=1) for a in arrays[:4]]
        ends = arrays[4][self.block - 1 : nb * self.block : self.block]
        u = np.empty((nb, 2))
        ud = np.empty((nb, 2))
        tw = np.empty(nb)
        mass = np.empty(nb)
        cov = np.empty((nb, 2, 2))
        for i in range(nb):
            self.step(means[0][i], means[1][i], means[2][i], means[3][i], ends[i])
            th = log_so3(self.rot)
            u[i] = _S @ th
            tw[i] = th[2]
            ud[i] = self.ud
            mass[i] = self.mass
            cov[i] = self.u_covariance
        index = np.arange(nb) * self.block + self.block - 1
        return EstimateTrack(index=index, u=u, ud=ud, twist=tw, mass=mass, u_cov=cov)
