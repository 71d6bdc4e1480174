"""Safety supervisor checks, the safe-stop ramp and the displacement command."""

from __future__ import annotations

import math

import numpy as np
import pytest

from softwrist.errors import ConfigError
from softwrist.hardware.codec import StatusFlag, StatusReply
from softwrist.hardware.safety import (
    SafetyLimits,
    SafetySupervisor,
    pretension_steps,
    ramp_targets,
    targets_for_tensions,
)
from softwrist.model.actuation import StepperConfig, TendonSpringConfig, steps_for_tension
from softwrist.model.params import TendonParams
from softwrist.model.tendons import tendon_lengths_from_curvature

STEPPER, SPRING, TENDONS = StepperConfig(), TendonSpringConfig(), TendonParams()
OK = dict(alpha=0.3, alpha_dot=0.1, v=1.0, tensions=[1, 2, 1, 2], targets=[10, 20, 30, 40])


def check(**changes: object) -> str | None:
    sup = SafetySupervisor(SafetyLimits(), STEPPER)
    args = {**OK, "marker_age_s": 0.0, **changes}
    return sup.check(**args)  # type: ignore[arg-type]


def test_nominal_numbers_pass() -> None:
    assert check() is None


@pytest.mark.parametrize(
    ("changes", "start"),
    [
        ({"alpha": math.nan}, "non-finite"),
        ({"tensions": [1, math.inf, 1, 1]}, "non-finite"),
        ({"targets": [0, 0, math.nan, 0]}, "non-finite"),
        ({"alpha": -0.8}, "bending limit"),
        ({"tensions": [1, 31, 1, 1]}, "tension limit"),
        ({"targets": [0, 7000, 0, 0]}, "motor limit"),
        ({"marker_age_s": 0.51}, "marker lost"),
    ],
)
def test_each_limit_gives_its_reason(changes: dict[str, object], start: str) -> None:
    reason = check(**changes)
    assert reason is not None and reason.startswith(start)


def test_device_flags_are_checked() -> None:
    ok = StatusReply(1, (0, 0, 0, 0), int(StatusFlag.ENABLED), 0)
    assert SafetySupervisor.check_status(ok) is None
    for flag, word in ((StatusFlag.WATCHDOG, "watchdog"), (StatusFlag.ESTOP, "emergency"),
                       (StatusFlag(0), "disabled")):  # fmt: skip
        reason = SafetySupervisor.check_status(StatusReply(1, (0, 0, 0, 0), int(flag), 0))
        assert reason is not None and word in reason


def test_limits_are_validated() -> None:
    with pytest.raises(ConfigError, match="alpha_max"):
        SafetyLimits(alpha_max=2.0)
    with pytest.raises(ConfigError, match="lost_marker_timeout_s"):
        SafetyLimits(lost_marker_timeout_s=0.0)
    assert SafetyLimits(lost_marker_timeout_s=math.inf).lost_marker_timeout_s == math.inf


def test_displacement_command_is_length_change_plus_stretch() -> None:
    u = np.array([0.4, -0.1])
    f = np.array([1.0, 5.0, 2.0, 0.0])
    steps = targets_for_tensions(f, u, TENDONS, STEPPER, SPRING)
    q = tendon_lengths_from_curvature(u[0], u[1], TENDONS)
    assert np.array_equal(np.rint(steps), steps_for_tension(f, q, STEPPER, SPRING))
    stretch = steps / STEPPER.steps_per_metre - q
    assert np.allclose(SPRING.k_t_n_per_m * stretch, f)


def test_ramp_ends_at_pretension() -> None:
    goal = pretension_steps(1.0, np.zeros(2), TENDONS, STEPPER, SPRING)
    ramp = ramp_targets([100.0, 0.0, math.nan, 50.0], goal, 4)
    assert len(ramp) == 4 and np.allclose(ramp[-1], goal)
    assert np.allclose(
        ramp[0], [100 + (goal[0] - 100) / 4, goal[1] / 4, goal[2], 50 + (goal[3] - 50) / 4]
    )
