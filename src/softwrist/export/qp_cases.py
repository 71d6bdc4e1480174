"""The QPs the designs solve in closed loop: the problem set the C solver is checked and timed on.

:func:`closed_loop_qps` runs the paper design (``IDMPC`` through its planar adapter) and the
default robust design through the suite's scenarios (the paper move, the circle on a mismatched
plant, a tip push, the robust design's friction compensation, and two moves that drive the
constraints: 80 degrees, a 60 degree step) and returns every solver that solved, with its
solves in order (see :func:`softwrist.control.qp_record.recording`).
"""

from __future__ import annotations

import math
from dataclasses import replace

from softwrist.control.command import PathLike
from softwrist.control.paths import CirclePath, LinePath
from softwrist.control.qp_record import RecordedSolver, recording
from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller, robust_settings
from softwrist.simulation.rig import RigSettings, ideal_preset, rig_preset
from softwrist.simulation.rig_loop import simulate_rig
from softwrist.simulation.scenarios import Disturbance

__all__ = ["closed_loop_qps"]


def closed_loop_qps(duration: float = 1.5) -> list[RecordedSolver]:
    """Every QP solver of both designs over the closed-loop scenarios, with its solves.

    Parameters
    ----------
    duration : float
        Length of each run [s] (the push comes at a third of it).

    Returns
    -------
    list of RecordedSolver
        The solvers that solved at least once, in order of setup.
    """
    model = WristParams()
    mismatched = replace(model, stiffness=1.3 * model.stiffness, disc_mass=1.5 * model.disc_mass)
    push = Disturbance(start=duration / 3, magnitude=5.0)
    cases: list[tuple[RigSettings, PathLike, WristParams, Disturbance | None]] = [
        (ideal_preset(), LinePath(), model, None),
        (rig_preset(seed=1), CirclePath(), mismatched, None),
        (rig_preset(seed=2), LinePath(), model, push),
        (ideal_preset(), LinePath(Reference(target=math.radians(80))), model, None),
        (rig_preset(seed=3), LinePath(Reference(kind="step", target=math.radians(60))), model,
         None),
    ]  # fmt: skip
    with recording() as solvers:
        for rig, path, plant, force in cases:
            for name in ("paper", "robust"):
                ctrl = make_controller(name, model, 0.0, rig)
                simulate_rig(plant, ctrl, path, rig, duration, disturbance=force)
        rig = rig_preset(seed=5)
        robust = RobustController(model, replace(robust_settings(rig), friction=0.3))
        simulate_rig(model, robust, CirclePath(), rig, duration)
    return [r for r in solvers if r.solves]
