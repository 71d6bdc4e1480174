"""Fixtures of the export tests: DAQP's C sources (fetched once into the user cache) and a
build cache per test session."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from softwrist.export.daqp_source import daqp_csrc
from softwrist.export.errors import ExportError


@pytest.fixture(scope="session")
def csrc() -> Path:
    if shutil.which("cc") is None:
        pytest.skip("no C compiler (cc)")
    try:
        return daqp_csrc()
    except ExportError as exc:
        pytest.skip(f"DAQP's C sources unavailable: {exc}")


@pytest.fixture(scope="session")
def build_cache(tmp_path_factory: pytest.TempPathFactory, csrc: Path) -> Path:
    """A build cache whose DAQP sources are the user cache's (no second download)."""
    root = tmp_path_factory.mktemp("export-cache")
    shutil.copytree(csrc.parent, root / csrc.parent.name)
    return root
