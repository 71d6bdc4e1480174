"""The README's Python example and its first session run as written."""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

from softwrist.errors import MismatchWarning


def test_readme_python_example_runs(capsys) -> None:  # type: ignore[no-untyped-def]
    """Every Python block of the README as written. The default design's loop must beat its
    camera: a loop that put the wrist on each frame would keep the frame's error, RMSE sigma
    sqrt(2) of the 2-vector for ``noise`` = sigma per axis; the design filters the frames, so
    its RMSE against the reference is below sigma. Built without a rig and fed a frame every
    period, it is told nothing is amiss (no ``MismatchWarning``)."""
    text = (Path(__file__).parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert blocks
    spaces = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", MismatchWarning)
        for code in blocks:
            space: dict[str, object] = {}
            exec(compile(code, "README.md", "exec"), space)
            spaces.append(space)
    out = capsys.readouterr().out
    assert out.count("v = ") == 3
    loops = [sp for sp in spaces if "rmse" in sp]
    assert len(loops) == 1, "README: one Python block runs the default design in a loop"
    loop = loops[0]
    assert loop["noise"] == pytest.approx(1e-3)
    assert isinstance(loop["rmse"], float) and 0.0 < loop["rmse"] < loop["noise"]


README = Path(__file__).parents[1] / "README.md"


def readme_path() -> list[tuple[str, int]]:
    """The commands of the README's first-session block, in order, with the exit status each
    one's comment promises ("exit 1: ..."), 0 otherwise."""
    text = README.read_text()
    block = re.search(r"<!-- readme-path -->\n```sh\n(.*?)```", text, flags=re.S)
    assert block, "README.md has no <!-- readme-path --> block"
    out = []
    for line in block.group(1).splitlines():
        command, _, comment = line.partition("#")
        if command.strip():
            status = re.match(r"\s*exit (\d+)", comment)
            out.append((command.strip(), int(status.group(1)) if status else 0))
    return out


def _files(folder: Path) -> dict[str, tuple[int, bytes]]:
    """Every file under ``folder``: its size and content, by relative path."""
    return {str(p.relative_to(folder)): (p.stat().st_size, p.read_bytes())
            for p in sorted(folder.rglob("*")) if p.is_file()}  # fmt: skip


def test_readme_path_runs_in_order(tmp_path: Path) -> None:
    """Every command of the README's first session, in order, in a fresh folder, through the
    installed command line, none changing a file an earlier one wrote; then what their
    comments promise."""
    commands = readme_path()
    assert len(commands) >= 8
    env = {**os.environ, "MPLBACKEND": "Agg"}
    for command, status in commands:
        argv = shlex.split(command)
        assert argv[0] == "softwrist"
        before = _files(tmp_path)
        done = subprocess.run([sys.executable, "-m", "softwrist.cli.main", *argv[1:]], cwd=tmp_path,
                              capture_output=True, text=True, timeout=600, env=env)  # fmt: skip
        assert done.returncode == status, f"{command}: exit {done.returncode}\n{done.stderr}"
        assert "Traceback" not in done.stderr, done.stderr
        after = _files(tmp_path)
        changed = [p for p, stamp in before.items() if after.get(p) != stamp]
        assert not changed, f"{command} overwrote an earlier output: {changed}"
    reruns = [c for c, _ in commands if c.startswith("softwrist rerun")]
    assert len(reruns) >= 2  # a simulation and the rig run, each compared with its original
    fitted = tomllib.loads((tmp_path / "fitted.toml").read_text())
    assert fitted["wrist"]["stiffness_N_m_per_rad"] == pytest.approx(0.35, rel=1e-3)
    rig = tomllib.loads((tmp_path / "fitted-rig.toml").read_text())
    assert rig["wrist"]["stiffness_N_m_per_rad"] == pytest.approx(0.35, rel=0.1)
    diverged = json.loads(
        (tmp_path / "out/simulate-ulnar-ideal-paper-kb=0.35/metrics.json").read_text()
    )
    assert diverged["diverged"] is True
    circle = json.loads(
        (tmp_path / "out/simulate-ulnar-rig-robust-circle/metrics.json").read_text()
    )
    assert circle["tip_direction_rmse_deg"] < 1.0
    assert (tmp_path / "frame.png").stat().st_size > 1000
    assert (tmp_path / "exported" / "Makefile").exists()
