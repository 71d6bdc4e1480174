"""Campaign throughput on a local Dask cluster: runs per second of each path, 1 and 2 workers.

Run:  .venv/bin/python benchmarks/bench_campaign.py [--runs 8] [--paths python,compiled,...]
      [--mismatch] [--loop 6] [--real 1000]

Every run is one 10 s rig-preset run (steppers, 30 Hz camera, the ulnar move) on a plant drawn
from a Monte Carlo sample of stiffness, the same runs on every path:

* ``python``: the default design (robust) on the Python constant-curvature plant (the reference);
* ``compiled``: the same design on the compiled plant (``plant = "cc-c"``);
* ``paper``: the paper's design in Python on the Python plant (the C path's reference);
* ``paper-c``: the paper's design, its exported C library on the compiled plant (``backend =
  "c"``): the fused rig loop (``softwrist.export.compiled_rig``);
* ``fused``: the default design's C library on the compiled plant, the fused rig loop;
* ``twin``: the default design on the MuJoCo twin.

Runs per second count from the first submission to the last row written (the cluster's
start-up is excluded); "1000 runs" is the time at that rate. "CPU s/run" is the mean CPU time
of a run in its worker process (the rows' ``cpu_time_s``), what a run costs a core of its own:
on a shared machine the wall-clock rate measures the other users too, so "1000 runs, 2 free
cores" projects 1000 x CPU s/run / 2. The compiled paths' rows are checked against their Python
references (largest RMSE difference). The load average is printed with each row.

``--loop N`` times N runs in this process, without Dask: the Python reference (CCPlant + the
Python robust design), the compiled plant with the C design stepped from the Python loop (the
path before the fused loop) and the fused loop; CPU s a run (median, p99), the ratio to the
reference and the largest difference of the bending angle against it [rad]. ``--real N`` runs
N runs of the fused path on a 2-worker LocalCluster and prints the wall time (with and without
the cluster's start-up) and the CPU time of the whole process tree.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from softwrist.campaign.runner import open_client, run_campaign
from softwrist.campaign.runs import build_case, controller_factory
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec, parse_spec
from softwrist.export.compiled_plant import CompiledCCPlant
from softwrist.simulation.results import SimResult
from softwrist.simulation.study import run_case

SPEC = """\
name = "throughput"  # one name: every path sees the same camera noise (its seed hashes it)
seed = 1
preset = "rig"
duration_s = 10.0
designs = ["{design}"]
motions = ["ulnar"]
plant = "{plant}"
backend = "{backend}"
[distributions]
stiffness_scale = {{ uniform = [0.7, 1.3] }}
[sample]
method = "random"
n = {n}
"""
#: path: (design, plant, backend, its reference path)
PATHS = {
    "python": ("robust", "cc", "python", None),
    "compiled": ("robust", "cc-c", "python", "python"),
    "paper": ("paper", "cc", "python", None),
    "paper-c": ("paper", "cc-c", "c", "paper"),
    "fused": ("robust", "cc-c", "c", "python"),
    "twin": ("robust", "twin", "python", None),
}


def throughput(
    path: str, n: int, workers: int, tmp: Path
) -> tuple[float, list[float], dict[int, float]]:
    """Runs per second of ``path`` on ``workers`` workers, the CPU time of each run [s], and
    each run's RMSE by index."""
    design, plant, backend, _ = PATHS[path]
    spec_file = tmp / f"spec-{path}-{workers}.toml"
    spec_file.write_text(SPEC.format(path=path, design=design, plant=plant, backend=backend, n=n))
    spec = load_spec(spec_file)
    out = tmp / f"out-{path}-{workers}"
    with open_client(None, workers) as client:
        res = run_campaign(spec, out, client, progress=False)
    assert res.written == n and res.errors == 0, res
    table = pq.read_table(out / "runs", columns=["index", "rmse_rad", "cpu_time_s"]).to_pylist()
    cpu = [r["cpu_time_s"] for r in table]
    return n / res.elapsed_s, cpu, {r["index"]: r["rmse_rad"] for r in table}


class _Stepped:
    """The compiled plant without its fused loop: the C design stepped from the Python loop."""

    def __init__(self, plant: CompiledCCPlant) -> None:
        self._plant = plant

    def __getattr__(self, name: str) -> object:
        if name == "fused_loop":
            raise AttributeError(name)
        return getattr(self._plant, name)


def _stats(cpu: list[float]) -> str:
    """median / p99 [s]."""
    return f"{np.median(cpu):.4f} / {np.percentile(cpu, 99):.4f}"


