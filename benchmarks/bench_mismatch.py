"""The README's mismatch table: the shipped mismatch campaign and its report's grid tables.

Run:  .venv/bin/python benchmarks/bench_mismatch.py [--workers 2] [--plant cc-c] [--out DIR]

Exactly ``softwrist campaign src/softwrist/presets/campaigns/mismatch.toml --out DIR`` and
``softwrist campaign report DIR`` (the spec says what runs: every design over the plant-mismatch
grid on the rig preset, then the robust design on the pulse and the circle); prints the
report's grid tables, the wall time and the machine. ``--plant cc-c`` runs the same spec on the
compiled plant (a copy of the spec with only its plant changed; the rows equal the Python
plant's to rounding).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import platform
import sys
import tempfile
import time
from importlib import resources
from pathlib import Path

from softwrist.cli.main import main as softwrist

SPEC = Path(str(resources.files("softwrist") / "presets" / "campaigns" / "mismatch.toml"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--plant", default="cc", help="the spec's plant (cc) or cc-c")
    ap.add_argument("--out", type=Path, help="campaign folder (default: a temporary one)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        spec = SPEC
        if args.plant != "cc":
            spec = Path(tmp) / "mismatch.toml"
            spec.write_text(SPEC.read_text().replace('plant = "cc"', f'plant = "{args.plant}"'))
        out = args.out or Path(tmp) / "mismatch"
        t0 = time.perf_counter()
        with contextlib.redirect_stderr(io.StringIO()):
            status = softwrist(["campaign", str(spec), "--out", str(out),
                                "--workers", str(args.workers)])  # fmt: skip
        elapsed = time.perf_counter() - t0
        if status != 0 or softwrist(["campaign", "report", str(out)]) != 0:
            sys.exit(f"the campaign failed (exit {status}); see {out}")
        report = (out / "report.md").read_text()
    print(report[report.index("## Grid tables") :].strip())
    print(
        f"\n{platform.node()} ({platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs), Python {platform.python_version()}, "
        f"{time.strftime('%Y-%m-%d %H:%M')}, plant {args.plant}, {args.workers} workers, "
        f"{elapsed:.0f} s, load {os.getloadavg()[0]:.1f}"
    )


if __name__ == "__main__":
    main()
