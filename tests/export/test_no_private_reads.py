"""export/ reads no private attribute of another object: it builds the C data from the public
frozen design tables (``IDMPC.table``, ``RobustController.table`` ...) the Python step itself
computes with, so a refactor of a controller cannot silently change what the C is written from.

The scan is an AST walk of every module in ``src/softwrist/export/``. It fails on

* an attribute access ``x._name`` where ``x`` is not the bare name ``self`` or ``cls`` (the
  module's own classes may use their own private state); dunders (``super().__init__``) are
  the data model's public protocol, not private;
* ``x.__dict__`` and ``vars(x)`` on such an ``x`` (a back door to the same private state);
* ``getattr`` / ``hasattr`` / ``setattr`` / ``delattr`` with a constant name starting ``_``,
  and ``operator.attrgetter`` with a dotted path that has such a part.

Allowed: ``_replace``, ``_asdict``, ``_fields``, ``_make`` of the standard library's named
tuples (``urllib.parse.urlsplit`` results and the like): their names carry the underscore only
to keep them apart from the tuple's field names, and the ``collections.namedtuple``
documentation gives them as its public API.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import softwrist.export
from softwrist.control.robust import RobustController
from softwrist.export.design import paper_design
from softwrist.export.robust_design import robust_design
from softwrist.model.params import WristParams

EXPORT = Path(softwrist.export.__file__).parent

#: The public methods of stdlib named tuples (module docstring).
NAMEDTUPLE_API = frozenset({"_replace", "_asdict", "_fields", "_make"})
OWN = frozenset({"self", "cls"})
NAME_FUNCS = frozenset({"getattr", "hasattr", "setattr", "delattr"})


def _private(name: str) -> bool:
    dunder = name.startswith("__") and name.endswith("__")
    return name.startswith("_") and not dunder and name not in NAMEDTUPLE_API


def _own(node: ast.expr) -> bool:
    return isinstance(node, ast.Name) and node.id in OWN


def _callee(node: ast.Call) -> str | None:
    f = node.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute):
        return f.attr
    return None


def _constant_names(node: ast.Call) -> list[str]:
    return [a.value for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]


def private_reads(source: str, filename: str = "<module>") -> list[str]:
    """``"file:line: code"`` for every private read of another object in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source, filename)):
        bad = False
        if isinstance(node, ast.Attribute) and not _own(node.value):
            bad = _private(node.attr) or node.attr == "__dict__"
        elif isinstance(node, ast.Call):
            name = _callee(node)
            if name in NAME_FUNCS and len(node.args) >= 2 and not _own(node.args[0]):
                second = node.args[1]
                bad = isinstance(second, ast.Constant) and _private(str(second.value))
            elif name == "attrgetter":
                bad = any(_private(p) for s in _constant_names(node) for p in s.split("."))
            elif name == "vars" and node.args and not _own(node.args[0]):
                bad = True
        if bad:
            found.append(f"{filename}:{getattr(node, 'lineno', 0)}: {ast.unparse(node)}")
    return found


def test_export_reads_no_private_attribute() -> None:
    modules = sorted(EXPORT.rglob("*.py"))
    assert len(modules) > 10  # the scan sees the package, not an empty folder
    found = [f for m in modules for f in private_reads(m.read_text(), str(m.relative_to(EXPORT)))]
    assert not found, "export/ reads private attributes:\n" + "\n".join(found)


PLANTED = [
    "ctrl._kb",
    "ctrl.observer._phi[0]",
    "plant.fast._near.all",
    "getattr(ctrl, '_pairs')",
    "hasattr(obs, '_gain')",
    "operator.attrgetter('observer._gain')(ctrl)",
    "attrgetter('_every')(ctrl)",
    "ctrl.__dict__['_fmax']",
    "vars(ctrl)['_fmax']",
    "self.ctrl._kb",  # a private read through an attribute of self is still another object's
]


@pytest.mark.parametrize("code", PLANTED)
def test_scan_catches_a_planted_private_read(code: str, tmp_path: Path) -> None:
    module = tmp_path / "planted.py"
    module.write_text(f"import operator\nfrom operator import attrgetter\n\n\ndef f(ctrl, obs, plant, self):\n    return {code}\n")  # fmt: skip
    found = private_reads(module.read_text(), module.name)
    assert len(found) == 1 and found[0].startswith("planted.py:6:"), found


ALLOWED = [
    "self._cache",
    "cls._registry",
    "urlsplit(url)._replace(query='')",
    "point._asdict()",
    "super().__init__()",
    "getattr(exc, 'reason', None)",
    "ctrl.table.observer.phi",
]


@pytest.mark.parametrize("code", ALLOWED)
def test_scan_passes_public_and_own_access(code: str) -> None:
    assert private_reads(f"x = {code}\n") == []


def test_export_holds_the_step_tables_own_arrays() -> None:
    """What the C is written from is the very array the Python step computes with."""
    ctrl = RobustController(WristParams())
    d, t = robust_design(ctrl), ctrl.table
    assert d.observer.phi is t.observer.phi and d.observer.gain is t.observer.gain
    assert d.pairs is t.pairs.pairs and d.near is t.compiled.near.rows and d.B is t.B
    assert d.mpc.H is t.mpc.H and d.mpc.K_hot is t.mpc.K_hot
    paper = paper_design(WristParams())
    assert not paper.alloc.inverses.flags.writeable and not paper.mpc.A.flags.writeable
