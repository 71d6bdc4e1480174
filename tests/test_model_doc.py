"""docs/model.md: every section the repository cites exists, and its golden tables are the code's."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from softwrist.model.params import WristParams
from softwrist.model.planar import k_terms, planar_terms
from softwrist.model.polar import mass_matrix_arc

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs/model.md"
SEARCHED = ("src", "tests", "docs", "benchmarks", "README.md")

# "docs/model.md Section 5.2", "docs/model.md Sections 2.4 and 4.2", "docs/model.md 4.2/7.1",
# "docs/model.md Sections 3-4", "docs/model.md 7.2-7.3": the numbers after the file name.
_CITE = re.compile(r"model\.md\)?(?: Sections?)? ((?:\d+(?:\.\d+)?(?:, | and |-|/)?)+)")


def _sources() -> list[Path]:
    out: list[Path] = []
    for name in SEARCHED:
        p = ROOT / name
        files = [p] if p.is_file() else sorted(p.rglob("*"))
        out += [f for f in files if f.is_file() and f.suffix in {".py", ".md", ".toml", ".yaml"}]
    return [f for f in out if f != DOC]


def _headings() -> set[str]:
    numbers = set()
    for line in DOC.read_text().splitlines():
        m = re.match(r"#{2,3} (\d+(?:\.\d+)?)\.? ", line)
        if m:
            numbers.add(m.group(1))
    return numbers


def _cited() -> dict[str, list[str]]:
    """Section number -> the files citing it."""
    cited: dict[str, list[str]] = {}
    for f in _sources():
        for m in _CITE.finditer(f.read_text(errors="replace")):
            text = m.group(1)
            for lo, hi in re.findall(r"(\d+(?:\.\d+)?)-(\d+(?:\.\d+)?)", text):
                if "." not in lo and "." not in hi:  # "3-4": every section in the range
                    text += "".join(f" {k}" for k in range(int(lo), int(hi) + 1))
            for num in re.findall(r"\d+(?:\.\d+)?", text):
                cited.setdefault(num, []).append(str(f.relative_to(ROOT)))
    return cited


def test_the_doc_has_the_numbered_sections_the_tests_rely_on() -> None:
    heads = _headings()
    assert {str(k) for k in range(1, 12)} <= heads
    assert {"2.1", "2.2", "2.4", "3.2", "3.4", "4.2", "5.1", "5.2", "6.2", "7.1", "9.4"} <= heads


def test_every_cited_section_exists() -> None:
    cited = _cited()
    assert len(cited) >= 15  # the citation pattern still finds the docstrings' references
    missing = {num: files for num, files in cited.items() if num not in _headings()}
    assert not missing, f"cited but not in docs/model.md: {missing}"


def test_every_reference_names_the_docs_path() -> None:
    bare = []
    for f in _sources():
        for k, line in enumerate(f.read_text(errors="replace").splitlines(), 1):
            if re.search(r"(?<![/\w])model\.md", line):
                bare.append(f"{f.relative_to(ROOT)}:{k}")
    assert not bare, f"write docs/model.md: {bare}"


def _table(first_header: str) -> list[list[str]]:
    """Rows (cells) of the markdown table whose header starts with ``first_header``."""
    lines = DOC.read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(first_header))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def _alpha(cell: str) -> float:
    """The angle of a table row: '0.6108652382 (35 deg)' is exactly 35 degrees."""
    value = float(cell.split()[0])
    exact = {round(math.radians(35.0), 10): math.radians(35.0), round(math.pi / 4, 10): math.pi / 4}
    return exact.get(round(value, 10), value)


def test_golden_k_table_is_the_code() -> None:
    rows = _table("| a [rad] | K1 |")
    assert len(rows) == 4
    for row in rows:
        k = k_terms(WristParams(), _alpha(row[0]))
        got = (k.K1, k.dK1, k.K2, k.K6, k.dK6, k.K7)
        for g, want in zip(got, row[1:], strict=True):
            assert g == pytest.approx(float(want), rel=2e-10), row[0]


def test_golden_planar_table_is_the_code() -> None:
    rows = _table("| a [rad] | M [kg m²] |")
    assert len(rows) == 4
    for row in rows:
        a = _alpha(row[0])
        t = planar_terms(WristParams(), a)
        m22 = mass_matrix_arc([a, 0.0], WristParams())[1, 1]
        got = (t.M, t.C, m22, t.omega_n)
        for g, want in zip(got, row[1:], strict=True):
            assert g == pytest.approx(float(want), rel=2e-9), row[0]
