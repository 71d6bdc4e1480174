"""``softwrist --version``: the package version and, from a git checkout, the revision."""

from __future__ import annotations

import argparse
import subprocess
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from softwrist import __version__

__all__ = ["VersionAction", "git_revision", "version_string"]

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


class VersionAction(argparse.Action):
    """``--version``: print :func:`version_string` and exit 0 (git runs only when asked)."""

    def __init__(self, option_strings: Sequence[str], dest: str, **kwargs: Any) -> None:
        kwargs.setdefault("help", "print the version (and the git revision) and exit")
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        print(version_string())
        parser.exit(0)
