"""The project's exception hierarchy.

Every error a user can cause derives from :class:`SoftWristError`, so the command line can turn
any of them into a one-line message and exit status 2.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "DeviceError",
    "MismatchWarning",
    "ModelError",
    "SoftWristError",
    "SolverError",
]


class SoftWristError(Exception):
    """Base class of every error raised on purpose by softwrist."""


class ConfigError(SoftWristError, ValueError):
    """A parameter or setting is invalid; the message names the field, the value and the range."""


class ModelError(SoftWristError):
    """The model was evaluated outside its domain (for example a singular actuation map)."""


class SolverError(SoftWristError):
    """A numerical solver failed in a way the caller asked to be told about."""


class DeviceError(SoftWristError):
    """A hardware device (serial port, camera) failed, timed out or sent invalid data."""


class MismatchWarning(UserWarning):
    """Data that do not fit the settings they are processed with (frames noisier or at another
    rate than a controller's observer assumes, images off the tracker's tone curve); the
    message says what to set."""
