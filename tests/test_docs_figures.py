"""The figures the README and the docs quote equal their figure files, and the files their runs.

Each figure is ``docs/figures/NAME.json``, written by the benchmark or command it names
(``benchmarks/figures.py``); the documents quote it between ``<!-- figure: NAME[.KEY] -->`` and
``<!-- /figure -->``. A hand edit of a quoted number, a figure file rewritten without its
documents, or a deterministic figure that a code change moved fails here.
"""

from __future__ import annotations

import importlib.util
import json
import re
import shlex
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

from softwrist.cli.main import SUBCOMMANDS

REPO = Path(__file__).parents[1]
BENCHMARKS = REPO / "benchmarks"


def bench(name: str) -> ModuleType:
    """Import ``benchmarks/NAME.py`` (with ``benchmarks/`` on the path, as when run)."""
    if str(BENCHMARKS) not in sys.path:
        sys.path.insert(0, str(BENCHMARKS))
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


figures = bench("figures")
FILES = sorted(figures.FIGURES.glob("*.json"))


def quoted() -> dict[str, list[str]]:
    """name -> the documents (relative paths) that quote it."""
    out: dict[str, list[str]] = {}
    for path in figures.documents():
        for name, *_ in figures.regions(path.read_text()):
            out.setdefault(name, []).append(str(path.relative_to(REPO)))
    return out


def test_every_marked_region_equals_its_figure_file() -> None:
    """(a) No quoted number differs from what its file renders (``figures.py`` rewrites them)."""
    assert quoted(), "no document quotes a figure"
    assert figures.stale() == [], "run .venv/bin/python benchmarks/figures.py"


def test_a_hand_edited_number_is_caught() -> None:
    """The check itself: a changed digit in a region, in a table or in a sentence, is stale."""
    fig = figures.read_figure("reproduce")
    text = f"a <!-- figure: reproduce -->{figures.render(fig)}<!-- /figure --> b"
    assert figures.rendered(text) == text
    edited = text.replace(fig["rows"][1][1], fig["rows"][1][1] + "1")
    assert edited != text and figures.rendered(edited) == text
    key = next(iter(figures.read_figure("export-cortex-m4f")["values"]))
    inline = f"takes <!-- figure: export-cortex-m4f.{key} -->0<!-- /figure --> instructions"
    assert figures.rendered(inline) != inline
    with pytest.raises(KeyError):
        figures.rendered("<!-- figure: no-such-figure -->1<!-- /figure -->")


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_figure_file_names_its_command_and_provenance(path: Path) -> None:
    """(b) Every figure file names a benchmark or command that exists, says when and where it
    was measured, and is quoted somewhere."""
    fig = json.loads(path.read_text())
    assert fig["name"] == path.stem
    for field in ("command", "date", "machine", "load"):
        assert str(fig.get(field, "")).strip(), f"{path.name}: no {field}"
    argv = shlex.split(fig["command"])
    if argv[0] == "softwrist":
        assert argv[1] in SUBCOMMANDS, f"{path.name}: no subcommand {argv[1]}"
    else:
        script = REPO / argv[0]
        assert argv[0].startswith("benchmarks/") and script.exists(), f"{path.name}: {argv[0]}"
        if "--write-figures" in argv:
            written = re.search(rf"[\"']{fig['name']}[\"']", script.read_text())
            assert written, f"{argv[0]} does not write {path.name}"
    assert "values" in fig or "columns" in fig
    assert path.stem in quoted(), f"{path.name} is quoted by no document"


def test_reproduce_table_recomputed() -> None:
    """(c) The README's study table, recomputed (deterministic: every printed digit)."""
    rows = bench("bench_reproduce").table()
    assert rows == figures.read_figure("reproduce")["rows"]


def test_rig_design_figures_recomputed() -> None:
    """(c) The README's rig-preset runs of the default and the paper's design (seeded)."""
    assert bench("bench_reproduce").rig_values() == figures.read_figure("rig-design")["values"]


def test_paper_rig_figures_recomputed() -> None:
    """(c) The paper's hardware experiment on the virtual rig with the twin (seeded)."""
    pytest.importorskip("mujoco")
    assert bench("bench_reproduce").paper_rig_values() == figures.read_figure("paper-rig")["values"]


