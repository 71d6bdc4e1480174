"""Every precondition checked before work starts; one vocabulary; help with units and defaults.

A missing extra (its import made to fail), an output format the log cannot take, an unwritable
path or two options that conflict: exit status 2, one line naming the extra or the option, and
nothing written, nothing simulated. Each renamed option still parses under its old spelling,
to the same value, with one deprecation line. Every option of every subcommand has a help text,
and every numeric one states its unit or its default (or is required).
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any, cast

import pytest

from softwrist.cli import main as cli_main
from softwrist.cli import simulate as simulate_cli
from softwrist.cli.extras import EXTRAS
from softwrist.cli.options import Number
from softwrist.io.config import OVERRIDE_ALIASES, OVERRIDE_UNITS
from softwrist.io.run_stats import TimingStats
from softwrist.simulation.controllers import DEFAULT_CONTROLLER
from softwrist.simulation.metrics import Metrics


def _without(monkeypatch: pytest.MonkeyPatch, *modules: str) -> None:
    """Make ``find_spec`` report ``modules`` as not installed (and importing them fail)."""
    real = importlib.util.find_spec

    def find_spec(name: str, package: str | None = None) -> Any:
        if name.split(".")[0] in modules:
            return None
        return real(name, package)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)
    for m in modules:
        monkeypatch.setitem(sys.modules, m, None)  # type: ignore[arg-type]


@pytest.fixture
def no_work(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Record any simulation or rig loop that starts (the tests expect none)."""
    started: list[str] = []

    def fail(*args: Any, **kwargs: Any) -> Any:
        started.append("work")
        raise AssertionError("the work started")

    monkeypatch.setattr(simulate_cli, "run_case", fail)
    monkeypatch.setattr("softwrist.cli.run._execute", fail)
    return started


def _main(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str]]:
    try:
        status = cli_main.main(argv)
    except SystemExit as exc:
        status = int(exc.code or 0)
    return status, capsys.readouterr().err.strip().splitlines()


def _files(root: Path) -> list[Path]:
    return sorted(root.rglob("*"))


@pytest.mark.parametrize(
    ("argv", "missing", "extra", "what"),
    [
        (["simulate", "--format", "mcap", "--no-plots"], ("mcap",), "logs", "--format mcap"),
        (["simulate", "--preset", "rig", "--design", "nmpc"], ("casadi",), "nmpc", "--design nmpc"),
        (["run", "--virtual", "--fast", "--format", "mcap", "--log", "run.csv"], ("mcap_ros2",),
         "logs", "--format mcap"),
        (["run", "--virtual", "--fast", "--ros", "--log", "run.csv"], ("rclpy",), "ros", "--ros"),
        (["run", "--virtual", "--design", "nmpc", "--log", "run.csv"], ("casadi",), "nmpc",
         "--design nmpc"),
    ],
)  # fmt: skip
def test_a_missing_extra_is_named_before_any_work(
    argv: list[str],
    missing: tuple[str, ...],
    extra: str,
    what: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    no_work: list[str],
) -> None:
    monkeypatch.chdir(tmp_path)  # simulate's default folder is out/... here
    _without(monkeypatch, *missing)
    status, err = _main(argv, capsys)
    assert status == 2 and len(err) == 1, err
    assert what in err[0] and f"pip install 'softwrist[{extra}]'" in err[0]
    assert not no_work and _files(tmp_path) == []


def test_a_missing_extra_in_a_fresh_process_leaves_no_folder(tmp_path: Path) -> None:
    """The import itself fails (``sys.modules[name] = None``), as on an install without it."""
    code = (
        "import sys; sys.modules['mcap'] = None\n"
        "from softwrist.cli.main import main\n"
        f"sys.exit(main(['simulate', '--format', 'mcap', '--out', {str(tmp_path / 'sim')!r}]))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        "softwrist simulate: error: --format mcap needs the 'logs' extra (mcap not installed): "
        "pip install 'softwrist[logs]'"
    ]
    assert _files(tmp_path) == [] and done.stdout == ""


def test_every_extra_names_modules_of_its_own() -> None:
    """The modules checked are real top-level names (no dotted names, one extra each)."""
    names = [m for modules in EXTRAS.values() for m in modules]
    assert len(names) == len(set(names)) and all("." not in m for m in names)
    pyproject = (Path(__file__).parents[2] / "pyproject.toml").read_text()
    assert all(f"\n{extra} = [" in pyproject for extra in EXTRAS)


