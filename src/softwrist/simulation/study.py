"""One closed-loop case from user-level settings, and the paper's simulation study.

This is the layer the command line calls: it turns a wrist, controller settings and a few
switches (motion, disturbance, hand) into a :class:`Scenario`, runs it and returns the result
with its metrics. Pure computation; no files.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from softwrist.control.command import Controller2D
from softwrist.control.gravity_control import GravityControl, GravityReport
from softwrist.control.gravity_feedforward import GravityFeedforward
from softwrist.control.inverse_dynamics import IDMPC, IDMPCSettings
from softwrist.control.planar_adapter import PosePolicy
from softwrist.control.rate_damping import RateDampingSettings
from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.model.forearm import forearm_motion
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.closed_loop import simulate
from softwrist.simulation.metrics import Metrics, compute_metrics
from softwrist.simulation.mjcf import TwinSettings, twin_paper_rig
from softwrist.simulation.plant import CCPlant, Plant
from softwrist.simulation.results import SimResult
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.scenarios import MOTIONS, PAPER_DURATION, Disturbance, Scenario
from softwrist.simulation.sensors.config import SensorSet

__all__ = [
    "PAPER_FIGURES",
    "PAPER_HARDWARE",
    "Case",
    "case_plant",
    "case_rig",
    "check_gyro_case",
    "paper_rig_cases",
    "paper_study_cases",
    "run_case",
]

#: Builds a rig-loop controller from (the controller's model, the plane's azimuth [rad], the
#: rig it is matched to), as :func:`~softwrist.simulation.controllers.make_controller` does.
ControllerFactory = Callable[[WristParams, float, RigSettings], Controller2D]

#: The paper's simulated figures (its Table; docs/model.md Section 9.1).
PAPER_FIGURES = {"rmse_rad": 2.1e-3, "settling_time_s": 1.2, "steady_state_error_rad": 0.4e-5}
#: The paper's hardware figures (its ID-MPC on its rig): RMSE, settling (to the response's
#: final value), steady-state error, and the recovery from the 2 N push at t = 2 s [s after
#: it]: the paper's error "stabilises" at t = 5 s (flexion, extension), 6.7 s (radial) and
#: 8.6 s (ulnar), 3.0 to 6.6 s after the push, around the response's own final value.
PAPER_HARDWARE = {
    "rmse_rad": 6e-2,
    "settling_time_s": 1.35,
    "steady_state_error_rad": 6e-2,
    "recovery_min_s": 3.0,
    "recovery_max_s": 6.6,
}


@dataclass(frozen=True)
class Case:
    """A simulation case.

    Attributes
    ----------
    name : str
        Label for tables.
    motion : str
        One of ``MOTIONS``.
    plant : WristParams
        The simulated wrist.
    model : WristParams
        The controller's model (the paper-printed variant, a mismatched wrist, or the plant).
    controller : IDMPCSettings
        ID-MPC settings.
    reference : Reference
        The move.
    duration : float
        Run length [s].
    disturbance : bool
        Apply the paper's 2 N, 10 ms tip pulse at t = 2 s.
    preset : {"paper", "rig", "ideal"}
        "paper": the ID-MPC on an ideal tension source with exact, continuous measurement
        (the paper's simulation); "rig": steppers on series-elastic tendons and a 30 Hz camera
        with latency, noise and dropped frames; "ideal": the rig loop with ideal actuation and
        measurement.
    design : str or None
        Controller design (``softwrist.simulation.controllers.CONTROLLERS``); None: the
        paper's ID-MPC for the "paper" preset, the default robust design otherwise.
    gamma : float or None
        Bending-plane azimuth [rad] overriding the motion's (diagonals).
    circle : bool
        Follow a 30 degree, 0.5 Hz circle (circumduction) instead of the point-to-point move.
    seed : int
        Seed of the camera noise and dropped frames.
    twin : TwinSettings or None
        Simulate the wrist ``plant`` as the MuJoCo twin with these imperfections
        (:mod:`~softwrist.simulation.twin`); None: the constant-curvature plant. The twin
        runs in the rig loop: presets "rig" and "ideal" (the "paper" preset integrates the CC
        model with error control, which a MuJoCo plant has no place in).
    pose : {"estimated", "predicted", "reference"} or None
        Where a planar design (``paper``) evaluates its tendon travel x = B^T u + F / k_t
        (:class:`~softwrist.control.planar_adapter.PlanarSettings`); None: the registry's
        default.
    rig : RigSettings or None
        Actuation and camera of a rig-loop case in place of the preset's (``preset`` "rig":
        :func:`~softwrist.simulation.rig.rig_preset` with ``seed``).
    forearm : str or None
        The forearm's motion (:data:`~softwrist.model.forearm.FOREARM_MOTIONS`): the wrist's
        base moves and gravity acts in the world, on either physics (rig loop only); None: a
        fixed base.
    gyro_damping : RateDampingSettings or None
        Damp the hand's S-bend mode from the hand gyro (robust designs in the rig loop,
        :mod:`~softwrist.control.rate_damping`); None: off.
    imus : SensorSet or None
        The onboard IMUs that feed ``gyro_damping`` and the ``imu`` feedback (None: the
        default set, seeded by ``seed``).
    gravity_ff : bool
        The robust design with the gravity feed-forward from the socket IMU and the held mass
        (:mod:`~softwrist.control.gravity_control`, docs/gravity-control.md).
    gravity_mode : {"relative", "hand-level"} or None
        The reference held under gravity, with the holdable clamp; None: the reference as it is
        (relative, clamped if ``gravity_ff``).
    feedback : {"camera", "imu"}
        What the controller is fed (:attr:`~softwrist.simulation.rig.RigSettings.feedback`):
        the camera, or the proprioceptive estimate of the IMUs and step counts (rig loop,
        stepper rig).
    """

    name: str
    motion: str
    plant: WristParams
    model: WristParams
    controller: IDMPCSettings
    reference: Reference
    duration: float = PAPER_DURATION
    disturbance: bool = False
    preset: str = "paper"
    design: str | None = None
    gamma: float | None = None
    circle: bool = False
    seed: int = 0
    twin: TwinSettings | None = None
    pose: PosePolicy | None = None
    rig: RigSettings | None = None
    forearm: str | None = None
    gyro_damping: RateDampingSettings | None = None
    imus: SensorSet | None = None

    @property
    def gyro_imus(self) -> SensorSet | None:
        """The IMUs read in the loop, for the gyro damping or the IMU feedback (None:
        neither)."""
        if self.gyro_damping is None and self.feedback != "imu":
            return None
        return self.imus or SensorSet(seed=self.seed)

    gravity_ff: bool = False
    gravity_mode: str | None = None
    feedback: str = "camera"


def with_payload(p: WristParams, payload: bool) -> WristParams:
    """``p`` with the default hand at the tip (if ``payload``) or as it is."""
    return replace(p, payload=p.payload or PayloadParams()) if payload else p


def _run_rig(
    case: Case,
    gamma: float,
    disturbance: Disturbance | None,
    progress: Callable[[float], None] | None = None,
    make: ControllerFactory | None = None,
    plant: Callable[[WristParams], Plant] | None = None,
    on_gravity: Callable[[GravityReport], None] | None = None,
) -> SimResult:
    from softwrist.control.paths import CirclePath, LinePath
    from softwrist.simulation.controllers import DEFAULT_CONTROLLER, make_controller
    from softwrist.simulation.rig_loop import simulate_rig

    rig = case_rig(case)
    assert rig is not None  # a rig-loop case
    if make is not None:
        controller = make(case.model, gamma, rig)
    else:
        design = case.design or DEFAULT_CONTROLLER
        controller = make_controller(design, case.model, gamma, rig, pose=case.pose,
                                     gyro_damping=case.gyro_damping)  # fmt: skip
    path = CirclePath(gamma0=gamma) if case.circle else LinePath(case.reference, gamma)
    cc = case_plant(case)
    if case.gyro_imus is not None and isinstance(cc, WristParams):
        cc = CCPlant(cc)  # the gyros read the CC plant's own equations of motion
    gc = _gravity_control(case, controller)
    result = simulate_rig(
        plant(cc) if plant is not None and isinstance(cc, WristParams) else cc,
        controller if gc is None else gc, path, rig, case.duration, disturbance,
        motion_start=case.reference.t0, progress=progress, imus=case.gyro_imus,
        model=case.model,
    )  # fmt: skip
    if gc is None:
        return result
    rep = gc.report()
    if on_gravity is not None:
        on_gravity(rep)
    # the metrics are against the reference held: the mode's bend, clamped
    ux, uy = (np.interp(result.t, rep.t, rep.u_ref[:, i]) for i in range(2))
    return replace(result, ux_ref=ux, uy_ref=uy, alpha_ref=np.hypot(ux, uy),
                   alpha_dot_ref=np.gradient(np.hypot(ux, uy), result.t))  # fmt: skip


def _gravity_control(case: Case, controller: Controller2D) -> GravityControl | None:
    """The gravity modes around the robust ``controller`` when ``case`` asks for them."""
    if not case.gravity_ff and case.gravity_mode is None:
        return None
    from softwrist.control.holdable_clamp import HoldableClamp
    from softwrist.control.robust import RobustController
    from softwrist.simulation.gravity_source import socket_gravity

    if not isinstance(controller, RobustController):
        raise ConfigError("--gravity-ff and --mode need a robust design (--design robust)")
    if case.gravity_ff:
        controller.gravity = GravityFeedforward(controller.model)
    held = 0.0
    if case.plant.payload is not None and case.model.payload is not None:
        held = max(case.plant.payload.mass - case.model.payload.mass, 0.0)
    forearm = forearm_motion(case.forearm) if case.forearm is not None else None
    return GravityControl(
        controller, socket_gravity(case.plant, forearm, case.seed),
        case.gravity_mode or "relative", HoldableClamp(), held_mass=held,
    )  # fmt: skip


def _paper_loop(case: Case) -> bool:
    """True when ``case`` runs the paper's continuous-time loop, not the rig loop."""
    paper = case.preset == "paper" and case.design in (None, "paper") and not case.circle
    return paper and case.twin is None and case.forearm is None


