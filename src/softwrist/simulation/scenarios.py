"""Simulation scenarios: the paper's motions, references, disturbance and measurement.

The four motions of the paper start straight and bend to 35 degrees in one anatomical
direction: ulnar (gamma = 0), flexion (90 deg), radial (180 deg), extension (270 deg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from softwrist.control.reference import Reference
from softwrist.errors import ConfigError
from softwrist.model.params import check_range

__all__ = [
    "MAX_DURATION_S",
    "MOTIONS",
    "Disturbance",
    "Scenario",
    "SensorSettings",
    "check_duration",
    "paper_scenario",
]

#: Azimuth of the bending plane of each motion [rad].
MOTIONS = {
    "ulnar": 0.0,
    "flexion": math.pi / 2,
    "radial": math.pi,
    "extension": 3 * math.pi / 2,
}

#: Reference move time that reproduces the paper's figures (docs/model.md Section 9.1) [s].
PAPER_MOVE_TIME = 1.3
#: Run length of the paper study [s]: docs/model.md Section 8 suggests 6-8 s; 10 s lets the slow
#: tail reach the paper's final error (RMSE and final error fall as the run gets longer).
PAPER_DURATION = 10.0
#: Longest run a scenario may have [s] (an hour of simulated time).
MAX_DURATION_S = 3600.0


def check_duration(name: str, value: float) -> float:
    """Return the run length ``value`` [s] if it is in (0, :data:`MAX_DURATION_S`], else raise
    ConfigError naming ``name`` (the one rule of every run length: scenarios and campaigns)."""
    return check_range(name, value, 0.0, MAX_DURATION_S, low_open=True, unit="s")


@dataclass(frozen=True)
class Disturbance:
    """A force pulse at the tip (the paper's test: 2 N for 10 ms at t = 2 s).

    Attributes
    ----------
    magnitude : float
        Force [N]; its sign chooses the side.
    start, duration : float
        Pulse start and length [s].
    direction : {"in-plane", "out-of-plane"}
        In the bending plane perpendicular to the tip tangent (the paper's test), or normal
        to the bending plane.
    """

    magnitude: float = 2.0
    start: float = 2.0
    duration: float = 0.01
    direction: str = "in-plane"

    def __post_init__(self) -> None:
        check_range("disturbance.magnitude", self.magnitude, -100.0, 100.0, unit="N")
        check_range("disturbance.start", self.start, 0.0, unit="s")
        check_range("disturbance.duration", self.duration, 0.0, 10.0, low_open=True, unit="s")
        if self.direction not in ("in-plane", "out-of-plane"):
            raise ConfigError(
                f"disturbance.direction = {self.direction!r}; allowed 'in-plane', 'out-of-plane'"
            )


@dataclass(frozen=True)
class SensorSettings:
    """What the controller measures of the plant.

    Attributes
    ----------
    rate_hz : float or None
        Sample rate [Hz]; None measures continuously (exact, inside the integrator).
    latency_s : float
        Delay of each measurement [s].
    noise_std : float
        Standard deviation of white noise on the measured bending angles [rad].
    dropout : float
        Probability that a sample is lost (the last one is held).
    seed : int
        Seed of the noise and dropout generator.
    """

    rate_hz: float | None = None
    latency_s: float = 0.0
    noise_std: float = 0.0
    dropout: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.rate_hz is not None:
            check_range("sensor.rate_hz", self.rate_hz, 0.0, 1e6, low_open=True, unit="Hz")
        check_range("sensor.latency_s", self.latency_s, 0.0, 10.0, unit="s")
        check_range("sensor.noise_std", self.noise_std, 0.0, 1.0, unit="rad")
        check_range("sensor.dropout", self.dropout, 0.0, 1.0, high_open=True)
        if self.rate_hz is None and (self.latency_s or self.noise_std or self.dropout):
            raise ConfigError("sensor latency, noise and dropout need a sample rate (rate_hz)")

    @property
    def exact(self) -> bool:
        """True for continuous, exact measurement."""
        return self.rate_hz is None


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run.

    Attributes
    ----------
    motion : str
        Name of the motion (a key of ``MOTIONS`` or free text).
    gamma : float
        Azimuth of the bending plane [rad].
    reference : Reference
        The bending-angle reference.
    duration : float
        Length of the run [s].
    disturbance : Disturbance or None
        Tip force pulse.
    sensor : SensorSettings
        Frame model.
    log_rate_hz : float
        Rate of the logged uniform grid [Hz].
    """

    motion: str = "ulnar"
    gamma: float = 0.0
    reference: Reference = field(default_factory=Reference)
    duration: float = PAPER_DURATION
    disturbance: Disturbance | None = None
    sensor: SensorSettings = field(default_factory=SensorSettings)
    log_rate_hz: float = 1000.0

    def __post_init__(self) -> None:
        check_duration("duration", self.duration)
        check_range("log_rate_hz", self.log_rate_hz, 0.0, 1e6, low_open=True, unit="Hz")


def paper_scenario(
    motion: str,
    *,
    disturbance: bool = False,
    kind: str = "quintic",
    move_time: float = PAPER_MOVE_TIME,
    duration: float = PAPER_DURATION,
    target: float = math.radians(35.0),
) -> Scenario:
    """The paper's test: straight to ``target`` [rad] in the ``motion`` plane in ``move_time``."""
    if motion not in MOTIONS:
        raise ConfigError(f"unknown motion {motion!r}; allowed: {', '.join(MOTIONS)}")
    ref = Reference(kind=kind, start=0.0, target=target, duration=move_time)  # type: ignore[arg-type]
    return Scenario(
        motion=motion,
        gamma=MOTIONS[motion],
        reference=ref,
        duration=duration,
        disturbance=Disturbance() if disturbance else None,
    )
