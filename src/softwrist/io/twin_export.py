"""Write the MuJoCo twin's model (MJCF) to a file, for MuJoCo's viewer or other tools."""

from __future__ import annotations

from pathlib import Path

from softwrist.errors import ConfigError
from softwrist.model.params import WristParams
from softwrist.simulation.mjcf import TwinSettings, mjcf_from_params

__all__ = ["export_mjcf"]


def export_mjcf(
    params: WristParams,
    path: str | Path,
    settings: TwinSettings | None = None,
    tendon_stiffness: float = 2000.0,
) -> Path:
    """Write the twin of ``params`` as MJCF to ``path`` and return the path.

    Parameters
    ----------
    params : WristParams
        The wrist.
    path : str or Path
        The ``.xml`` file to write (its folder must exist).
    settings : TwinSettings, optional
        Imperfections and integration (default :class:`TwinSettings`).
    tendon_stiffness : float
        Series-elastic tendon stiffness k_t [N/m] of the dead-band tendon springs (written
        slack); the motor actuators pull the tendons in the viewer.

    Raises
    ------
    ConfigError
        If the folder does not exist or the file cannot be written.
    """
    out = Path(path)
    text = mjcf_from_params(params, settings or TwinSettings(), tendon_stiffness)
    if not out.parent.is_dir():
        raise ConfigError(f"--out {out}: the folder {out.parent} does not exist")
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot write the file ({exc.strerror})") from None
    return out