def case_rig(case: Case) -> RigSettings | None:
    """The actuation and camera ``case`` runs on: its own ``rig``, or its preset's ("rig":
    :func:`~softwrist.simulation.rig.rig_preset` with its seed; "ideal": ideal parts); None for
    the paper's continuous-time loop (an ideal tension source, exact measurement)."""
    from softwrist.simulation.rig import ideal_preset, rig_preset

    if _paper_loop(case):
        return None
    rig = case.rig or (rig_preset(case.seed) if case.preset == "rig" else ideal_preset())
    return rig if case.feedback == rig.feedback else replace(rig, feedback=case.feedback)


def case_plant(case: Case) -> WristParams | Plant:
    """The simulated wrist of ``case``: the MuJoCo twin of ``case.plant`` (if ``case.twin``)
    or its parameters (the constant-curvature plant); on a moving base (``case.forearm``)
    the constant-curvature plant itself, with the motion."""
    forearm = forearm_motion(case.forearm) if case.forearm is not None else None
    if case.twin is None:
        return case.plant if forearm is None else CCPlant(case.plant, forearm)
    from softwrist.simulation.twin import WristTwin

    imus = case.gyro_imus
    at = None if imus is None else (imus.hand_offset, imus.base_offset)
    return WristTwin(case.plant, case.twin, forearm=forearm, imu=at)