@pytest.mark.parametrize(
    ("argv", "names"),
    [
        (["run", "--virtual", "--fast", "--format", "mcap", "--log", "{tmp}/x.mcap"], "--log"),
        (["run", "--virtual", "--fast", "--log", "{tmp}/x.mat"], "--log"),
        (["run", "--port", "{tmp}/tty", "--fast", "--log", "{tmp}/run.csv"], "--fast"),
        (["run", "--port", "{tmp}/tty", "--occlude", "1:2", "--log", "{tmp}/run.csv"], "--occlude"),
        (["run", "--port", "{tmp}/tty", "--plant", "twin", "--log", "{tmp}/run.csv"], "--plant"),
        (["run", "--virtual", "--fast", "--log", "{tmp}/no/such/run.csv"], "--log"),
        (["simulate", "--backend", "c", "--out", "{tmp}/sim"], "--backend c"),
        (["simulate", "--preset", "rig", "--backend", "c", "--design", "mrac", "--out",
          "{tmp}/sim"], "--backend c"),
        (["simulate", "--out", "{tmp}/file/sim"], "--out"),
        (["simulate", "--reference-csv", "{tmp}/file", "--move-time", "1", "--out", "{tmp}/sim"],
         "--reference-csv"),
    ],
)  # fmt: skip
def test_conflicts_and_unwritable_paths_exit_2_before_any_work(
    argv: list[str],
    names: str,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    no_work: list[str],
) -> None:
    (tmp_path / "file").write_text("a file, not a folder\n")
    before = _files(tmp_path)
    status, err = _main([a.format(tmp=tmp_path) for a in argv], capsys)
    assert status == 2 and len(err) == 1, err
    assert names in err[0] and "Traceback" not in err[0]
    assert not no_work and _files(tmp_path) == before


#: (command line before the option, new spelling, old spelling, value, the parsed attribute).
ALIASES = [
    (["model", "--alpha", "0.1"], "--wrist", "--config", "config-b", "wrist"),
    (["simulate"], "--wrist", "--config", "config-b", "wrist"),
    (["identify", "--log", "l.csv", "--out", "f.toml"], "--wrist", "--config", "x.toml", "wrist"),
    (["reproduce"], "--wrist", "--config", "config-b", "wrist"),
    (["run", "--virtual"], "--wrist", "--config", "config-b", "wrist"),
    (["run", "--virtual"], "--source", "--camera", "video.mp4", "source"),
    (["run", "--virtual"], "--design", "--controller", "paper", "design"),
    (["track", "--source", "f/", "--out", "p.csv"], "--calib", "--camera", "c.yaml", "calib"),
    (["render", "--alpha", "0", "--gamma", "0", "--out", "f.png"], "--calib", "--camera", "c.yaml",
     "calib"),
    (["calibrate", "base", "--images", "i/", "--calib", "c.yaml", "--marker-id", "3", "--out",
      "b.yaml"], "--marker-length", "--marker-size", "0.03", "marker_length"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "new", "old", "value", "dest"), ALIASES)
def test_an_old_spelling_parses_the_same_with_one_deprecation_line(
    argv: list[str],
    new: str,
    old: str,
    value: str,
    dest: str,
    capsys: pytest.CaptureFixture[str],
) -> None:
    parser = cli_main.build_parser()
    now = parser.parse_args([*argv, new, value])
    assert capsys.readouterr().err == ""
    before = parser.parse_args([*argv, old, value])
    err = capsys.readouterr().err.strip().splitlines()
    assert vars(before) == vars(now) and getattr(now, dest) is not None
    assert len(err) == 1 and "deprecated" in err[0] and old in err[0] and new in err[0], err


