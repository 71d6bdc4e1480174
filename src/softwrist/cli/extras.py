"""The optional extras a command line asks for, found before any work starts.

``--format mcap`` needs the ``logs`` extra, ``--design nmpc`` the ``nmpc`` extra, ``--ros`` the
``ros`` extra. :func:`check_extras` is run by the dispatcher for every command after its
arguments are parsed and before it starts, so a missing package is one line naming the pip
command (exit status 2), never a traceback after the run or a half-written folder.
"""

from __future__ import annotations

import argparse
import importlib.util

from softwrist.errors import ConfigError

__all__ = ["DESIGN_EXTRAS", "EXTRAS", "FORMAT_EXTRAS", "check_extras", "require_extra"]

#: The optional extras of ``pyproject.toml`` and the top-level modules each one provides.
EXTRAS: dict[str, tuple[str, ...]] = {
    "campaign": ("distributed", "pyarrow", "SALib"),
    "logs": ("mcap", "mcap_ros2"),
    "nmpc": ("casadi",),
    "ros": ("rclpy", "std_msgs", "geometry_msgs"),
    "video": ("av",),
}


def _importable(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent that fails, or a module whose spec is None
        return False


def require_extra(extra: str, what: str) -> None:
    """Raise ConfigError unless every module of the extra ``extra`` can be imported.

    Found with :func:`importlib.util.find_spec`: nothing is imported, so the check costs
    microseconds and runs with the argument checks, before any work starts.

    Parameters
    ----------
    extra : str
        A key of :data:`EXTRAS`.
    what : str
        What needs it, as the user asked for it (``"--format mcap"``), for the message.

    Raises
    ------
    ConfigError
        ``"--format mcap needs the 'logs' extra (mcap not installed): pip install
        'softwrist[logs]'"``.
    """
    missing = [m for m in EXTRAS[extra] if not _importable(m)]
    if missing:
        raise ConfigError(
            f"{what} needs the '{extra}' extra ({', '.join(missing)} not installed): "
            f"pip install 'softwrist[{extra}]'"
        )


#: The extra each ``--format`` and ``--design`` value needs (none: in the core install).
FORMAT_EXTRAS = {"mcap": "logs"}
DESIGN_EXTRAS = {"nmpc": "nmpc"}


def check_extras(args: argparse.Namespace) -> None:
    """Raise ConfigError if the command line asks for an extra that is not installed.

    The one check of every command, made by the dispatcher before the command runs: the
    ``--format``, ``--design`` and ``--ros`` of any command that has them
    (:func:`require_extra` names the extra to install).
    """
    fmt, design = getattr(args, "format", None), getattr(args, "design", None)
    if fmt in FORMAT_EXTRAS:
        require_extra(FORMAT_EXTRAS[fmt], f"--format {fmt}")
    for name in design if isinstance(design, list) else [design]:  # repeatable in tac
        if name in DESIGN_EXTRAS:
            require_extra(DESIGN_EXTRAS[name], f"--design {name}")
    if getattr(args, "ros", None):
        require_extra("ros", "--ros")
