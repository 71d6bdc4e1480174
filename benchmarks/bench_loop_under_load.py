"""The real-time rig loop beside CPU hogs: does it hold the move, how late are its cycles?

Run:  .venv/bin/python benchmarks/bench_loop_under_load.py [--runs 10] [--hogs 4]
      [--rates 100 200] [--write-figures]

Starts ``--hogs`` CPU-bound processes (``python3 -c 'while True: pass'``), then runs
``softwrist run --virtual --motion ulnar --rate R`` in real time (the default design and move,
35 degrees) ``--runs`` times per rate, each in its own process, and stops the hogs. One row per
run: the final error and the RMSE of the true angle [rad] (the run's own metrics, the safe stop's
ramp left out), whether the run completed (no limit tripped), the deadline-miss rate, the
skipped cycles, the loop's compute time per cycle (mean, p99) and whether the loop's scheduling
priority was raised. The done-criterion of the load test: every run within 2e-3 rad of the
target, RMSE <= 1e-2 rad, completed. The machine's own load adds to the hogs' (printed).
``--write-figures`` writes the summary per rate to ``docs/figures/loop-under-load.json``
(``docs/timing.md`` quotes it).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from figures import write_figure

FINAL_MAX = 2e-3  #: the final error a run must stay within [rad]
RMSE_MAX = 1e-2  #: the RMSE a run must stay within [rad]


def start_hogs(n: int) -> list[subprocess.Popen[bytes]]:
    """``n`` CPU-bound processes."""
    return [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]


def stop_hogs(hogs: list[subprocess.Popen[bytes]]) -> None:
    """End the hogs this script started (by their own handles)."""
    for h in hogs:
        h.kill()
    for h in hogs:
        h.wait()


def one_run(rate: float, duration: float, tmp: Path, i: int) -> dict[str, object]:
    """One real-time ``softwrist run --virtual``; its outcome from LOG.timing.json."""
    log = tmp / f"run-{rate:g}-{i}.csv"
    exe = Path(sys.executable).with_name("softwrist")
    cmd = [str(exe), "run", "--virtual", "--motion", "ulnar", "--rate", f"{rate:g}",
           "--duration", f"{duration:g}", "--log", str(log)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    timing = log.with_suffix(".timing.json")
    if not timing.exists():
        return {"rate": rate, "status": proc.returncode, "error": proc.stderr.strip()[-300:]}
    d = json.loads(timing.read_text())
    m = d.get("metrics") or {}
    cycles = max(int(d["cycles"]), 1)
    return {
        "rate": rate,
        "status": proc.returncode,
        "reason": d["reason"],
        "final_error_rad": m.get("steady_state_error_rad"),
        "rmse_rad": m.get("rmse_rad"),
        "miss_rate": d["deadline_misses"] / cycles,
        "skipped": d["skipped_cycles"],
        "compute_mean_ms": d["compute_ms"]["mean"],
        "compute_p99_ms": d["compute_ms"]["p99"],
        "frames": d.get("valid_frames"),
        "priority": d.get("priority", ""),
    }


def held(r: dict[str, object]) -> bool:
    """The run ended within the targets, completed (no limit tripped)."""
    fe, rmse = r.get("final_error_rad"), r.get("rmse_rad")
    return (r.get("reason") == "completed" and isinstance(fe, float) and fe <= FINAL_MAX
            and isinstance(rmse, float) and rmse <= RMSE_MAX)  # fmt: skip


def table(rows: list[dict[str, object]]) -> str:
    """The rows as a fixed-width table, then a summary line per rate."""
    head = (f"{'rate':>5} {'run':>3} {'final [rad]':>11} {'RMSE [rad]':>10} {'outcome':>10} "
            f"{'misses':>7} {'skipped':>7} {'comp mean':>9} {'comp p99':>8} {'frames':>6}  priority")  # fmt: skip
    lines = [head]
    for i, r in enumerate(rows):
        if "error" in r:
            lines.append(f"{r['rate']:>5g} {i:>3} failed (exit {r['status']}): {r['error']}")
            continue
        outcome = "held" if held(r) else ("completed" if r["reason"] == "completed" else "STOPPED")
        lines.append(
            f"{r['rate']:>5g} {i:>3} {r['final_error_rad']:>11.2e} {r['rmse_rad']:>10.2e} "
            f"{outcome:>10} {100 * float(r['miss_rate']):>6.1f}% {r['skipped']:>7} "  # type: ignore[arg-type]
            f"{r['compute_mean_ms']:>7.2f}ms {r['compute_p99_ms']:>6.2f}ms {r['frames']:>6}  "
            f"{r['priority']}" + ("" if r["reason"] == "completed" else f" [{r['reason']}]")
        )
    for row in summary(rows):
        lines.append(f"{row[0]}: {row[1]} runs held (final <= {FINAL_MAX:g} rad, RMSE <= "
                     f"{RMSE_MAX:g} rad, no limit tripped); final error max {row[2]} rad, RMSE "
                     f"max {row[3]} rad, deadline misses {row[4]}, skipped cycles max {row[5]}, "
                     f"compute mean / p99 {row[6]} ms; priority {row[7]}")  # fmt: skip
    return "\n".join(lines)


COLUMNS = ["rate", "runs held", "final error max [rad]", "RMSE max [rad]",
           "deadline misses (mean, max)", "skipped cycles (max)",
           "compute mean / p99 [ms] (worst run)", "priority"]  # fmt: skip


def summary(rows: list[dict[str, object]]) -> list[list[str]]:
    """One row per rate: runs held, worst final error and RMSE, miss rates, skipped cycles,
    compute time of the worst run, the priority reported."""
    out = []
    for rate in sorted({float(r["rate"]) for r in rows}):  # type: ignore[arg-type]
        of = [r for r in rows if r["rate"] == rate and "miss_rate" in r]
        n = len([r for r in rows if r["rate"] == rate])
        if not of:
            out.append([f"{rate:g} Hz", f"0 of {n}", "-", "-", "-", "-", "-", "-"])
            continue
        num = [(float(r["final_error_rad"] or "nan"), float(r["rmse_rad"] or "nan"),  # type: ignore[arg-type]
                float(r["miss_rate"]), int(r["skipped"]), float(r["compute_mean_ms"]),  # type: ignore[arg-type]
                float(r["compute_p99_ms"])) for r in of]  # type: ignore[arg-type]  # fmt: skip
        misses = [x[2] for x in num]
        worst = max(num, key=lambda x: x[5])
        out.append([
            f"{rate:g} Hz", f"{sum(held(r) for r in of)} of {n}",
            f"{max(x[0] for x in num):.1e}", f"{max(x[1] for x in num):.1e}",
            f"{100 * sum(misses) / len(misses):.1f} %, {100 * max(misses):.1f} %",
            str(max(x[3] for x in num)), f"{worst[4]:.2f} / {worst[5]:.2f}",
            "; ".join(sorted({str(r["priority"]) for r in of})),
        ])  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--hogs", type=int, default=4)
    ap.add_argument("--rates", type=float, nargs="+", default=[100.0, 200.0])
    ap.add_argument("--duration", type=float, default=6.0)
    ap.add_argument("--write-figures", action="store_true",
                    help="write docs/figures/loop-under-load.json")  # fmt: skip
    args = ap.parse_args()
    hogs = start_hogs(args.hogs)
    rows: list[dict[str, object]] = []
    try:
        time.sleep(0.5)
        load = os.getloadavg()[0]
        with tempfile.TemporaryDirectory(prefix="softwrist-load-") as tmp:
            for rate in args.rates:
                for i in range(args.runs):
                    rows.append(one_run(rate, args.duration, Path(tmp), i))
                    print(table(rows[-1:]).splitlines()[1], flush=True)
        load_end = os.getloadavg()[0]
    finally:
        stop_hogs(hogs)
    print(f"\n{args.hogs} CPU hogs beside the loop on {os.cpu_count()} cores; load average "
          f"{load:.1f} at the start, {load_end:.1f} at the end")  # fmt: skip
    print(table(rows))
    if args.write_figures:
        rates = " ".join(f"{r:g}" for r in args.rates)
        cmd = (f"benchmarks/bench_loop_under_load.py --runs {args.runs} --hogs {args.hogs} "
               f"--rates {rates} --write-figures")  # fmt: skip
        note = (f"{args.runs} real-time runs per rate of softwrist run --virtual --motion ulnar "
                f"(default design, 35 degrees, {args.duration:g} s) beside {args.hogs} CPU hogs "
                "on the 2-core machine shared with other work")  # fmt: skip
        path = write_figure("loop-under-load", cmd, columns=COLUMNS, rows=summary(rows),
                            note=note, load_at_start=f"{load:.1f}")  # fmt: skip
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