@pytest.mark.parametrize(
    ("argv", "dest", "value", "use"),
    [
        (["simulate", "--gamma-deg", "90"], "gamma_deg", 90.0, "use --gamma DEGdeg"),
        (["run", "--virtual", "--design", "idmpc"], "design", "paper", "use --design paper"),
    ],
)
def test_a_deprecated_option_or_name_warns_in_one_line(
    argv: list[str], dest: str, value: object, use: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = cli_main.build_parser().parse_args(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert getattr(args, dest) == value
    assert len(err) == 1 and "deprecated" in err[0] and err[0].endswith(use), err


def test_an_old_spelling_still_runs(capsys: pytest.CaptureFixture[str]) -> None:
    status, err = _main(["model", "--config", "config-b", "--alpha", "10deg", "--json"], capsys)
    assert status == 0
    assert err == [
        "softwrist model: warning: --config is deprecated and goes in the next release; use --wrist"
    ]


def _parsers() -> list[tuple[str, argparse.ArgumentParser]]:
    return list(cli_main.subcommand_parsers(cli_main.build_parser()))


def _help(parser: argparse.ArgumentParser, action: argparse.Action) -> str:
    formatter = parser._get_formatter()
    text = formatter._expand_help(action) if action.help else ""
    return " ".join(text.split())


_UNIT = r"\[[^\]]+\]"


def test_every_option_has_a_help_with_its_unit_or_default() -> None:
    import re

    parsers = _parsers()
    assert {"simulate", "run", "export", "calibrate base", "twin export"} <= {n for n, _ in parsers}
    problems = []
    for name, parser in parsers:
        page = parser.format_help()
        if re.search(r"softwrist\.\w|\w+_options\b|:mod:|\.py\b", page):
            problems.append(f"{name}: --help names an internal module")
        for action in parser._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            option = action.option_strings[0]
            text = _help(parser, action)
            if len(text) < 12:
                problems.append(f"{name} {option}: no help")
            elif isinstance(action.type, Number) and not (
                re.search(_UNIT, text) or "default" in text or action.required
            ):
                problems.append(f"{name} {option}: no unit, no default: {text!r}")
    assert not problems, "\n".join(problems)


#: Commands whose help another change owns (the campaign command's options and extras).
OWN_HELP_ELSEWHERE = ("campaign",)


def test_every_option_that_takes_a_value_states_its_default() -> None:
    """A value option that is not required says what it is when not given."""
    missing = [
        f"{name} {action.option_strings[0]}"
        for name, parser in _parsers()
        if name.split()[0] not in OWN_HELP_ELSEWHERE
        for action in parser._actions
        if action.option_strings
        and action.nargs != 0
        and not action.required
        and action.help is not argparse.SUPPRESS  # a deprecated no-op, hidden from the help
        and "default" not in (parser._get_formatter()._get_help_string(action) or "")
    ]
    assert not missing, missing


def test_plant_set_help_gives_every_name_its_unit() -> None:
    parser = dict(_parsers())["simulate"]
    action = next(a for a in parser._actions if "--plant-set" in a.option_strings)
    text = _help(parser, action)
    assert set(OVERRIDE_UNITS) == set(OVERRIDE_ALIASES.values())
    for alias, target in OVERRIDE_ALIASES.items():
        assert f"{alias} [{OVERRIDE_UNITS[target]}]" in text


def test_one_default_design_in_every_command() -> None:
    parsers = dict(_parsers())
    for command in ("run", "export"):
        args = parsers[command].parse_args(["--virtual"] if command == "run" else ["--out", "x"])
        assert args.design == DEFAULT_CONTROLLER, command
    rig = parsers["simulate"].parse_args(["--preset", "rig"])
    assert simulate_cli.resolved_design(rig) == DEFAULT_CONTROLLER
    paper = parsers["simulate"].parse_args([])  # the paper's own study runs the paper's design
    assert simulate_cli.resolved_design(paper) == "paper"


def test_an_unmeasured_solve_time_prints_as_a_dash() -> None:
    """The exported C controller reports no QP solve time: "-", not "nan"."""
    values = dict(rmse_rad=1e-3, settling_time_s=None, steady_state_error_rad=1e-4,
                  peak_error_rad=1e-2, recovery_time_s=None, peak_tension_N=5.0,
                  solve_time_median_us=math.nan)  # fmt: skip
    metrics = cast(Metrics, SimpleNamespace(**values))
    table = simulate_cli.metrics_table([("c backend", metrics)])
    row = table.splitlines()[1].split()
    assert "nan" not in table and row[-1] == "-" and row.count("-") == 3
    assert len(table.splitlines()[1]) == len(table.splitlines()[0])


def test_simulated_time_judges_no_deadline() -> None:
    stats = TimingStats(0.01)
    for k in range(10):
        stats.add(0.01 * k, 0.0, 0.02 if k % 2 else 0.001)
    assert "deadline misses: 5 of 10 (50.00 %)" in stats.table()
    simulated = stats.table(simulated=True)
    assert "deadline misses: not judged (simulated time" in simulated and "%" not in simulated
