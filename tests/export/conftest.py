"""Fixtures of the export tests: the C compiler (skip without one), a build cache per test
session and the C QP solver as a Python design's solver."""

from __future__ import annotations

import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from softwrist.export.qp_solver import CQPModel, build_qp_shared


@pytest.fixture(scope="session")
def compiler() -> str:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc)")
    return cc


@pytest.fixture(scope="session")
def build_cache(tmp_path_factory: pytest.TempPathFactory, compiler: str) -> Path:
    """A build cache of this session (the user's cache is left alone)."""
    return tmp_path_factory.mktemp("export-cache")


@pytest.fixture(scope="session")
def c_qp(tmp_path_factory: pytest.TempPathFactory, compiler: str) -> Callable[[], CQPModel]:
    """Makes the exported C QP solver as a ``daqp.Model`` (for :func:`qp_backend`): a Python
    design built inside ``with qp_backend(c_qp)`` solves its QPs with sw_qp.c (the largest QP
    of the designs: 6 variables, 46 constraints)."""
    so = build_qp_shared(tmp_path_factory.mktemp("sw_qp"), nmax=8, mmax=64)
    return lambda: CQPModel(so, 8)
