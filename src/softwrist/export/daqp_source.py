"""DAQP's C sources, taken from its source distribution on PyPI at export time.

The version is the installed Python ``daqp``'s, so the exported solver is the one the Python
controller uses. The sdist is fetched once with pip into a cache folder
(``~/.cache/softwrist/daqp-<version>``) or read from a given ``.tar.gz``; only its ``csrc``
tree and ``LICENSE`` are extracted.
"""

from __future__ import annotations

import importlib.metadata
import os
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from softwrist.export.errors import ExportError

__all__ = ["cache_root", "daqp_csrc", "daqp_version"]


def daqp_version() -> str:
    """Version of the installed Python ``daqp``."""
    return importlib.metadata.version("daqp")


def cache_root() -> Path:
    """``$XDG_CACHE_HOME/softwrist`` (default ``~/.cache/softwrist``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "softwrist"


def _extract(archive: Path, dest: Path) -> None:
    """Extract ``*/csrc/**`` and ``*/LICENSE`` of the sdist into ``dest``."""
    try:
        with tarfile.open(archive, "r:gz") as tar:
            members = []
            for m in tar.getmembers():
                parts = Path(m.name).parts
                if len(parts) >= 2 and (parts[1] == "csrc" or parts[1:] == ("LICENSE",)):
                    if not (m.isfile() or m.isdir()) or ".." in parts:
                        continue
                    m.name = str(Path(*parts[1:]))
                    members.append(m)
            tmp = Path(tempfile.mkdtemp(prefix=".daqp-", dir=dest.parent))
            tar.extractall(tmp, members=members, filter="data")
    except (OSError, tarfile.TarError) as exc:
        raise ExportError(f"cannot read DAQP's source archive {archive}: {exc}") from None
    if not (tmp / "csrc/include/api.h").exists():
        raise ExportError(f"{archive} has no csrc/include/api.h: not DAQP's source distribution")
    tmp.rename(dest)


def daqp_csrc(sdist: str | Path | None = None, cache: Path | None = None) -> Path:
    """DAQP's ``csrc`` directory, fetched into the cache on first use.

    Parameters
    ----------
    sdist : path or None
        A ``daqp-<version>.tar.gz`` to use instead of downloading it.
    cache : Path or None
        Cache folder (default :func:`cache_root`).

    Raises
    ------
    ExportError
        When the sources can be neither found, downloaded nor read (one line, with the cause).
    """
    ver = daqp_version()
    root = cache or cache_root()
    dest = root / f"daqp-{ver}"
    if (dest / "csrc/include/api.h").exists():
        return dest / "csrc"
    root.mkdir(parents=True, exist_ok=True)
    if sdist is not None:
        _extract(Path(sdist), dest)
        return dest / "csrc"
    with tempfile.TemporaryDirectory(dir=root) as tmp:
        cmd = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps"]
        cmd += ["--no-binary", ":all:", f"daqp=={ver}", "-d", tmp]
        run = subprocess.run(cmd, capture_output=True, text=True, check=False)
        archives = sorted(Path(tmp).glob("daqp-*.tar.gz"))
        if run.returncode != 0 or not archives:
            why = (run.stderr.strip().splitlines() or ["no archive"])[-1]
            raise ExportError(
                f"cannot fetch DAQP {ver}'s C sources (pip download daqp=={ver} --no-binary "
                f":all:): {why}; pass --daqp-sdist daqp-{ver}.tar.gz"
            )
        _extract(archives[0], dest)
    return dest / "csrc"
