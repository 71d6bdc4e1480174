"""The campaign command line: the missing extra, the help of each form, and the progress bar
that says what the workers do (no ETA) until the first task finishes."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from softwrist.campaign import runner
from softwrist.campaign.spec import load_spec
from softwrist.cli.main import main


@pytest.mark.parametrize("missing", ["distributed", "pyarrow", "SALib"])
@pytest.mark.parametrize("form", [["mismatch", "--out", "OUT"], ["report", "OUT"]])
def test_without_the_campaign_extra_every_form_exits_2_naming_the_install(
    missing: str, form: list[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    monkeypatch.setitem(sys.modules, missing, None)  # find_spec: not installed
    out = tmp_path / "out"
    assert main(["campaign", *[str(out) if a == "OUT" else a for a in form]]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'softwrist[campaign]'" in err, err
    assert f"({missing} not installed)" in err and "internal error" not in err
    assert not out.exists()


def help_of(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 0
    return " ".join(capsys.readouterr().out.split())  # argparse wraps lines at any width


def test_each_form_has_its_own_help(capsys: pytest.CaptureFixture[str]) -> None:
    report = help_of(["campaign", "report", "--help"], capsys)
    assert report.startswith("usage: softwrist campaign report [-h] DIR")
    assert "--scheduler" not in report and "rerun" in report and "exit 2" in report
    run = help_of(["campaign", "--help"], capsys)
    assert "--scheduler ADDRESS" in run and "(default 2)" in run and "1..64" in run
    assert "can run code on this computer" in run and "--insecure" in run
    assert "SPEC mismatch" not in run
    spec = load_spec("mismatch")
    mismatch = help_of(["campaign", "mismatch", "--help"], capsys)
    assert mismatch.startswith(run)
    assert f"SPEC mismatch: {spec.n_runs:,} runs (study grid: 9 designs x 1 motions" in mismatch
    assert "runs of 6, 8 s" in mismatch
    bad = help_of(["campaign", "nope.toml", "-h"], capsys)
    assert "SPEC: " in bad and "nope.toml" in bad


def test_no_eta_until_the_first_task_finishes(capsys: pytest.CaptureFixture[str]) -> None:
    spec = load_spec("monte-carlo")  # the compiled plant and the designs' C
    bar = runner._bar(spec, 0, True, warm=False)
    bar.update(0)
    bar.refresh()
    bar.close()
    first = capsys.readouterr().err
    assert "compiling the design's C library ..." in first
    assert "<" not in first and "?" not in first and "run/s" not in first
    spec = load_spec("mismatch")  # Python only
    bar = runner._bar(spec, 0, True, warm=False)
    bar.close()
    assert "starting the first runs ..." in capsys.readouterr().err
    warm = runner._bar(spec, 7, True, warm=True)  # the ETA's clock starts here, after 7 runs
    assert warm.format_dict["initial"] == warm.n == 7
    warm.close()


@pytest.mark.parametrize("form", [[], ["--only", "0123456789abcdef"]])
def test_an_out_folder_that_cannot_be_written_exits_2_before_anything_runs(
    form: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["campaign", "mismatch", "--out", str(blocker / "out"), *form]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {blocker / 'out'} is not a folder" in err, err
