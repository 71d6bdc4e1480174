"""Simulation logs: ``trajectory.csv`` (uniform grid) and ``metrics.json``.

``trajectory.csv`` has a header row, then one row per grid point, SI units. Columns:
``t, alpha_ref, alpha_dot_ref, alpha, alpha_dot, gamma, ux, uy, alpha_meas, alpha_est, v,
F<label>... , tip_force``, the tendon tensions ordered by the paper's tendon numbers
(F1, F2, F4, F5 for the wrist). ``alpha`` is always the plant's true angle.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from softwrist.errors import ConfigError
from softwrist.provenance import provenance
from softwrist.simulation.metrics import Metrics
from softwrist.simulation.results import SimResult

__all__ = ["TRAJECTORY_COLUMNS", "read_trajectory", "write_metrics", "write_trajectory"]

#: Columns before the tendon tensions.
TRAJECTORY_COLUMNS = (
    "t",
    "alpha_ref",
    "alpha_dot_ref",
    "alpha",
    "alpha_dot",
    "gamma",
    "ux",
    "uy",
    "alpha_meas",
    "alpha_est",
    "v",
)


def _tendon_order(result: SimResult) -> list[int]:
    return sorted(range(len(result.tendon_labels)), key=lambda i: result.tendon_labels[i])


def write_trajectory(result: SimResult, path: str | Path) -> None:
    """Write the uniform-grid trajectory as CSV (module docstring), flushed line by line."""
    order = _tendon_order(result)
    header = [*TRAJECTORY_COLUMNS, *(f"F{result.tendon_labels[i]}" for i in order), "tip_force"]
    cols = [getattr(result, name) for name in TRAJECTORY_COLUMNS]
    with Path(path).open("w", newline="", buffering=1) as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k in range(result.t.size):
            row = [c[k] for c in cols] + [result.tensions[k, i] for i in order]
            w.writerow([f"{x:.12g}" for x in [*row, result.tip_force[k]]])


def read_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``trajectory.csv`` (or any CSV with a header of numeric columns) by column name."""
    p = Path(path)
    try:
        with p.open(newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    if len(rows) < 2:
        raise ConfigError(f"{p}: no data rows")
    header = rows[0]
    try:
        data = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    except ValueError:
        raise ConfigError(f"{p}: a data row is not numeric") from None
    if data.shape[1] != len(header):
        raise ConfigError(f"{p}: rows have {data.shape[1]} values, the header {len(header)}")
    return {name: data[:, i] for i, name in enumerate(header)}


def _clean(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_metrics(metrics: Metrics, path: str | Path, extra: dict[str, Any] | None = None) -> None:
    """Write ``metrics.json``: the metrics, ``extra`` (the run's settings), and
    ``provenance`` (:func:`~softwrist.provenance.provenance`); non-finite numbers as null."""
    doc = {k: _clean(v) for k, v in metrics.as_dict().items()}
    if extra:
        doc.update({k: _jsonable(v) for k, v in extra.items()})
    doc["provenance"] = provenance()
    Path(path).write_text(json.dumps(doc, indent=2) + "\n")


def _jsonable(value: Any) -> Any:
    """Settings as JSON: dataclasses as tables, tuples as lists, non-finite floats as null."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return _jsonable(value.item())
    return _clean(value)
