"""A run as a MATLAB ``.mat`` file (``scipy.io.savemat``, format 5, compressed).

One struct per signal group, each with its own time vector and a ``units`` struct that names the
unit of every field (``bending.units.alpha`` is ``'rad'``). Grid signals are column vectors of
length N, tensions an N x N_t matrix, per-step signals column vectors of length K:

* ``bending``: t, alpha, alpha_dot, gamma, ux, uy (the true state);
* ``reference``: t, alpha_ref, alpha_dot_ref, ux_ref, uy_ref;
* ``control``: t, alpha_meas, alpha_est, error (= alpha_ref - alpha), v, tip_force;
* ``tensions``: t, F (N x N_t, columns ordered by the paper's tendon numbers, ``labels``:
  1 2 4 5 for the default wrist), labels;
* ``tip``: t, position (N x 3, base frame), quaternion (N x 4, x y z w);
* ``steps``: t, solve_time_s, slack, iterations, ok (one row per outer step);
* ``timing`` (rig logs only): t, jitter_s, compute_s, solve_time_s, flags, one row per cycle;
* ``meta``: softwrist_version, wrist_length_m, motion_start_s, disturbance_start_s (NaN if none),
  unreachable, and ``sidecar``: the log's sidecar as JSON text (the command line and the
  resolved settings of the run; ``jsondecode(s.meta.sidecar)``), when it is given.

In MATLAB: ``s = load('run.mat'); plot(s.bending.t, s.bending.alpha)``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from scipy.io import savemat

from softwrist import __version__
from softwrist.io.logs import tendon_order
from softwrist.io.rig_log import LoopTiming
from softwrist.model.kinematics import tip_position_from_curvature, tip_quaternion_from_curvature
from softwrist.simulation.results import SimResult

__all__ = ["mat_groups", "write_mat"]

Group = dict[str, object]


def _group(t: np.ndarray, fields: dict[str, tuple[object, str]]) -> Group:
    """A struct with ``t``, the fields and ``units`` (field -> unit)."""
    out: Group = {"t": np.asarray(t, dtype=float)}
    units = {"t": "s"}
    for name, (value, unit) in fields.items():
        out[name] = value
        units[name] = unit
    out["units"] = units
    return out


def mat_groups(
    result: SimResult,
    length: float,
    timing: LoopTiming | None = None,
    sidecar: Mapping[str, Any] | None = None,
) -> dict[str, Group]:
    """The structs written by :func:`write_mat` (module docstring), as nested dicts.

    ``length`` is the backbone length l [m], for the tip position; ``timing`` a rig log's
    loop timing (the ``timing`` struct); ``sidecar`` the log's sidecar (``meta.sidecar``).
    """
    r = result
    t = r.t
    order = tendon_order(r.tendon_labels)
    groups: dict[str, Group] = {
        "bending": _group(
            t,
            {
                "alpha": (r.alpha, "rad"),
                "alpha_dot": (r.alpha_dot, "rad/s"),
                "gamma": (r.gamma, "rad"),
                "ux": (r.ux, "rad"),
                "uy": (r.uy, "rad"),
            },
        ),
        "reference": _group(
            t,
            {
                "alpha_ref": (r.alpha_ref, "rad"),
                "alpha_dot_ref": (r.alpha_dot_ref, "rad/s"),
                "ux_ref": (r.u_ref[:, 0], "rad"),
                "uy_ref": (r.u_ref[:, 1], "rad"),
            },
        ),
        "control": _group(
            t,
            {
                "alpha_meas": (r.alpha_meas, "rad"),
                "alpha_est": (r.alpha_est, "rad"),
                "error": (r.error, "rad"),
                "v": (r.v, "rad/s^2"),
                "tip_force": (r.tip_force, "N"),
            },
        ),
        "tensions": _group(
            t,
            {
                "F": (np.asarray(r.tensions, dtype=float)[:, order], "N"),
                "labels": (np.asarray(r.tendon_labels, dtype=float)[order], "-"),
            },
        ),
        "tip": _group(
            t,
            {
                "position": (tip_position_from_curvature(r.ux, r.uy, length), "m"),
                "quaternion": (tip_quaternion_from_curvature(r.ux, r.uy), "-"),
            },
        ),
        "steps": _group(
            r.step_t,
            {
                "solve_time_s": (r.step_solve_time_s, "s"),
                "slack": (r.step_slack, "-"),
                "iterations": (np.asarray(r.step_iterations, dtype=float), "-"),
                "ok": (np.asarray(r.step_ok, dtype=float), "-"),
            },
        ),
        "meta": {
            "softwrist_version": __version__,
            "wrist_length_m": float(length),
            "motion_start_s": float(r.motion_start),
            "disturbance_start_s": (
                math.nan if r.disturbance_start is None else float(r.disturbance_start)
            ),
            "unreachable": float(r.unreachable),
        },
    }
    if sidecar is not None:
        groups["meta"]["sidecar"] = json.dumps(dict(sidecar), default=str)
    if timing is not None:
        groups["timing"] = _group(
            timing.t,
            {
                "jitter_s": (timing.jitter_s, "s"),
                "compute_s": (timing.compute_s, "s"),
                "solve_time_s": (timing.solve_s, "s"),
                "flags": (np.asarray(timing.flags, dtype=float), "-"),
            },
        )
    return groups


def write_mat(
    result: SimResult,
    path: str | Path,
    length: float,
    timing: LoopTiming | None = None,
    sidecar: Mapping[str, Any] | None = None,
) -> None:
    """Write ``result`` as a ``.mat`` file (module docstring); ``length`` is l [m]."""
    groups = mat_groups(result, length, timing, sidecar)
    savemat(Path(path), groups, do_compression=True, oned_as="column")
