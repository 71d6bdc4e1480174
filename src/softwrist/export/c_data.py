"""C literals and constant arrays of a design's numbers (shared by every exported design).

Every number is written with ``repr(float)`` (shortest round-trip decimal), so a double build
holds exactly the doubles the Python controller computes with; a single build rounds each to
the nearest float (``f`` suffix).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Precision", "c_array", "c_literal"]

Precision = Literal["double", "single"]


def c_literal(x: float, precision: Precision) -> str:
    """A C floating literal of ``x`` (round-trip decimal; ``f`` suffix in single)."""
    x = float(x)
    if not np.isfinite(x):
        raise ValueError(f"cannot write the non-finite value {x} as a C literal")
    text = repr(x)
    return text + ("f" if precision == "single" else "")


def c_array(name: str, values: ArrayLike, precision: Precision, integer: bool = False) -> str:
    """``const c_float name[n] = {...};`` (or ``const int``) of ``values`` flattened (C order)."""
    flat = np.asarray(values).ravel()
    if integer:
        items: Iterable[str] = (str(int(v)) for v in flat)
        ctype = "const int"
    else:
        items = (c_literal(v, precision) for v in flat)
        ctype = "const c_float"
    body = list(items) or ["0"]
    lines = [", ".join(body[i : i + 6]) for i in range(0, len(body), 6)]
    return f"{ctype} {name}[{len(body)}] = {{\n    " + ",\n    ".join(lines) + "\n};\n"
