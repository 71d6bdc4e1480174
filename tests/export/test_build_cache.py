"""The build cache under concurrent processes: one compiles, the others load its result."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest
from together import run_together

CODE = """
from pathlib import Path
from softwrist.export.compiled_plant import CompiledCCPlant
from softwrist.model.params import WristParams
CompiledCCPlant(WristParams(), Path(sys.argv[3]))
"""


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler (cc)")
def test_concurrent_builds_compile_once_and_leave_no_temporary_folders(tmp_path: Path) -> None:
    log = tmp_path / "cc.log"
    cc = tmp_path / "cc-logged"
    cc.write_text(f'#!/bin/sh\necho "$*" >> {log}\nexec cc "$@"\n')
    cc.chmod(0o755)
    cache = tmp_path / "cache"
    runs = run_together(CODE, [[str(cache)]] * 3, tmp_path, {**os.environ, "CC": str(cc)})
    assert [r[0] for r in runs] == [0, 0, 0], [r[2] for r in runs]
    links = [line for line in log.read_text().splitlines() if line.startswith("-shared")]
    assert len(links) == 1
    folders = sorted(p.name for p in cache.iterdir() if p.is_dir())
    assert len(folders) == 1 and folders[0].startswith("build-")
    assert (cache / folders[0] / "libsoftwrist_controller.so").is_file()
    assert not [p for p in cache.iterdir() if p.name.endswith(".part")]
