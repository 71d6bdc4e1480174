"""A MuJoCo twin of the wrist: a chain of rigid discs, an independent second physics.

:mod:`softwrist.simulation.mjcf` builds the model from :class:`~softwrist.model.WristParams`;
:class:`WristTwin` runs it. It is a plant: a state, a step with applied tendon tensions (ideal
source) or tendon travels (steppers pulling series-elastic, one-sided tendons) and an external
tip wrench, and the measured quantities (tip pose, bending (ux, uy) = alpha (cos gamma,
sin gamma) from the tip tangent, tendon length changes, tensions, energy).

Actuation (:class:`~softwrist.simulation.rig.ActuationSettings`):

* ``"tension"``: the motor actuators pull each tendon with the commanded tension T_i >= 0;
* ``"stepper"``: :class:`~softwrist.simulation.rig.StepperBank` moves the motors (whole
  microsteps, speed and acceleration limits) every ``motor_period``; the travel x_i sets the
  free length of tendon i's dead-band spring, L_free = L0 + slack - x_i, so that
  T_i = k_t max(L_i - L_free, 0): the tendon pulls, never pushes, and goes slack.

The tendon friction in the holes is MuJoCo's tendon friction loss, set every step to the
capstan loss T_i (1 - exp(-mu w_i)) of the tendon's current tension T_i and total wrap angle w_i
(the sum of the angles between consecutive straight segments at the holes).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.mjcf import ChainLayout, TwinSettings, chain_layout, mjcf_from_params
from softwrist.simulation.rig import ActuationSettings, StepperBank

__all__ = ["WristTwin", "bending_from_rotation"]

FloatArray = NDArray[np.float64]


def bending_from_rotation(rot: ArrayLike) -> FloatArray:
    """(ux, uy) = alpha (cos gamma, sin gamma) [rad] of the tip tangent t = R e_z, shape (2,).

    alpha = atan2(|t_xy|, t_z), gamma = atan2(t_y, t_x); the CC model's tip tangent is
    (cos g sin a, sin g sin a, cos a), so this inverts it exactly (twist is ignored).
    """
    t = np.asarray(rot, dtype=float)[:, 2]
    rho = math.hypot(t[0], t[1])
    alpha = math.atan2(rho, t[2])
    if rho == 0.0:
        return np.zeros(2)
    return alpha * t[:2] / rho


class WristTwin:
    """The MuJoCo twin of a wrist (module docstring).

    Parameters
    ----------
    params : WristParams
        The wrist.
    settings : TwinSettings
        Imperfections and integration (:func:`~softwrist.simulation.mjcf.twin_ideal`: none).
    actuation : ActuationSettings
        Ideal tension source or steppers on series-elastic tendons.
    motor_period : float
        Period of the stepper update [s] (a multiple of the time step).
    """

    def __init__(
        self,
        params: WristParams,
        settings: TwinSettings | None = None,
        actuation: ActuationSettings | None = None,
        motor_period: float = 1e-3,
    ) -> None:
        self.params = params
        self.settings = settings if settings is not None else TwinSettings()
        self.actuation = actuation if actuation is not None else ActuationSettings()
        self.stepper = self.actuation.mode == "stepper"
        self.k_t = self.actuation.spring.k_t_n_per_m if self.stepper else 0.0
        self.layout: ChainLayout = chain_layout(params, self.settings)
        self.xml = mjcf_from_params(params, self.settings, self.k_t)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self._substeps = max(round(motor_period / self.dt), 1)
        n = self.layout.disc_z.size
        self._tip_body = self.model.body(f"link_{n}").id
        self._tip_site = self.model.site("tip").id
        nt = params.tendons.count
        self._holes = np.array(
            [[self.model.site(f"hole_{i}_{j}").id for j in range(n + 1)] for i in range(nt)]
        )
        self.bank = StepperBank(self.actuation, params.tendons.count) if self.stepper else None
        self.reset()

    # --- state -------------------------------------------------------------------------------
    def reset(self, travel: ArrayLike | None = None) -> None:
        """Straight and at rest, no wrench, zero tension (or the motors at ``travel`` [m])."""
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)
        self.length0 = self.data.ten_length.copy()
        self._tension_cmd = np.zeros(self.params.tendons.count)
        self._wrench = (np.zeros(3), np.zeros(3))
        if self.bank is not None:
            self.bank.reset(np.zeros(self.length0.size) if travel is None else np.asarray(travel))
            self._apply_travel()
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def state(self) -> FloatArray:
        """Joint positions and velocities (qpos, qvel) [rad, rad/s], shape (2 nv,)."""
        return np.concatenate([self.data.qpos, self.data.qvel])

    # --- inputs ------------------------------------------------------------------------------
    def set_tensions(self, tensions: ArrayLike) -> None:
        """Ideal tension source: tendon tensions (N_t,) [N], clipped to [0, tension_max]."""
        if self.stepper:
            raise ConfigError("set_tensions needs actuation.mode 'tension'; use command_travel")
        f = np.clip(np.asarray(tensions, dtype=float), 0.0, self.params.tendons.tension_max)
        self._tension_cmd = f
        self.data.ctrl[:] = f

    def command_travel(self, travel: ArrayLike) -> None:
        """Stepper targets: tendon travel (N_t,) [m] (rounded to microsteps, clipped)."""
        if self.bank is None:
            raise ConfigError("command_travel needs actuation.mode 'stepper'; use set_tensions")
        self.bank.command(np.asarray(travel, dtype=float))

    def set_tip_wrench(self, force: ArrayLike, torque: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """External force [N] at the tip point and torque [N m], both (3,) in the base frame."""
        f = np.asarray(force, dtype=float)
        arm = self.data.site_xpos[self._tip_site] - self.data.xipos[self._tip_body]
        self._wrench = (f, np.asarray(torque, dtype=float))
        self.data.xfrc_applied[self._tip_body, :3] = f
        self.data.xfrc_applied[self._tip_body, 3:] = self._wrench[1] + np.cross(arm, f)

    def step(self, duration: float | None = None) -> None:
        """Advance by ``duration`` [s] (one motor period if None), wrench and commands held."""
        n = self._substeps if duration is None else max(round(duration / self.dt), 1)
        while n > 0:
            k = min(n, self._substeps)
            if self.bank is not None:
                self.bank.advance(k * self.dt)
                self._apply_travel()
            self._apply_friction()
            mujoco.mj_step(self.model, self.data, nstep=k)
            if np.any(self.data.xfrc_applied):
                self.set_tip_wrench(*self._wrench)
            n -= k

    def _apply_travel(self) -> None:
        assert self.bank is not None
        free = self.length0 + self.settings.tendon_slack - np.asarray(self.bank.travel)
        self.model.tendon_lengthspring[:, 1] = free

    def _apply_friction(self) -> None:
        mu = self.settings.friction
        if mu > 0.0:
            loss = self.tensions() * (1.0 - np.exp(-mu * self.wrap_angles()))
            self.model.tendon_frictionloss[:] = loss

    # --- measurements ------------------------------------------------------------------------
    def tip_pose(self) -> FloatArray:
        """Homogeneous tip pose [[R, p], [0, 1]] in the base frame [m], shape (4, 4)."""
        t = np.eye(4)
        t[:3, :3] = self.data.site_xmat[self._tip_site].reshape(3, 3)
        t[:3, 3] = self.data.site_xpos[self._tip_site]
        return t

    def bending(self) -> FloatArray:
        """Bending (ux, uy) [rad] of the tip tangent (:func:`bending_from_rotation`), (2,)."""
        return bending_from_rotation(self.data.site_xmat[self._tip_site].reshape(3, 3))

    def tendon_shortening(self) -> FloatArray:
        """Length changes L0 - L (N_t,) [m]: the twin's own, positive when shortened."""
        return np.asarray(self.length0 - self.data.ten_length, dtype=float)

    def tensions(self) -> FloatArray:
        """Tendon tensions at the motor (N_t,) [N] (series-elastic or commanded)."""
        if self.bank is None:
            return self._tension_cmd.copy()
        stretch = self.data.ten_length - self.model.tendon_lengthspring[:, 1]
        return np.asarray(self.k_t * np.maximum(stretch, 0.0), dtype=float)

    def wrap_angles(self) -> FloatArray:
        """Total wrap angle of each tendon over the holes of the base and discs 1..N-1 [rad]."""
        pts = self.data.site_xpos[self._holes]  # (N_t, N + 1, 3)
        seg = np.diff(pts, axis=1)
        seg /= np.linalg.norm(seg, axis=2, keepdims=True)
        axis = np.broadcast_to([0.0, 0.0, 1.0], seg[:, :1].shape)
        seg = np.concatenate([axis, seg], axis=1)
        cos = np.clip(np.sum(seg[:, 1:] * seg[:, :-1], axis=2), -1.0, 1.0)
        return np.asarray(np.sum(np.arccos(cos), axis=1), dtype=float)

    def energy(self) -> tuple[float, float]:
        """Kinetic and potential (springs, tendons, gravity) energy [J]."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[1]), float(self.data.energy[0])

    # --- linearisation -----------------------------------------------------------------------
    def linearization(self, eps: float = 1e-6) -> FloatArray:
        """Continuous-time state matrix A = d(qd, qdd)/d(q, qd) at the current state, (2nv, 2nv).

        Central differences of the accelerations of ``mujoco.mj_forward`` (every joint is a
        hinge, so qpos and qvel have the same coordinates); inputs and wrench held.
        """
        m, d = self.model, self.data
        nv = m.nv
        q0, v0 = d.qpos.copy(), d.qvel.copy()
        jac = np.zeros((nv, 2 * nv))
        for k in range(2 * nv):
            acc = []
            for sign in (1.0, -1.0):
                d.qpos[:], d.qvel[:] = q0, v0
                (d.qpos if k < nv else d.qvel)[k % nv] += sign * eps
                mujoco.mj_forward(m, d)
                acc.append(d.qacc.copy())
            jac[:, k] = (acc[0] - acc[1]) / (2 * eps)
        d.qpos[:], d.qvel[:] = q0, v0
        mujoco.mj_forward(m, d)
        top = np.hstack([np.zeros((nv, nv)), np.eye(nv)])
        return np.vstack([top, jac])

    def mode_frequencies(self, eps: float = 1e-6) -> FloatArray:
        """Natural frequencies |s| / 2 pi [Hz] of the oscillatory modes at the current state.

        s are the eigenvalues of :meth:`linearization` with a positive imaginary part (one per
        pair), ascending.
        """
        s = np.linalg.eigvals(self.linearization(eps))
        return np.asarray(np.sort(np.abs(s[s.imag > 1e-9])) / (2 * math.pi), dtype=float)
