"""The export's output folder: nothing written through a symbolic link, every file replaced
whole, and an output path that cannot be a folder refused before any work."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from softwrist.cli.main import main
from softwrist.errors import ConfigError
from softwrist.export.design import PaperDesign, paper_design
from softwrist.export.generate import write_library
from softwrist.model.params import WristParams


@pytest.fixture(scope="module")
def design() -> PaperDesign:
    return paper_design(WristParams())


def _export_err(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(["export", *argv])
    return code, capsys.readouterr().err.strip()


@pytest.mark.parametrize("link", ["Makefile", "README.md", "src/sw_qp.c", "include"])
def test_a_link_in_the_output_is_refused_and_its_target_untouched(
    design: PaperDesign,
    compiler: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    link: str,
) -> None:
    out, target = tmp_path / "out", tmp_path / "elsewhere"
    (target / "daqp").mkdir(parents=True)
    (target / "daqp/keep.txt").write_text("mine\n")
    (out / "src").mkdir(parents=True)
    os.symlink(target / "daqp/keep.txt" if "." in link else target, out / link)
    code, err = _export_err(capsys, "--out", str(out))
    assert code == 2 and len(err.splitlines()) == 1
    assert f"{out / link} is a symbolic link" in err
    with pytest.raises(ConfigError, match="symbolic link"):
        write_library(design, out)
    assert (target / "daqp/keep.txt").read_text() == "mine\n"
    assert sorted(p.name for p in target.rglob("*")) == ["daqp", "keep.txt"]


def test_a_second_export_replaces_each_file_whole(
    design: PaperDesign, compiler: str, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    write_library(design, out)
    readme = out / "README.md"
    readme.write_text("old\n")
    os.link(readme, tmp_path / "readme-link")  # the same inode under another name
    write_library(design, out)
    assert (tmp_path / "readme-link").read_text() == "old\n"  # not written in place
    assert readme.read_text().startswith("# softwrist exported controller")
    assert [p for p in out.rglob("*") if p.name.startswith(".")] == []


@pytest.mark.parametrize("where", ["file", "proc"])
def test_an_out_that_cannot_be_a_folder_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    if where == "proc" and not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    f = tmp_path / "FILE"
    f.write_text("x")
    out = f / "x" if where == "file" else Path("/proc/softwrist-export-test")
    code, err = _export_err(capsys, "--out", str(out))
    assert code == 2, err
    assert f"--out {out}" in err and len(err.splitlines()) == 1
    assert f.read_text() == "x"