def loop_table(n: int) -> None:
    """CPU s a run in this process of the reference, the stepped C path and the fused loop."""
    spec = parse_spec({"name": "throughput", "seed": 1, "preset": "rig", "duration_s": 10.0,
                       "designs": ["robust"], "motions": ["ulnar"],
                       "distributions": {"stiffness_scale": {"uniform": [0.7, 1.3]}},
                       "sample": {"method": "random", "n": n}})  # fmt: skip
    make = controller_factory("robust")
    paths = {
        "Python plant + Python robust (reference)": lambda c: run_case(c)[0],
        "compiled plant + C robust, Python loop": lambda c: run_case(
            c, make=make, plant=lambda p: _Stepped(CompiledCCPlant(p)))[0],  # type: ignore[arg-type,return-value]
        "fused loop (compiled plant + C robust)": lambda c: run_case(
            c, make=make, plant=CompiledCCPlant)[0],
    }  # fmt: skip
    cases = [build_case(r) for r in iter_runs(spec)]
    run_case(cases[0], make=make, plant=CompiledCCPlant)  # builds and loads the libraries
    results: dict[str, list[SimResult]] = {}
    cpu: dict[str, list[float]] = {}
    for name, sim in paths.items():
        results[name], cpu[name] = [], []
        for case in cases:
            c0 = time.process_time()
            results[name].append(sim(case))
            cpu[name].append(time.process_time() - c0)
    ref = next(iter(paths))
    print(f"\n{n} runs of 10 s in one process (rig preset, ulnar, robust), CPU s a run\n")
    print(
        "| path | CPU s/run median / p99 | ratio to the reference (medians) | max alpha diff [rad] |"
    )
    print("|---|---|---|---|")
    for name in paths:
        diff = max(float(np.max(np.abs(a.alpha - b.alpha)))
                   for a, b in zip(results[ref], results[name], strict=True))  # fmt: skip
        ratio = np.median(cpu[ref]) / np.median(cpu[name])
        print(f"| {name} | {_stats(cpu[name])} | {ratio:.1f}x | {diff:.1e} |", flush=True)


def real_campaign(n: int, tmp: Path) -> None:
    """``n`` fused runs on a 2-worker LocalCluster: wall time with and without the start-up
    and the CPU time of this process and its children."""
    spec_file = tmp / "spec-real.toml"
    spec_file.write_text(SPEC.format(design="robust", plant="cc-c", backend="c", n=n))
    spec = load_spec(spec_file)
    before = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    t0 = time.perf_counter()
    with open_client(None, 2) as client:
        res = run_campaign(spec, tmp / "out-real", client, progress=False)
    wall = time.perf_counter() - t0
    after = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    cpu = sum(a.ru_utime + a.ru_stime - b.ru_utime - b.ru_stime
              for a, b in zip(after, before, strict=True))  # fmt: skip
    runs = pq.read_table(tmp / "out-real" / "runs", columns=["cpu_time_s"]).column(0).to_pylist()
    print(f"\nreal campaign, fused path, 2 workers: {res.written} runs in {res.elapsed_s:.1f} s "
          f"({wall:.1f} s with the cluster's start-up), {res.errors} errors; CPU {cpu:.1f} s in "
          f"all ({cpu / n:.3f} s a run), runs {_stats(runs)} s (median / p99), load "
          f"{os.getloadavg()[0]:.1f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8, help="runs per path and worker count")
    ap.add_argument("--paths", default=",".join(PATHS), help="comma-separated: " + ", ".join(PATHS))
    ap.add_argument("--mismatch", action="store_true", help="also time the shipped mismatch spec")
    ap.add_argument("--loop", type=int, default=0, help="runs of the in-process loop table")
    ap.add_argument("--real", type=int, default=0, help="runs of a real fused campaign")
    args = ap.parse_args()
    paths = [p for p in args.paths.split(",") if p]
    big = parse_spec({"designs": "all", "motions": ["ulnar", "flexion"], "grid": {"hand": [False, True]},
                      "distributions": {"stiffness_scale": {"lognormal": [1.0, 0.2]}},
                      "sample": {"method": "sobol", "n": 5000}})  # fmt: skip
    t0 = time.perf_counter()
    count = sum(1 for _ in iter_runs(big))
    t_enum = time.perf_counter() - t0
    print(f"{args.runs} runs of 10 s (rig preset, ulnar) per path and worker count\n")
    print("| path | workers | runs/s | speed-up | 1000 runs | CPU s/run median / p99 | "
          "1000 runs, 2 free cores | max RMSE diff vs reference | load |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    rmse: dict[str, dict[int, float]] = {}
    with tempfile.TemporaryDirectory() as d:
        for path in paths:
            rates = {}
            for w in (1, 2):
                rates[w], cpu, rmse[path] = throughput(path, args.runs, w, Path(d))
                ref = PATHS[path][3]
                diff = "-"
                if ref in rmse:
                    diff = f"{max(abs(rmse[path][i] - rmse[ref][i]) for i in rmse[ref]):.1e}"
                print(f"| {path} | {w} | {rates[w]:.3f} | {rates[w] / rates[1]:.2f} | "
                      f"{1000 / rates[w]:.0f} s | {_stats(cpu)} | "
                      f"{1000 * float(np.mean(cpu)) / 2:.0f} s | {diff} | "
                      f"{os.getloadavg()[0]:.1f} |", flush=True)  # fmt: skip
        if args.loop:
            loop_table(args.loop)
        if args.real:
            real_campaign(args.real, Path(d))
        if args.mismatch:
            with open_client(None, 2) as client:
                res = run_campaign(
                    load_spec("mismatch"), Path(d) / "mismatch", client, progress=False
                )
    print(f"\nenumerating a {count:,}-run spec (ids, samples): {t_enum:.1f} s")
    if args.mismatch:
        print(f"shipped mismatch spec, 2 workers: {res.written} runs in {res.elapsed_s:.0f} s "
              f"({res.diverged} diverged)")  # fmt: skip
    print(
        f"\n{platform.node()} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, load {os.getloadavg()}"
    )


if __name__ == "__main__":
    main()
