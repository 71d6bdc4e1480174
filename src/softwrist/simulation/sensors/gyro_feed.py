"""The onboard gyros read in the closed loop, one sample per controller step (docs/damping.md).

:class:`GyroFeed` reads the true angular rates of the hand and socket IMUs from the plant at
the present state and measures them with the sensor set's error model
(:class:`~softwrist.simulation.sensors.imu.ImuSampler`: noise, bias, scale and misalignment,
range, quantisation): on the MuJoCo twin from MuJoCo's own gyro sensors
(:meth:`~softwrist.simulation.twin.WristTwin.imu_truth`, the twin built with the IMU sites), on
the constant-curvature plant from its kinematics and its own equations of motion
(:class:`~softwrist.simulation.sensors.onboard.OnboardImus`). The simulator hands the samples to
a controller that takes them (:class:`~softwrist.control.rate_damping.GyroFed`).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from softwrist.errors import ConfigError
from softwrist.simulation.plant import CCPlant, Drive, Plant
from softwrist.simulation.sensors.config import SensorSet
from softwrist.simulation.sensors.onboard import OnboardImus, cc_plant_jet

__all__ = ["GyroFeed"]

FloatArray = NDArray[np.float64]


class GyroFeed:
    """The measured gyro rates of a plant's IMUs (module docstring).

    Parameters
    ----------
    plant : Plant
        A :class:`~softwrist.simulation.twin.WristTwin` built with IMUs, or a fixed-base
        :class:`~softwrist.simulation.plant.CCPlant`.
    sensors : SensorSet
        The IMUs (the hand's must be fitted; the socket's is optional), their part and seed.

    Raises
    ------
    ConfigError
        For a sensor set without the hand IMU, or a plant that cannot give IMU rates.
    """

    def __init__(self, plant: Plant, sensors: SensorSet) -> None:
        if "hand" not in sensors.imus:
            raise ConfigError("gyro feedback needs the hand IMU: sensors.imus must include 'hand'")
        self._twin = hasattr(plant, "imu_truth")
        if not self._twin and not (isinstance(plant, CCPlant) and plant.forearm is None):
            raise ConfigError("gyro feedback runs on the twin or on the fixed-base CC plant")
        self.plant, self.sensors = plant, sensors
        self.imus = OnboardImus(plant.params, sensors)

    def sample(self, t: float, drive: Drive) -> dict[str, tuple[FloatArray, FloatArray]]:
        """One measured sample of every IMU at time ``t`` [s] under ``drive`` (the CC plant's
        u''): {where: (gyro (3,) [rad/s], accelerometer (3,) [m/s^2])}, each in its IMU's
        frame."""
        if self._twin:
            truth = self.plant.imu_truth()  # type: ignore[attr-defined]
            rows = {"hand": (truth[0], truth[1]), "base": (truth[2], truth[3])}
        else:
            assert isinstance(self.plant, CCPlant)
            u, ud, udd = cc_plant_jet(self.plant, t, drive)
            rows = {w: (x.gyro[0], x.accel[0]) for w, x in self.imus.truth(t, u, ud, udd).items()}
        out: dict[str, tuple[FloatArray, FloatArray]] = {}
        for where, sampler in self.imus.samplers.items():
            g, a = sampler.measure(*rows[where])
            out[where] = (g[0], a[0])
        return out

    def read(self, t: float, drive: Drive) -> tuple[FloatArray, FloatArray | None]:
        """The gyros of one :meth:`sample`: the hand's (3,) and the socket's (3,) or None where
        none is fitted [rad/s]."""
        out = self.sample(t, drive)
        base = out.get("base")
        return out["hand"][0], None if base is None else base[0]
