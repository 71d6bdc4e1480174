"""Campaign throughput on a local Dask cluster: runs per second with 1 and 2 workers.

Run:  .venv/bin/python benchmarks/bench_campaign.py [--runs 8] [--mismatch]

Each run is the Python path of the default design on the rig preset (10 s, ulnar move), on a
plant drawn from a Monte Carlo sample of stiffness. Runs per second count from the first
submission to the last row written (the cluster's start-up is excluded). Also: the time to
enumerate a 100,000-run spec, and (--mismatch) the wall time of the shipped mismatch spec on
2 workers.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

from softwrist.campaign.runner import open_client, run_campaign
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec, parse_spec

SPEC = """\
name = "throughput"
seed = 1
preset = "rig"
duration_s = 10.0
designs = ["robust"]
motions = ["ulnar"]
[distributions]
stiffness_scale = {{ uniform = [0.7, 1.3] }}
[sample]
method = "random"
n = {n}
"""


def throughput(n: int, workers: int, tmp: Path) -> float:
    path = tmp / f"spec-{workers}.toml"
    path.write_text(SPEC.format(n=n))
    spec = load_spec(path)
    with open_client(None, workers) as client:
        res = run_campaign(spec, tmp / f"out-{workers}", client, progress=False)
    assert res.written == n and res.errors == 0
    return n / res.elapsed_s


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--mismatch", action="store_true", help="also time the shipped mismatch spec")
    args = ap.parse_args()
    big = parse_spec({"designs": "all", "motions": ["ulnar", "flexion"], "grid": {"hand": [False, True]},
                      "distributions": {"stiffness_scale": {"lognormal": [1.0, 0.2]}},
                      "sample": {"method": "sobol", "n": 5000}})  # fmt: skip
    t0 = time.perf_counter()
    count = sum(1 for _ in iter_runs(big))
    t_enum = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        rates = {w: throughput(args.runs, w, Path(d)) for w in (1, 2)}
        if args.mismatch:
            with open_client(None, 2) as client:
                res = run_campaign(
                    load_spec("mismatch"), Path(d) / "mismatch", client, progress=False
                )
    print("| workers | runs | runs/s | speed-up |\n|---|---|---|---|")
    for w, r in rates.items():
        print(f"| {w} | {args.runs} | {r:.3f} | {r / rates[1]:.2f} |")
    print(f"\nenumerating a {count:,}-run spec (ids, samples): {t_enum:.1f} s")
    if args.mismatch:
        print(f"shipped mismatch spec, 2 workers: {res.written} runs in {res.elapsed_s:.0f} s "
              f"({res.diverged} diverged)")  # fmt: skip
    print(
        f"\n{platform.node()} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}"
    )


if __name__ == "__main__":
    main()
