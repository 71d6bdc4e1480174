"""Worst-case stack depth from gcc's call-graph files (``-fcallgraph-info=su``).

gcc writes one ``.ci`` file (VCG graph) per translation unit: a node per function with its
frame size and whether it is ``static`` (fixed) or ``dynamic`` (``alloca``, VLAs), an edge per
call site. :func:`stack_usage` joins the files of a library, refuses what static analysis cannot
bound (recursion, dynamic frames, indirect calls) and returns the deepest call path from the
given entry points with its bytes: the sum of the frames along it. Functions without a node
carrying a frame (library calls such as ``sqrt``) count their ``externals`` bytes (default 0)
and are listed in the result.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["StackError", "StackUsage", "stack_usage"]

_NODE = re.compile(r'node:\s*\{\s*title:\s*"([^"]*)"\s*label:\s*"([^"]*)"')
_EDGE = re.compile(r'edge:\s*\{\s*sourcename:\s*"([^"]*)"\s*targetname:\s*"([^"]*)"')
_FRAME = re.compile(r"\\n(\d+) bytes \(([a-z, ]+)\)")
#: The target gcc writes for a call through a pointer.
INDIRECT = "__indirect_call"


class StackError(ValueError):
    """The call graph has no static stack bound (recursion, a dynamic frame, an indirect call)."""


@dataclass(frozen=True)
class StackUsage:
    """The deepest call path and its stack.

    Attributes
    ----------
    path : tuple of str
        Function names from the entry point down to the deepest leaf.
    bytes : int
        Sum of the frames along ``path`` [bytes].
    frames : dict of str to int
        Frame of every function of the graph [bytes].
    externals : tuple of str
        Called functions without a frame in the ``.ci`` files (counted with ``externals``).
    """

    path: tuple[str, ...]
    bytes: int
    frames: dict[str, int]
    externals: tuple[str, ...]


def _name(title: str) -> str:
    """A node's function name: gcc titles static functions ``file:name`` (``name.isra.0`` …)."""
    return title.rsplit(":", 1)[-1]


def _title(entry: str, nodes: set[str]) -> str:
    """The node title of ``entry``: itself, or the one function of that name (``file:name``)."""
    if entry in nodes:
        return entry
    named = [n for n in nodes if _name(n) == entry]
    if len(named) != 1:
        what = "is not in the call graph" if not named else f"names {len(named)} functions"
        raise StackError(f"entry {entry!r} {what}")
    return named[0]


def _read(files: Iterable[Path]) -> tuple[dict[str, int], dict[str, set[str]], list[str]]:
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}
    dynamic: list[str] = []
    for path in files:
        text = Path(path).read_text()
        for title, label in _NODE.findall(text):
            m = _FRAME.search(label)
            if m is None:
                continue  # a declaration only: the function is in another file or a library
            frames[title] = int(m.group(1))
            if m.group(2) != "static":
                dynamic.append(f"{_name(title)} ({m.group(2)})")
        for src, dst in _EDGE.findall(text):
            edges.setdefault(src, set()).add(dst)
    return frames, edges, dynamic


def stack_usage(
    ci_files: Sequence[Path],
    entries: Sequence[str] | None = None,
    externals: Mapping[str, int] | None = None,
) -> StackUsage:
    """The worst-case stack of the call graph of ``ci_files`` from ``entries``.

    Parameters
    ----------
    ci_files : sequence of Path
        gcc ``-fcallgraph-info=su`` outputs, one per translation unit of the library.
    entries : sequence of str or None
        Entry functions (names, or node titles ``file:name`` for a static one); None: every
        function that no other calls. Recursion anywhere in the graph is refused either way.
    externals : mapping of str to int or None
        Stack of functions outside the files [bytes] (default 0 each).

    Returns
    -------
    StackUsage

    Raises
    ------
    StackError
        On recursion (the cycle is named), a dynamic frame, an indirect call, an unknown entry
        or no ``.ci`` file.
    """
    if not ci_files:
        raise StackError("no .ci call-graph files given (compile with -fcallgraph-info=su)")
    frames, edges, dynamic = _read(ci_files)
    if dynamic:
        raise StackError(f"dynamic stack use cannot be bounded: {', '.join(sorted(dynamic))}")
    for src, dsts in edges.items():
        if INDIRECT in dsts:
            raise StackError(f"indirect call in {_name(src)}: its callee cannot be bounded")
    ext = dict(externals or {})
    called = {d for ds in edges.values() for d in ds}
    nodes = set(frames) | set(edges) | called
    if entries is None:
        roots = sorted(n for n in nodes if n not in called)
    else:
        roots = [_title(e, nodes) for e in entries]
    # depth-first search with an explicit stack: colour 1 = on the path, 2 = done
    colour: dict[str, int] = {}
    best: dict[str, tuple[int, tuple[str, ...]]] = {}
    for root in [*roots, *sorted(nodes)]:  # every node: a cycle anywhere is refused
        todo: list[tuple[str, bool]] = [(root, False)]
        trail: list[str] = []
        while todo:
            node, leaving = todo.pop()
            if leaving:
                trail.pop()
                colour[node] = 2
                own = frames.get(node, ext.get(_name(node), 0))
                kids = [best[k] for k in edges.get(node, ())]
                depth, tail = max(kids, default=(0, ()))
                best[node] = (own + depth, (node, *tail))
                continue
            if colour.get(node) == 2:
                continue
            if colour.get(node) == 1:
                cycle = [*trail[trail.index(node) :], node]
                raise StackError(f"recursion: {' -> '.join(map(_name, cycle))}")
            colour[node] = 1
            trail.append(node)
            todo.append((node, True))
            for kid in sorted(edges.get(node, ())):
                if colour.get(kid) == 1:
                    cycle = [*trail[trail.index(kid) :], kid]
                    raise StackError(f"recursion: {' -> '.join(map(_name, cycle))}")
                todo.append((kid, False))
    depth, path = max((best[r] for r in roots or sorted(nodes)), default=(0, ()))
    outside = tuple(sorted({_name(n) for n in nodes if n not in frames}))
    return StackUsage(tuple(map(_name, path)), depth, {_name(k): v for k, v in frames.items()},
                      outside)  # fmt: skip
