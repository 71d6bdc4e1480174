"""The 30 deg circle at 0.5 Hz on the twin against tendon friction mu 0.2: the reversal lead of
the friction compensation (``RobustSettings.friction_lead``) brings the tip direction within
1 deg (docs/twin.md, "The reversal lead")."""

from __future__ import annotations

from dataclasses import replace
from functools import partial

import pytest

from softwrist.control.reference import Reference
from softwrist.control.robust import RobustController
from softwrist.io.config import load_wrist
from softwrist.io.controller_config import load_controller
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import robust_settings
from softwrist.simulation.mjcf import twin_paper_rig
from softwrist.simulation.rig import RigSettings
from softwrist.simulation.study import Case, circle_direction_rmse, run_case, with_payload


def _robust(
    overrides: dict[str, float], model: WristParams, gamma: float, rig: RigSettings
) -> RobustController:
    del gamma
    return RobustController(model, replace(robust_settings(rig), **overrides))


@pytest.mark.slow
def test_the_circle_against_friction_is_within_one_degree() -> None:
    """The hand, springs 1.0x with +-20 % spread, mu 0.2 and the friction identify reads of
    it (0.149), the CC length map: 0.68 deg with the lead, 1.17 deg with the sign switched at
    the plan's own reversal (measured)."""
    cs = load_controller(None)
    wrist = with_payload(load_wrist(None), True)
    wrist = replace(wrist, tendons=replace(wrist.tendons, friction=0.149))
    ref = Reference(kind="quintic", target=cs.reference.target, duration=cs.reference.move_time)
    twin = replace(twin_paper_rig(), friction=0.2, stiffness_scale=1.0, stiffness_spread=0.2,
                   damping_ratio=0.1, seed=0)  # fmt: skip
    case = Case("circle mu 0.2", "ulnar", wrist, wrist, cs.controller, ref, 6.0, preset="rig",
                circle=True, twin=twin)  # fmt: skip
    deg = {}
    for lead in (0.1, 0.0):
        result, _ = run_case(case, make=partial(_robust, {"friction_lead": lead}))
        rmse = circle_direction_rmse(result, case)
        assert rmse is not None
        deg[lead] = rmse
    assert deg[0.1] < 0.9
    assert deg[0.0] > 1.1
