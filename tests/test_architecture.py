"""The layer order of docs/architecture.md, and the mathematics free of I/O libraries."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

FORBIDDEN = ("matplotlib", "cv2", "serial", "tomllib", "tomli_w")


@pytest.mark.parametrize("module", ["softwrist.model", "softwrist.control", "softwrist.simulation"])
def test_core_does_not_import_io_libraries(module: str) -> None:
    code = (
        f"import sys, pkgutil, importlib; import {module} as m\n"
        "for info in pkgutil.walk_packages(m.__path__, m.__name__ + '.'):\n"
        "    importlib.import_module(info.name)\n"
        f"bad = [n for n in {FORBIDDEN!r} if n in sys.modules]\n"
        "print(','.join(bad))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"{module} imports {out.stdout.strip()}"


#: The layers, lowest first: a module may import its own layer and the layers below it only
#: (docs/architecture.md: model -> control -> simulation -> {io, viz, export, campaign} -> hardware -> cli).
LAYERS = (
    ("errors", "provenance"),
    ("model",),
    ("control",),
    ("simulation",),
    ("io", "viz", "export", "campaign"),
    ("hardware",),
    ("cli",),
)


def _layer(parts: list[str]) -> int | None:
    """The layer of ``softwrist.<parts>`` (None for the package root)."""
    if not parts:
        return None
    for rank, names in enumerate(LAYERS):
        if parts[0] in names:
            return rank
    raise AssertionError(f"softwrist.{parts[0]} is in no layer of LAYERS")


def _imports(path: Path, package: list[str]) -> list[tuple[int, list[str]]]:
    """(line, imported softwrist module parts) of every import in ``path``, local ones too."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [
                (node.lineno, a.name.split(".")[1:])
                for a in node.names
                if a.name.startswith("softwrist.")
            ]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the module's package
                base = package[: len(package) - node.level + 1]
                mod = base + (node.module.split(".") if node.module else [])
                out.append((node.lineno, mod[1:]))
            elif node.module and node.module.startswith("softwrist."):
                out.append((node.lineno, node.module.split(".")[1:]))
    return out


def test_imports_follow_the_layer_direction() -> None:
    root = Path(__file__).parents[1] / "src" / "softwrist"
    bad = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("").parts
        own = _layer(list(rel[1:]) if len(rel) > 2 else [])
        if own is None:
            continue
        for line, parts in _imports(path, list(rel[:-1])):
            other = _layer(parts)
            if other is not None and other > own:
                bad.append(
                    f"{path.relative_to(root.parent)}:{line} imports softwrist.{'.'.join(parts)}"
                )
    assert not bad, "imports against the layer direction:\n" + "\n".join(bad)