def circle_direction_rmse(result: SimResult, case: Case) -> float | None:
    """RMSE of the tip direction after the circle's spin-up [deg] (None if not a circle)."""
    if not case.circle:
        return None
    from softwrist.control.paths import CirclePath, tip_direction_error

    path = CirclePath(gamma0=case.gamma or 0.0)
    steady = result.t >= path.steady_start
    u = np.column_stack([result.ux, result.uy])[steady]
    u_ref = path(result.t[steady])[0]
    return math.degrees(float(np.sqrt(np.mean(tip_direction_error(u, u_ref) ** 2))))


def check_gyro_case(case: Case, compiled: bool = False) -> None:
    """Refuse a case whose gyro damping or IMU feedback has no place to run (ConfigError): the
    paper's continuous-time loop, an exported C controller (``compiled``), a design other than
    the robust ones (damping), a model without the hand, a rig without steppers (feedback)."""
    from softwrist.simulation.controllers import DEFAULT_CONTROLLER, check_gyro_damping

    _check_feedback(case, compiled)
    if case.gyro_damping is None:
        return
    if _paper_loop(case) or compiled:
        raise ConfigError(
            "gyro damping runs in the rig loop with the Python robust design: use --preset rig "
            "or ideal and --backend python (the C export has no gyro damping yet)"
        )
    check_gyro_damping(case.design or DEFAULT_CONTROLLER, case.gyro_damping)
    if case.model.payload is None:
        raise ConfigError("gyro damping needs the hand on the controller's model (--payload): "
                          "the bare wrist has no S-bend mode")  # fmt: skip


def _check_feedback(case: Case, compiled: bool) -> None:
    """Refuse IMU feedback where it has nothing to run on (ConfigError): the paper's loop or an
    exported C controller, a rig without stepper motors (the estimator reads their step
    counts), a moving base on the CC plant (its IMUs are read on a fixed base), a controller's
    model without the hand (the estimator's load model)."""
    from softwrist.simulation.rig import FEEDBACKS
    from softwrist.simulation.sensors.imu_feed import check_imu_feedback

    if case.feedback not in FEEDBACKS:
        raise ConfigError(f"feedback {case.feedback!r}; allowed: {', '.join(FEEDBACKS)}")
    if case.feedback == "camera":
        return
    if _paper_loop(case) or compiled:
        raise ConfigError("--feedback imu runs in the rig loop with the Python design: use "
                          "--preset rig and --backend python")  # fmt: skip
    rig, imus = case_rig(case), case.gyro_imus
    assert rig is not None and imus is not None  # the rig loop; the feedback's IMUs
    check_imu_feedback(imus, rig)
    if case.forearm is not None and case.twin is None:
        raise ConfigError("--feedback imu with --forearm runs on the twin (--plant twin): the CC "
                          "plant's IMUs are read on a fixed base only")  # fmt: skip
    if case.model.payload is None:
        raise ConfigError("--feedback imu needs the hand on the controller's model (--payload): "
                          "the estimator's load model is the hand's")  # fmt: skip


