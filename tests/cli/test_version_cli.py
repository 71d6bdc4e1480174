"""softwrist --version: the package version, and the git revision in a checkout."""

from __future__ import annotations

import importlib.metadata
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import softwrist
from softwrist.provenance import git_revision, version_string

PACKAGE = Path(softwrist.__file__).resolve().parent


def test_version_option_prints_version_and_revision_and_exits_0() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "softwrist.cli.main", "--version"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip()
    assert line.startswith(f"softwrist {importlib.metadata.version('softwrist')}")
    assert softwrist.__version__ == importlib.metadata.version("softwrist")
    rev = git_revision()
    assert line == (f"softwrist {softwrist.__version__}" + (f" (git {rev})" if rev else ""))


@pytest.mark.skipif(shutil.which("git") is None, reason="needs git")
def test_revision_is_the_checkouts_head(tmp_path: Path) -> None:
    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(tmp_path), *args], capture_output=True, text=True, check=True
        ).stdout.strip()

    assert git_revision(tmp_path) is None  # not a checkout
    assert version_string(tmp_path) == f"softwrist {softwrist.__version__}"
    git("init", "-q")
    (tmp_path / "f.txt").write_text("1\n")
    git("add", "f.txt")
    git("-c", "user.name=t", "-c", "user.email=t@example.org", "commit", "-q", "-m", "c")
    head = git("rev-parse", "--short", "HEAD")
    assert git_revision(tmp_path) == head
    assert version_string(tmp_path) == f"softwrist {softwrist.__version__} (git {head})"
    (tmp_path / "f.txt").write_text("2\n")
    assert git_revision(tmp_path) == f"{head}-dirty"
