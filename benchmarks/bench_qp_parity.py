"""The exported C controller (its own QP solver, sw_qp) against the Python designs in closed loop.

Per design and case, the largest relative difference of the tensions and travels over a run
(``tests/export/lockstep.py``: the Python design drives the plant, the C one shadows it):

* against the Python design on the C solver (``qp_backend(CQPModel)``): the translation alone;
* against the Python design on DAQP: two exact solvers, bounded by ``eps cond(H)`` of the MPC
  Hessian, printed beside it (the bound ``tests/export/test_*parity.py`` assert).

Run: ``.venv/bin/python benchmarks/bench_qp_parity.py [--duration S] [--write-figures]``
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "export"))
from lockstep import Lockstep, conditioning_bound

from softwrist.control.paths import LinePath
from softwrist.control.qp import qp_backend
from softwrist.export.build import build_shared
from softwrist.export.ctypes_controller import CController
from softwrist.export.generate import write_library
from softwrist.export.qp_solver import CQPModel, build_qp_shared
from softwrist.export.registry import exported_design
from softwrist.model.params import WristParams
from softwrist.simulation.controllers import make_controller
from softwrist.simulation.rig import ideal_preset, rig_preset
from softwrist.simulation.rig_loop import simulate_rig

CASES = {"ideal": ideal_preset, "camera": lambda: rig_preset(seed=3)}


def worst(design: str, rig_name: str, duration: float, tmp: Path, so: Path) -> dict[str, float]:
    """The run's largest difference on the C solver and on DAQP, and eps cond(H)."""
    model, rig = WristParams(), CASES[rig_name]()
    d = exported_design(design, model, 0.0, rig)
    lib = write_library(d, tmp / f"{design}-{rig_name}", "double")
    out = {"bound": conditioning_bound(d.mpc.H), "cond": float(np.linalg.cond(d.mpc.H))}
    for key, qp in (("c_solver", True), ("daqp", False)):
        c = CController(d, build_shared(lib, tmp / "cache"), "double")
        backend = qp_backend(lambda: CQPModel(so, 8)) if qp else contextlib.nullcontext()
        with backend:
            py = make_controller(design, model, 0.0, rig)
        ls = Lockstep(py, c)
        simulate_rig(model, ls, LinePath(), rig, duration)
        out[key] = max(ls.errors)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=3.0, help="length of each run [s]")
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/qp-parity.json (the numbers the docs quote)")  # fmt: skip
    args = ap.parse_args()
    from figures import load, print_table, sci, write_figure

    start_load = load()
    rows, values = [], {}
    with tempfile.TemporaryDirectory() as t:
        tmp = Path(t)
        so = build_qp_shared(tmp / "sw_qp", nmax=8, mmax=64)
        for design in ("robust", "paper"):
            per = {r: worst(design, r, args.duration, tmp, so) for r in CASES}
            w = {k: max(p[k] for p in per.values()) for k in ("c_solver", "daqp", "bound")}
            cond = per["ideal"]["cond"]
            print(f"{design}: cond(H) {cond:.3g}, eps cond(H) {w['bound']:.3g}; largest "
                  f"difference on the C solver {w['c_solver']:.3g}, on DAQP {w['daqp']:.3g}")  # fmt: skip
            rows.append([design, sci(cond), sci(w["bound"]), sci(w["c_solver"]), sci(w["daqp"])])
            values |= {f"{design}_cond": sci(cond), f"{design}_bound": sci(w["bound"]),
                       f"{design}_c_solver": sci(w["c_solver"]), f"{design}_daqp": sci(w["daqp"])}  # fmt: skip
    cols = ["design (double)", "cond(H)", "eps cond(H)", "C vs Python on sw_qp",
            "C vs Python on DAQP"]  # fmt: skip
    print_table(cols, rows)
    if args.write_figures:
        note = (f"largest relative difference of tensions and travels per step, the C library "
                f"shadowing the Python design in closed loop, the paper's move on the ideal and "
                f"the camera rig (seed 3), {args.duration:g} s each; eps cond(H) of the MPC "
                "Hessian is the bound the parity tests assert against DAQP")  # fmt: skip
        path = write_figure("qp-parity", "benchmarks/bench_qp_parity.py --write-figures",
                            values=values, columns=cols, rows=rows, note=note,
                            load_at_start=start_load)  # fmt: skip
        print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
