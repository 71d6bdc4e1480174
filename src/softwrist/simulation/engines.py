"""The table of engines: which loop runs :func:`~softwrist.simulation.rig_loop.simulate_rig`
for each kind of plant and controller, and what each supports.

A plant names its kind (``kind``: ``"cc"`` for :class:`~softwrist.simulation.plant.CCPlant`,
``"cc-c"`` for the compiled CC plant, ``"twin"`` for the MuJoCo twin; the names of a campaign
spec's ``plant``); a controller is ``"c"`` when it is an exported C controller that can build
compiled loops (:class:`CompiledController`), else ``"python"``. :func:`choose_engine` takes
the first row of :data:`ENGINES` that fits; simulate_rig runs it. Adding a plant or a sensor
is a row here (and, for a compiled loop, its C in :mod:`softwrist.export`).

Every engine runs the same loop (camera, controller, steppers, log rows, pulse), so a run's
rows do not depend on the engine beyond rounding:

* ``python`` loop, ``step``: the Python loop steps the plant one rig step a call;
* ``python`` loop, ``step_many``: the Python loop hands the plant the steps between two events
  in one call (:class:`~softwrist.simulation.rig_loop.MultiStepPlant`);
* ``compiled`` loop: the whole loop in C, the exported controller's C stepped in it
  (:meth:`CompiledController.compiled_loop`), the tip pulse's steps on the host.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from softwrist.control.command import Controller2D
from softwrist.simulation.plant import Plant
from softwrist.simulation.rig import RigSettings

__all__ = [
    "ENGINES",
    "CompiledController",
    "Engine",
    "choose_engine",
    "controller_kind",
    "plant_kind",
]


@dataclass(frozen=True)
class Engine:
    """A row of :data:`ENGINES` (module docstring).

    Attributes
    ----------
    plant : str
        The plant kind it runs (``"*"``: any plant).
    controller : str
        The controller kind, ``"python"`` or ``"c"`` (``"*"``: any).
    loop : {"python", "compiled"}
        Where the loop runs.
    steps : {"step", "step_many", "c"}
        How the plant is stepped between events (``"c"``: inside the compiled loop).
    sensors : tuple of str
        The sensors it feeds the controller with: ``"camera"`` (rate, latency, noise, drops),
        ``"exact"`` (the true bending every update), ``"gyro"`` (the onboard gyros every
        update, :class:`~softwrist.simulation.sensors.gyro_feed.GyroFeed`) and ``"imu"`` (the
        proprioceptive estimate of the IMUs and step counts in place of the camera,
        :class:`~softwrist.simulation.sensors.imu_feed.ImuFeedback`).
    gravity : bool
        Whether it runs a wrist with gravity on.
    moving_base : bool
        Whether it runs a plant whose base follows a forearm motion (the plant's ``forearm``
        set: :mod:`softwrist.model.forearm`).
    """

    plant: str
    controller: str
    loop: str
    steps: str
    sensors: tuple[str, ...] = ("camera", "exact", "gyro", "imu")
    gravity: bool = True
    moving_base: bool = True


#: The engines, preferred first for each plant kind.
ENGINES: tuple[Engine, ...] = (
    Engine("cc-c", "c", "compiled", "c", ("camera", "exact"), gravity=False, moving_base=False),
    Engine("cc-c", "*", "python", "step_many", ("camera", "exact"), moving_base=False),
    Engine("twin", "c", "compiled", "c", ("camera", "exact"), moving_base=False),
    Engine("twin", "*", "python", "step_many"),
    Engine("*", "*", "python", "step"),
)


@runtime_checkable
class CompiledController(Controller2D, Protocol):
    """A controller whose code can run inside a compiled loop (an exported C controller)."""

    def compiled_loop(self, plant: Plant, rig: RigSettings) -> object | None:
        """The compiled loop (a :class:`~softwrist.simulation.rig_loop.FusedLoop`) of this
        controller on ``plant`` with ``rig``, or None when it has none for this plant."""
        ...


def plant_kind(plant: Plant) -> str:
    """The kind of ``plant`` (its ``kind`` attribute; ``"*"`` for a plant that names none)."""
    return str(getattr(plant, "kind", "*"))


def controller_kind(controller: Controller2D) -> str:
    """``"c"`` for a :class:`CompiledController`, else ``"python"``."""
    return "c" if isinstance(controller, CompiledController) else "python"


def _fits(
    row: Engine, plant: Plant, controller: Controller2D, rig: RigSettings, gyro: bool
) -> bool:
    sensor = "camera" if rig.sensor.rate_hz is not None else "exact"
    if rig.feedback == "imu":
        sensor = "imu"
    return (
        row.plant in (plant_kind(plant), "*")
        and row.controller in (controller_kind(controller), "*")
        and sensor in row.sensors
        and (not gyro or "gyro" in row.sensors)
        and (row.gravity or not plant.params.gravity_on)
        and (row.moving_base or getattr(plant, "forearm", None) is None)
    )


def choose_engine(
    plant: Plant,
    controller: Controller2D,
    rig: RigSettings,
    skip: tuple[Engine, ...] = (),
    *,
    gyro: bool = False,
) -> Engine:
    """The first row of :data:`ENGINES` that runs ``plant`` with ``controller`` on ``rig``
    (not one of ``skip``: a compiled row whose controller has no loop for this plant;
    ``gyro``: one that feeds the controller the onboard gyros; ``rig.feedback`` "imu": one
    that feeds it the proprioceptive estimate)."""
    return next(r for r in ENGINES if r not in skip and _fits(r, plant, controller, rig, gyro))