def test_holdable_figures_recomputed() -> None:
    """(c) docs/holdable.md: the CC holdable set's figures and the twin's statics at its
    boundary (deterministic: no timing, no seeds)."""
    pytest.importorskip("mujoco")
    b = bench("bench_holdable")
    fig = figures.read_figure("holdable")
    rows, values = b.twin_rows()
    assert rows == fig["rows"]
    assert b.issue_values() | values | b.snap_value() == fig["values"]


ARM = shutil.which("arm-none-eabi-gcc") and shutil.which("qemu-system-arm")


@pytest.mark.slow
@pytest.mark.skipif(not ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
@pytest.mark.parametrize("design", ["paper", "robust"])
def test_cortex_m4f_counts_recomputed(design: str, tmp_path: Path) -> None:
    """(c) The exported designs' Cortex-M4F instruction counts and footprint under QEMU
    (-icount: independent of the machine's load), recomputed from the same recorded run."""
    from softwrist.model.params import WristParams
    from softwrist.simulation.rig import rig_preset

    b = bench("bench_export")
    fig = figures.read_figure("export-cortex-m4f")
    duration = float(
        shlex.split(fig["command"])[shlex.split(fig["command"]).index("--duration") + 1]
    )
    model, rig = WristParams(), rig_preset(seed=3)
    values = b.cortex(design, *b.record(design, model, rig, duration), tmp_path)
    for key, value in values.items():
        # the same toolchain gives the same count; 1 % allows another newlib or GCC release
        assert float(value.replace(",", "")) == pytest.approx(
            float(fig["values"][key].replace(",", "")), rel=0.01
        ), key


@pytest.mark.slow
@pytest.mark.skipif(not ARM, reason="needs arm-none-eabi-gcc and qemu-system-arm")
def test_firmware_footprint_recomputed(tmp_path: Path) -> None:
    """(c) The on-board firmware's flash and static RAM of each board, rebuilt. Its tick
    counts come from a run paced by the host's clock (how many ticks, which ones run the MPC):
    checked for provenance only."""
    b = bench("bench_firmware_arm")
    fig = figures.read_figure("firmware-arm")
    for board, elf in b.build(tmp_path).items():
        flash, ram = b.footprint(elf)
        for key, value in ((f"{board}_flash", flash), (f"{board}_ram", ram)):
            assert value == pytest.approx(float(fig["values"][key].replace(",", "")), rel=0.01), key


def test_sensor_error_model_table_recomputed() -> None:
    """(c) docs/sensors.md's error-model table is the ICM-42688-P model the code samples."""
    rows = bench("bench_sensors").error_model_rows()
    assert rows == figures.read_figure("sensors-error-model")["rows"]


def test_sbend_model_figures_recomputed() -> None:
    """(c) docs/damping.md's damping-law numbers: the disc chain's modes, the gain, the damping
    through the band-pass and the motors' authority (deterministic, no simulation)."""
    values = bench("bench_sbend").model_values()
    assert values == figures.read_figure("sbend-model")["values"]


def _gravity_control() -> tuple[ModuleType, dict, float]:  # type: ignore[type-arg]
    fig = figures.read_figure("gravity-control")
    argv = shlex.split(fig["command"])
    return bench("bench_gravity_control"), fig, float(argv[argv.index("--duration") + 1])


def test_gravity_control_holdable_shares_recomputed() -> None:
    """(c) docs/gravity-control.md: how much of the pitch sweep the exact level bend is beyond
    the holdable set, at margin 0 and at the clamp's (deterministic: no simulation)."""
    from softwrist.model.forearm import forearm_motion

    b, fig, duration = _gravity_control()
    for mass in (0.0, 0.2):
        for margin in (0.0, 1.0):
            share = b.level_holdable(forearm_motion("pitch-30"), mass, margin, duration)
            key = f"level_{round(mass * 1000)}g_unholdable_margin{margin:g}"
            assert fig["values"][key] == f"{100 * (1 - share):.0f} %", key


@pytest.mark.slow
def test_gravity_control_clamp_figures_recomputed() -> None:
    """(c) docs/gravity-control.md: the 35 deg ulnar runs, chased and clamped, recomputed at
    the figure's duration (seeded: the rig preset and the socket IMU; no timing)."""
    b, fig, duration = _gravity_control()
    rows, values = b.clamp_rows(duration)
    assert rows == [row for row in fig["rows"] if row[0] == "35 deg ulnar"]
    assert {k: fig["values"][k] for k in values} == values
