"""The controller fed by the proprioceptive estimate instead of the camera (docs/imu-feedback.md).

:class:`ImuFeedback` measures both IMUs at every controller step (the 1 kHz ODR: the gyros and
accelerometers of :class:`~softwrist.simulation.sensors.gyro_feed.GyroFeed`, from MuJoCo's own
sensors on the twin or the CC plant's kinematics, through the part's error model), reads the
motors' whole step counts, and runs the
:class:`~softwrist.control.proprioception.ProprioceptiveEstimator` of the controller's model on
them. Each estimator step (every ``IMU_BLOCK`` samples) gives a frame: its bending (ux, uy), held
at the block's last sample, with the estimator's own covariance of it. No camera enters.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from softwrist.control.command import Frame
from softwrist.control.proprioception import ProprioceptiveEstimator
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.plant import Drive
from softwrist.simulation.rig import IMU_BLOCK, RigSettings, StepperBank
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.gyro_feed import GyroFeed

__all__ = ["ImuFeedback", "check_imu_feedback"]

FloatArray = NDArray[np.float64]


def check_imu_feedback(sensors: SensorSet, rig: RigSettings) -> None:
    """Refuse IMU feedback that has not what it reads (ConfigError): a rig without stepper
    motors (the estimator reads their step counts), a sensor set without both IMUs."""
    if rig.actuation.mode != "stepper":
        raise ConfigError("--feedback imu reads the motors' step counts: use --preset rig "
                          "(steppers), not an ideal tension source")  # fmt: skip
    if set(sensors.imus) != {"hand", "base"}:
        raise ConfigError("imu feedback needs both IMUs: sensors.imus must be hand and base")


class ImuFeedback:
    """The proprioceptive estimate as the controller's measurement (module docstring).

    Parameters
    ----------
    feed : GyroFeed
        The plant's IMUs (both the hand's and the socket's must be fitted).
    model : WristParams
        The controller's model of the wrist, with its hand (the estimator's).
    rig : RigSettings
        The rig (stepper actuation: the estimator reads the motors' step counts).
    bank : StepperBank or None
        The motors whose step counts are read.
    controller_period : float
        The controller's period [s]: the IMUs are sampled once per controller step, so it must
        be the IMUs' sample period.

    Raises
    ------
    ConfigError
        Without stepper motors, without both IMUs, or with an ODR that is not the controller's
        rate.
    """

    def __init__(
        self,
        feed: GyroFeed,
        model: WristParams,
        rig: RigSettings,
        bank: StepperBank | None,
        controller_period: float,
    ) -> None:
        sensors = feed.sensors
        check_imu_feedback(sensors, rig)
        assert bank is not None  # a stepper rig has its motors
        if abs(controller_period * sensors.odr_hz - 1.0) > 1e-6:
            raise ConfigError(
                f"imu feedback samples the IMUs at every controller step: sensors.odr_hz = "
                f"{sensors.odr_hz:g} Hz must be the controller's {1.0 / controller_period:g} Hz"
            )
        self.feed, self.bank = feed, bank
        st = rig.actuation.stepper
        self.estimator = ProprioceptiveEstimator(
            model, st.steps_per_metre, rig.actuation.spring.k_t_n_per_m,
            dt=1.0 / sensors.odr_hz, block=IMU_BLOCK,
        )  # fmt: skip

    def read(self, t: float, drive: Drive) -> tuple[Frame | None, FloatArray, FloatArray]:
        """One sample of both IMUs and the step counts at time ``t`` [s] under ``drive``: the
        estimate's frame when an estimator step ends with it (else None), and the hand's and
        the socket's gyro (3,) [rad/s] (for a controller that also damps from them)."""
        s = self.feed.sample(t, drive)
        (gh, fh), (gb, fb) = s["hand"], s["base"]
        steps = np.rint(self.bank.position)
        if not self.estimator.update(gh, fh, gb, fb, steps):
            return None, gh, gb
        est = self.estimator
        return Frame(t, est.u, cov=est.u_covariance), gh, gb
