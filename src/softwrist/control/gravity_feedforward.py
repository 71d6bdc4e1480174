"""Gravity feed-forward: the generalised force of gravity from a measured gravity direction.

On a forearm that moves, gravity in the wrist's base frame (the socket's) turns with every
movement of the arm. The robust design's inverse dynamics (docs/controller.md) holds the plan
with Q = M v + c + kb u + beta u' + grad V(u) - d_hat; with the model's gravity off (a
prosthesis has no fixed gravity vector) grad V is missing and the delayed observer has to
learn it from the camera as a disturbance, which it does late and only where the wrist is.
This module supplies the missing term from measurements:

    Q_g(u) = grad V(u; g_b, m),

the model's gravity gradient (:func:`~softwrist.model.dynamics.gravity_gradient`, docs/model.md
Section 4.3) with g_b the effective gravity in the socket frame [m/s^2] and m the held object's
mass [kg] added to the hand (:func:`~softwrist.model.params.with_held_object`). g_b is minus
the specific force the socket's accelerometer reads (at rest, gravity itself; on a forearm that
accelerates, g - a, which is the effective gravity the wrist feels, docs/model.md Section 12.1),
or the estimator's gravity direction scaled to its magnitude. For the straight wrist and
gravity across the forearm this is the closed form Q_g = -g_perp [m_h (l/2 + d) + m3 sum s_j^2
/ (2 l) + m_r l / 6] (the hand's generalised lever arm is l/2 + d, docs/holdable.md).

A forearm that turns also swings the hand: the frame's Euler, centrifugal and Coriolis forces
(docs/model.md Section 12.2). Given the socket's angular rate w and its derivative w' (the
socket gyro, differentiated), the feed-forward is the whole generalised force of the moving
base, with the sign of a force the tendons must supply,

    Q_ff(u, u') = -Q_base(u, u'; g_b, w, w', m)
                = grad V(u; g_b, m) + sum_k m_k J_k^T (w' x r_k + w x (w x r_k) + 2 w x J_k u')
                  + (the same for the discs' and the hand's rotational inertia),

:func:`~softwrist.model.noninertial.base_generalised_force`, whose gravity term is the
gradient above (tested to rounding). Without a rate (w = w' = 0) it is grad V alone, evaluated
by :func:`~softwrist.model.dynamics.gravity_gradient`.

:class:`GravityFeedforward` keeps the latest measurement; :class:`~softwrist.control.robust.\
RobustController` adds its :meth:`~GravityFeedforward.torque` along the plan when its
``gravity`` hook is set (``RobustSettings.gravity_feedforward``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from softwrist.control.hand_level import predict_gravity
from softwrist.errors import ConfigError
from softwrist.model.dynamics import gravity_gradient
from softwrist.model.noninertial import base_generalised_force
from softwrist.model.params import MAX_HELD_MASS, WristParams, with_held_object

__all__ = ["GRAVITY_MAX", "GravityFeedforward"]

FloatArray = NDArray[np.float64]
#: The largest effective gravity accepted [m/s^2] (4 g: an accelerometer's usual range).
GRAVITY_MAX = 4 * 9.81
#: A held-mass estimate that moves less than this [kg] keeps the cached wrist.
MASS_RESOLUTION = 1e-3


class GravityFeedforward:
    """grad V(u; g_b, m) from the latest measured gravity and held mass (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model (its own ``gravity`` and ``gravity_on`` are not used; a held
        mass needs its hand, ``payload``).
    held_mass : float
        The held object's mass [kg] until :meth:`measure` says otherwise.

    Attributes
    ----------
    gravity : ndarray, shape (3,)
        The last measured effective gravity in the socket frame [m/s^2] (zero before any).
    held_mass : float
        The held mass in use [kg].
    """

    def __init__(self, model: WristParams, held_mass: float = 0.0) -> None:
        self.model = model
        self.gravity = np.zeros(3)
        self.rate = np.zeros(3)
        self.rate_dot = np.zeros(3)
        self.held_mass = -1.0
        self._wrist = model
        self._set_mass(held_mass)

    def _set_mass(self, mass: float) -> None:
        if not (math.isfinite(mass) and 0.0 <= mass <= MAX_HELD_MASS):
            raise ConfigError(f"held mass must be in [0, {MAX_HELD_MASS:g}] kg, got {mass!r}")
        if abs(mass - self.held_mass) < MASS_RESOLUTION:
            return
        wrist = self.model if mass == 0.0 else with_held_object(self.model, mass)
        self._wrist = replace(wrist, gravity_on=True)
        self.held_mass = float(mass)

    def measure(
        self,
        gravity: ArrayLike,
        held_mass: float | None = None,
        rate: ArrayLike | None = None,
        rate_dot: ArrayLike | None = None,
    ) -> None:
        """Take a new gravity vector (3,) [m/s^2] in the socket frame and, if given, the held
        mass [kg] (estimates below 0 are taken as 0) and the socket's angular rate (3,)
        [rad/s] and its derivative (3,) [rad/s^2] (base frame; None: zero).

        Raises
        ------
        ConfigError
            For a gravity vector that is not 3 finite numbers of norm at most
            :data:`GRAVITY_MAX`, or a held mass beyond the model's range.
        """
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)) or float(np.linalg.norm(g)) > GRAVITY_MAX:
            raise ConfigError(
                f"measured gravity must be 3 finite numbers of norm <= {GRAVITY_MAX:g} m/s^2, "
                f"got {gravity!r}"
            )
        w = np.zeros(3) if rate is None else np.asarray(rate, dtype=float)
        wd = np.zeros(3) if rate_dot is None else np.asarray(rate_dot, dtype=float)
        if w.shape != (3,) or wd.shape != (3,) or not np.all(np.isfinite(np.r_[w, wd])):
            raise ConfigError(f"measured rate and its derivative must be 3 finite numbers each, "
                              f"got {rate!r}, {rate_dot!r}")  # fmt: skip
        if held_mass is not None:
            self._set_mass(max(float(held_mass), 0.0))
        self.gravity, self.rate, self.rate_dot = g.copy(), w, wd

    @property
    def wrist(self) -> WristParams:
        """The model with the held mass and the last measured gravity on."""
        return self._wrist_at(self.gravity)

    def _wrist_at(self, g: FloatArray) -> WristParams:
        return replace(self._wrist, gravity=(float(g[0]), float(g[1]), float(g[2])))

    def torque(self, u: ArrayLike, ud: ArrayLike | None = None, ahead: float = 0.0) -> FloatArray:
        """Q_ff [N m], shape (2,), at the bend ``u`` (2,) [rad] and its rate ``ud`` (2,)
        [rad/s] (None: at rest): the generalised force the tendons must add to hold u against
        gravity and the base's motion (module docstring; zero before a measurement).
        ``ahead`` [s] > 0: at the gravity predicted that far ahead from the socket's rate,
        Exp(-[w]x ahead) g_b (:func:`~softwrist.control.hand_level.predict_gravity`), for a
        torque the drive delivers late."""
        g = self.gravity
        if ahead > 0.0 and np.any(self.rate):
            g = predict_gravity(g, self.rate, [ahead])[0]
        if not (np.any(self.rate) or np.any(self.rate_dot)):
            return np.asarray(gravity_gradient(self._wrist_at(g), u), dtype=float)
        v = np.zeros(2) if ud is None else ud
        q = base_generalised_force(self._wrist, u, v, g, self.rate, self.rate_dot)
        return np.asarray(-q, dtype=float)
