"""Where a result came from: the softwrist version, the git revision, the interpreter and the
numerical libraries. Written into every ``metrics.json`` and log sidecar, so a figure can be
traced to the code that made it. git runs only when asked (and not at import)."""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
from pathlib import Path

from softwrist import __version__

__all__ = ["git_revision", "provenance", "version_string"]

_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _git(directory: Path, *args: str) -> str | None:
    """Output of ``git -C directory args``, or None if git is missing or fails."""
    try:
        out = subprocess.run(
            ["git", "-C", str(directory), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_revision(directory: Path = _PACKAGE_DIR) -> str | None:
    """Short commit hash of the git checkout holding ``directory`` (``-dirty`` if it has
    uncommitted changes to tracked files), or None outside a git work tree."""
    if _git(directory, "rev-parse", "--is-inside-work-tree") != "true":
        return None
    rev = _git(directory, "rev-parse", "--short", "HEAD")
    if not rev:
        return None
    status = _git(directory, "status", "--porcelain", "--untracked-files=no")
    return f"{rev}-dirty" if status else rev


def version_string(directory: Path = _PACKAGE_DIR) -> str:
    """``softwrist X.Y.Z``, followed by ``(git REV)`` when run from a git checkout."""
    rev = git_revision(directory)
    return f"softwrist {__version__}" + (f" (git {rev})" if rev else "")


def _dist_version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def provenance() -> dict[str, str | None]:
    """The softwrist version, git revision (None outside a checkout), Python, platform and
    the versions of numpy, scipy and daqp."""
    return {
        "softwrist": __version__,
        "git_revision": git_revision(),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "numpy": _dist_version("numpy"),
        "scipy": _dist_version("scipy"),
        "daqp": _dist_version("daqp"),
    }
