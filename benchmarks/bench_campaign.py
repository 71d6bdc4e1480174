"""Campaign throughput on a local Dask cluster: runs per second of each path, 1 and 2 workers.

Run:  .venv/bin/python benchmarks/bench_campaign.py [--runs 8] [--paths python,compiled,...]
      [--mismatch]

Every run is one 10 s rig-preset run (steppers, 30 Hz camera, the ulnar move) on a plant drawn
from a Monte Carlo sample of stiffness, the same runs on every path:

* ``python``: the default design (robust) on the Python constant-curvature plant (the reference);
* ``compiled``: the same design on the compiled plant (``plant = "cc-c"``);
* ``paper``: the paper's design in Python on the Python plant (the C path's reference);
* ``paper-c``: the paper's design, its exported C library on the compiled plant (``backend =
  "c"``), the fastest path there is today;
* ``twin``: the default design on the MuJoCo twin.

Runs per second count from the first submission to the last row written (the cluster's
start-up is excluded); "1000 runs" is the time at that rate. "CPU s/run" is the mean CPU time
of a run in its worker process (the rows' ``cpu_time_s``), what a run costs a core of its own:
on a shared machine the wall-clock rate measures the other users too, so "1000 runs, 2 free
cores" projects 1000 x CPU s/run / 2. The compiled paths' rows are checked against their Python
references (largest RMSE difference). The load average is printed with each row.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import pyarrow.parquet as pq

from softwrist.campaign.runner import open_client, run_campaign
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec, parse_spec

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
    "robust-c": ("robust", "cc-c", "c", "python"),
    "twin": ("robust", "twin", "python", None),
}


def throughput(path: str, n: int, workers: int, tmp: Path) -> tuple[float, float, dict[int, float]]:
    """Runs per second of ``path`` on ``workers`` workers, the mean CPU time of a run [s], and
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
    cpu = sum(r["cpu_time_s"] for r in table) / n
    return n / res.elapsed_s, cpu, {r["index"]: r["rmse_rad"] for r in table}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8, help="runs per path and worker count")
    ap.add_argument("--paths", default=",".join(PATHS), help="comma-separated: " + ", ".join(PATHS))
    ap.add_argument("--mismatch", action="store_true", help="also time the shipped mismatch spec")
    args = ap.parse_args()
    paths = args.paths.split(",")
    big = parse_spec({"designs": "all", "motions": ["ulnar", "flexion"], "grid": {"hand": [False, True]},
                      "distributions": {"stiffness_scale": {"lognormal": [1.0, 0.2]}},
                      "sample": {"method": "sobol", "n": 5000}})  # fmt: skip
    t0 = time.perf_counter()
    count = sum(1 for _ in iter_runs(big))
    t_enum = time.perf_counter() - t0
    print(f"{args.runs} runs of 10 s (rig preset, ulnar) per path and worker count\n")
    print("| path | workers | runs/s | speed-up | 1000 runs | CPU s/run | 1000 runs, 2 free cores "
          "| max RMSE diff vs reference | load |")  # fmt: skip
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
                      f"{1000 / rates[w]:.0f} s | {cpu:.3f} | {1000 * cpu / 2:.0f} s | {diff} | "
                      f"{os.getloadavg()[0]:.1f} |", flush=True)  # fmt: skip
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
