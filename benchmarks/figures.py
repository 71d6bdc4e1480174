"""Figure files: the numbers the README and the docs quote, and the regions that quote them.

A benchmark or command that produces a quoted number writes it with :func:`write_figure` to
``docs/figures/NAME.json``: the numbers, the command that made them, the date, the machine and
its load. A document quotes a figure between markers, rendered from that file only:

* a table: ``<!-- figure: NAME -->`` (newline) the table (newline) ``<!-- /figure -->``;
* one value in a sentence: ``<!-- figure: NAME.KEY -->14,160<!-- /figure -->``.

``tests/test_docs_figures.py`` fails when a marked region differs from what its file renders (a
hand edit, or a file rewritten by a new run without the docs), when a file names no existing
command, and when a cheaply recomputed figure no longer matches its file.

Run: ``.venv/bin/python benchmarks/figures.py [--check]`` rewrites every marked region from its
file (``--check``: lists the stale regions and exits 1 if there are any).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
FIGURES = REPO / "docs" / "figures"
#: The documents whose marked regions are rendered from figure files.
DOCUMENTS = ("README.md", "docs/*.md", "firmware/**/README.md")
REGION = re.compile(
    r"<!-- figure: ([a-z0-9-]+)(?:\.([A-Za-z0-9_-]+))? -->(.*?)<!-- /figure -->", re.S
)


def machine() -> str:
    """The machine a figure is measured on: CPU model, cores, OS and Python."""
    cpu = platform.processor() or platform.machine()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        names = re.findall(r"^model name\s*:\s*(.+)$", cpuinfo.read_text(), flags=re.M)
        cpu = names[0].strip() if names else cpu
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")  # fmt: skip


def load() -> str:
    """The load average (1, 5, 15 min) at the time of the call."""
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def sci(x: float | None, digits: int = 2) -> str:
    """``x`` in the docs' short scientific form, ``digits`` significant digits: 1.94e-3
    ("-" for None)."""
    if x is None:
        return "-"
    mantissa, exponent = f"{x:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def span(xs: list[float], digits: int = 2) -> str:
    """The range of ``xs`` as the docs write it: 4.0-5.7e-4, 8.5e-5-1.0e-4, or one value."""
    lo, hi = sci(min(xs), digits), sci(max(xs), digits)
    if lo == hi:
        return lo
    if lo.split("e")[1] == hi.split("e")[1]:
        return f"{lo.split('e')[0]}-{hi}"
    return f"{lo}-{hi}"


def fixed_span(xs: list[float], fmt: str) -> str:
    """The range of ``xs`` in a fixed format (``fmt``, e.g. ".2f"): 1.26-1.29, or one value."""
    lo, hi = format(min(xs), fmt), format(max(xs), fmt)
    return lo if lo == hi else f"{lo}-{hi}"


def print_table(columns: list[str], rows: list[list[str]]) -> None:
    """Print a Markdown table (a blank line, the header, the rows) as the benchmarks show it."""
    print("\n| " + " | ".join(columns) + " |")
    for r in rows:
        print("| " + " | ".join(r) + " |")


def write_figure(
    name: str,
    command: str,
    *,
    values: dict[str, Any] | None = None,
    columns: list[str] | None = None,
    rows: list[list[Any]] | None = None,
    note: str = "",
    load_at_start: str | None = None,
) -> Path:
    """Write ``docs/figures/NAME.json`` from a run that just measured it.

    Parameters
    ----------
    name
        The figure's name (lower case, digits and dashes), as the documents' markers give it.
    command
        The command that produced it, from the repository's root (``benchmarks/X.py ...`` or
        ``softwrist ...``).
    values
        The values that sentences quote, by key: text as quoted (formatted by the producer).
    columns, rows
        A table: its header and its rows of cells (text as quoted).
    note
        What the numbers are, in a sentence (kept in the file, not rendered).
    load_at_start
        The load average when the run started (:func:`load` is recorded at the end).

    Returns
    -------
    Path
        The file written.
    """
    fig: dict[str, Any] = {
        "name": name,
        "command": command,
        "date": datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": machine(),
        "load": (f"{load_at_start} at the start, " if load_at_start else "")
        + f"{load()} at the end",
    }
    if note:
        fig["note"] = note
    if values is not None:
        fig["values"] = {k: str(v) for k, v in values.items()}
    if columns is not None:
        fig["columns"] = list(columns)
        fig["rows"] = [[str(c) for c in r] for r in rows or []]
    FIGURES.mkdir(parents=True, exist_ok=True)
    path = FIGURES / f"{name}.json"
    path.write_text(json.dumps(fig, indent=1, ensure_ascii=False) + "\n")
    return path


def read_figure(name: str) -> dict[str, Any]:
    """The figure file ``docs/figures/NAME.json`` as a dict."""
    path = FIGURES / f"{name}.json"
    if not path.exists():
        raise KeyError(f"no figure file {path.relative_to(REPO)}")
    fig: dict[str, Any] = json.loads(path.read_text())
    return fig


def render(fig: dict[str, Any], key: str | None = None, indent: str = "") -> str:
    """The text of a marked region: the value ``key`` (inline), or the table (own lines, each
    after ``indent``: a table inside a list item)."""
    if key is not None:
        if key not in fig.get("values", {}):
            raise KeyError(f"figure {fig['name']} has no value {key!r}")
        return str(fig["values"][key])
    if "columns" not in fig:
        raise KeyError(f"figure {fig['name']} has no table")
    lines = ["| " + " | ".join(fig["columns"]) + " |", "|" + "---|" * len(fig["columns"])]
    lines += ["| " + " | ".join(r) + " |" for r in fig["rows"]]
    return "\n" + "".join(f"{indent}{line}\n" for line in lines) + indent


def documents() -> list[Path]:
    """The documents that may quote figures."""
    return sorted({p for pattern in DOCUMENTS for p in REPO.glob(pattern)})


def _indent(text: str, start: int) -> str:
    """The white space before ``start`` on its line ("" if the line has text before it)."""
    before = text[text.rfind("\n", 0, start) + 1 : start]
    return before if not before.strip() else ""


def regions(text: str) -> list[tuple[str, str | None, str, str]]:
    """(name, key or None, current text, indent) of every marked region of ``text``."""
    return [(m.group(1), m.group(2), m.group(3), _indent(text, m.start()))
            for m in REGION.finditer(text)]  # fmt: skip


def rendered(text: str) -> str:
    """``text`` with every marked region rewritten from its figure file."""

    def one(m: re.Match[str]) -> str:
        name, key = m.group(1), m.group(2)
        label = name + (f".{key}" if key else "")
        body = render(read_figure(name), key, _indent(text, m.start()))
        return f"<!-- figure: {label} -->{body}<!-- /figure -->"

    return REGION.sub(one, text)


def stale() -> list[str]:
    """``path: name[.key]`` of every marked region that differs from its file."""
    out = []
    for path in documents():
        for name, key, body, indent in regions(path.read_text()):
            if body != render(read_figure(name), key, indent):
                out.append(f"{path.relative_to(REPO)}: {name}" + (f".{key}" if key else ""))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="list stale regions, rewrite nothing")
    args = ap.parse_args(argv)
    if args.check:
        bad = stale()
        print("\n".join(bad) or "every marked region equals its figure file")
        return 1 if bad else 0
    for path in documents():
        text = path.read_text()
        try:
            new = rendered(text)
        except KeyError as exc:
            print(f"{path.relative_to(REPO)}: {exc.args[0]}", file=sys.stderr)
            return 1
        if new != text:
            path.write_text(new)
            print(f"rewrote {path.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