def run_case(
    case: Case,
    progress: Callable[[float], None] | None = None,
    make: ControllerFactory | None = None,
    plant: Callable[[WristParams], Plant] | None = None,
    on_gravity: Callable[[GravityReport], None] | None = None,
) -> tuple[SimResult, Metrics]:
    """Simulate one case; returns the result and its metrics (``progress``: called with the
    simulated time [s] as the run goes; ``make``: builds the controller of a rig-loop case
    from (model, gamma, rig) instead of the registry, e.g. the exported C controller;
    ``plant``: builds the constant-curvature plant of a rig-loop case from its parameters,
    e.g. the compiled one; ``on_gravity``: called with what the gravity modes did to the
    reference, :class:`~softwrist.control.gravity_control.GravityReport`)."""
    if case.motion not in MOTIONS:
        raise ConfigError(f"unknown motion {case.motion!r}; allowed: {', '.join(MOTIONS)}")
    if case.preset not in ("paper", "rig", "ideal"):
        raise ConfigError(f"unknown preset {case.preset!r}; allowed: paper, rig, ideal")
    gamma = MOTIONS[case.motion] if case.gamma is None else case.gamma
    scenario = Scenario(
        motion=case.motion,
        gamma=gamma,
        reference=case.reference,
        duration=case.duration,
        disturbance=Disturbance() if case.disturbance else None,
    )
    if case.disturbance and scenario.disturbance and scenario.disturbance.start >= case.duration:
        raise ConfigError(f"--duration {case.duration:g} s ends before the disturbance at 2 s")
    if case.twin is not None and case.preset == "paper":
        raise ConfigError(
            "the twin plant runs in the rig loop: use --preset rig (steppers, camera) or "
            "--preset ideal (ideal source, exact measurement) with --plant twin"
        )
    if _paper_loop(case) and make is not None:
        raise ConfigError(
            "the paper preset runs the ID-MPC's inner loop in continuous time, as Simulink did; "
            "another controller backend needs --preset rig or ideal"
        )
    check_gyro_case(case, make is not None)
    if _paper_loop(case):
        controller = IDMPC(case.model, case.controller, gamma=gamma)
        result = simulate(case.plant, controller, scenario, progress)
    else:
        result = _run_rig(case, gamma, scenario.disturbance, progress, make, plant, on_gravity)
    return result, compute_metrics(result)


def paper_study_cases(
    wrist: WristParams, printed: WristParams, settings: IDMPCSettings, reference: Reference
) -> list[Case]:
    """The paper's study: four motions, the disturbance test (with the hand, see below) and
    the paper-printed model as the controller's model against the consistent plant.

    The disturbance test carries the 0.4 kg hand: on the bare wrist (M ~ 1.3e-5 kg m^2) the
    2 N, 10 ms pulse is a velocity kick of about 100 rad/s that saturates the tendons.
    """
    cases = [Case(m, m, wrist, wrist, settings, reference) for m in MOTIONS]
    hand = with_payload(wrist, True)
    cases.append(
        Case("ulnar + 2 N pulse (hand)", "ulnar", hand, hand, settings, reference, disturbance=True)
    )
    cases.append(Case("ulnar, paper-printed model", "ulnar", wrist, printed, settings, reference))
    return cases


def paper_rig_cases(
    wrist: WristParams, settings: IDMPCSettings, reference: Reference, seed: int = 0
) -> list[Case]:
    """The paper's hardware experiment on the virtual rig: its ID-MPC (``design`` "paper")
    with the hand, steppers on series-elastic tendons and the 30 Hz camera with its latency
    (``preset`` "rig"), on the MuJoCo twin with the paper-rig imperfections
    (:func:`~softwrist.simulation.mjcf.twin_paper_rig`): the four motions and the 2 N push.

    The steppers go to the travel of the tensions at the reference pose (``pose``
    "reference"), x = B^T u_ref + F / k_t: the paper's rig had no tension sensor, so its
    tensions reached the tendons only as motor positions, computed in MATLAB ahead of the
    camera's delayed frames (docs/twin.md, "The paper's rig").
    """
    hand = with_payload(wrist, True)
    base = Case("rig: ulnar", "ulnar", hand, hand, settings, reference, preset="rig",
                design="paper", seed=seed, twin=twin_paper_rig(), pose="reference")  # fmt: skip
    cases = [replace(base, name=f"rig: {m}", motion=m) for m in MOTIONS]
    return [*cases, replace(base, name="rig: ulnar + 2 N push", disturbance=True)]
