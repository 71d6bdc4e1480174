"""The loop shared by the state-feedback baselines (computed torque, sliding mode, MRAC).

Every inner step (period ``Ts``) at time t:

1. a new camera frame corrects the delay-compensated Kalman filter
   (:class:`~softwrist.control.baselines.estimator.LatencyKalman`), which gives the estimate
   (u_hat, u_hat') now;
2. the design's law (:meth:`StateFeedbackBaseline.law`) turns the estimate and the reference
   (r, r', r'') = u_ref(t) into a generalised force Q [N m] and a virtual acceleration v;
3. Q is allocated to tensions and realised as tendon travel anchored at the reference
   (:class:`~softwrist.control.baselines.common.ActuationModel`);
4. the filter is advanced with v: its model is the double integrator u'' = v that the
   feedback linearisation makes of the wrist. (Predicting with the model's own acceleration
   under the tendon force instead integrates the wrist's 50 Hz tendon mode explicitly, which
   at 1 ms diverged within 0.3 s on the bare wrist.)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from softwrist.control.baselines.common import ActuationModel, BaselineRig
from softwrist.control.baselines.estimator import LatencyKalman
from softwrist.control.command import Command, Frame, PathLike, StepStats
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams

__all__ = ["Reference3", "StateFeedbackBaseline", "default_accel_psd"]

FloatArray = NDArray[np.float64]
Reference3 = tuple[FloatArray, FloatArray, FloatArray]


def default_accel_psd(rig: BaselineRig) -> float:
    """The filter's acceleration noise density q [rad^2/s^3] for the rig's camera.

    1e3 rad^2/s^3 for a camera (a 1 mrad, 30 Hz camera then gives a steady position gain of
    about 0.3 per frame); 1e6 for exact measurement at every step (the filter then follows
    the measurement).
    """
    return 1e3 if rig.camera_rate_hz is not None else 1e6


class StateFeedbackBaseline:
    """Base of the designs that feed back the estimated state (module docstring).

    Parameters
    ----------
    model : WristParams
        The controller's model of the wrist.
    rig : BaselineRig
        Loop period, actuation and camera numbers.
    accel_psd : float or None
        The filter's acceleration noise density [rad^2/s^3] (None: :func:`default_accel_psd`).
    """

    def __init__(
        self, model: WristParams, rig: BaselineRig, accel_psd: float | None = None
    ) -> None:
        self.model = model
        self.rig = rig
        self.Ts = rig.Ts
        self.act = ActuationModel(model, rig)
        q = default_accel_psd(rig) if accel_psd is None else accel_psd
        self.estimator = LatencyKalman(rig.Ts, q, rig.noise_std)
        self._path: PathLike | None = None
        #: An outer-loop step result to hand out with the next command (None: none ran).
        self.last_step: StepStats | None = None  # set by a design whose outer step ran

    def reset(self, path: PathLike) -> None:
        """Start at rest on the path's start, following ``path``."""
        self._path = path
        u0, ud0, _ = path(np.array([0.0]))
        self.estimator.reset(u0[0], ud0[0], 0.0)
        self.act.quantiser.reset()
        self.reset_law()

    def follow(self, path: PathLike) -> None:
        """Follow ``path`` from now on, keeping the estimate and the law's state."""
        self._path = path

    def reset_law(self) -> None:
        """Reset the law's own state (integrators, adapted parameters); none by default."""

    def law(
        self, t: float, u: FloatArray, ud: FloatArray, ref: Reference3
    ) -> tuple[FloatArray, FloatArray]:
        """(Q [N m], v [rad/s^2]), both (2,), from the estimate (u, u') and the reference."""
        raise NotImplementedError

    def reference(self, t: float) -> Reference3:
        """u_ref, u_ref', u_ref'' at ``t`` [s], (2,) each."""
        if self._path is None:
            raise ConfigError("controller used before reset(path)")
        r, rd, rdd = self._path(np.array([t]))
        return r[0], rd[0], rdd[0]

    def update(self, t: float, frame: Frame | None) -> Command:
        """One inner step at time ``t`` [s] with the newest camera frame (or None)."""
        if frame is not None:
            self.estimator.correct(frame.t_exposure, frame.u)
        u, ud = self.estimator.u, self.estimator.ud
        ref = self.reference(t)
        q, v = self.law(t, u, ud, ref)
        f = self.act.allocate(q)
        travel = self.act.travel(ref[0], f)
        self.estimator.predict(t, v)
        step, self.last_step = self.last_step, None
        return Command(tensions=f, travel=travel, u_est=u, v=v, mpc=step)
