"""``softwrist campaign``: Monte Carlo runs and sweeps on Dask, and their report.

* ``softwrist campaign SPEC.toml --out DIR [--scheduler ADDRESS] [--workers N] [--resume]``
* ``softwrist campaign SPEC.toml --only RUN_ID --out DIR``: rerun one run here, with its
  trajectory, metrics and figures;
* ``softwrist campaign report DIR``: DIR/report.md and its figures.

Bad specs and folders exit 2 with one line; a cluster that cannot be reached or loses runs
exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from softwrist.campaign.spec import SHIPPED_SPECS, load_spec
from softwrist.cli.options import Number
from softwrist.errors import ConfigError

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``campaign`` subcommand."""
    p = sub.add_parser(
        "campaign",
        help="run a campaign spec (Monte Carlo, sweeps) on Dask, or report on one",
        description=(
            "Run every run of SPEC.toml (designs x motions x grid x samples) on a Dask cluster "
            "and write one Parquet row per run to DIR/runs as runs finish; `campaign report DIR` "
            "writes DIR/report.md with its figures. SPEC may name a shipped spec: "
            + ", ".join(SHIPPED_SPECS)
        ),
    )
    p.add_argument("spec", metavar="SPEC.toml|report", help="the campaign spec, or 'report'")
    p.add_argument("folder", nargs="?", metavar="DIR", help="(report) the campaign folder")
    p.add_argument("--out", metavar="DIR", help="campaign folder (results, spec copy)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="existing Dask scheduler, tcp://HOST:PORT"
    )
    p.add_argument("--workers", type=Number(int, 1, 64), default=2, metavar="N",
                   help="worker processes of the local cluster (default 2)")  # fmt: skip
    p.add_argument("--resume", action="store_true", help="go on with DIR, skipping finished runs")
    p.add_argument("--only", metavar="RUN_ID", help="rerun one run here and save its trajectory")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _report(args: argparse.Namespace) -> int:
    from softwrist.campaign.report import write_report

    if args.folder is None:
        raise ConfigError("campaign report needs the campaign folder: campaign report DIR")
    path = write_report(Path(args.folder))
    print(f"wrote {path}")
    return 0


def _only(args: argparse.Namespace, out: Path) -> int:
    from softwrist.campaign.runs import build_case, simulate
    from softwrist.campaign.sampling import iter_runs
    from softwrist.io.logs import write_metrics, write_trajectory
    from softwrist.viz.plots import save_figures

    spec = load_spec(args.spec)
    run_ = next((r for r in iter_runs(spec) if r.run_id == args.only), None)
    if run_ is None:
        raise ConfigError(f"--only {args.only}: no run of {args.spec} has this id")
    case = build_case(run_)
    result, metrics = simulate(case, run_.study.plant, run_.study.backend)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"--out {out}: cannot create the folder: {exc.strerror}") from None
    write_trajectory(result, out / "trajectory.csv")
    extra = {"run_id": run_.run_id, "design": run_.design, "motion": run_.motion.name,
             "params": dict(run_.params), "camera_seed": run_.camera_seed}  # fmt: skip
    write_metrics(metrics, out / "metrics.json", extra)
    save_figures(result, out, title=f"{run_.design}, {run_.motion.name}, run {run_.run_id}")
    print(json.dumps({"run_id": run_.run_id, **metrics.as_dict()}, indent=1))
    print(f"wrote {out}/trajectory.csv, metrics.json, response.png, error.png, tensions.png")
    return 1 if result.diverged else 0


def run(args: argparse.Namespace) -> int:
    """Run the campaign (or the report); 0, or 1 when the cluster failed or lost runs."""
    if args.spec == "report":
        return _report(args)
    if args.folder is not None:
        raise ConfigError(f"unexpected argument {args.folder!r} (the folder goes in --out)")
    if args.out is None:
        raise ConfigError("--out DIR is required")
    out = Path(args.out)
    if args.only:
        return _only(args, out)
    from softwrist.campaign.runner import ClusterError, check_campaign, open_client, run_campaign

    spec = load_spec(args.spec)
    check_campaign(spec, out, args.resume)
    try:
        with open_client(args.scheduler, args.workers) as client:
            res = run_campaign(spec, out, client, resume=args.resume,
                               progress=not args.no_progress)  # fmt: skip
    except ClusterError as exc:
        print(f"softwrist campaign: error: {exc}", file=sys.stderr)
        return 1
    print(f"{spec.name}: {res.total} runs, {res.skipped} already done, {res.written} written "
          f"({res.errors} errors, {res.diverged} diverged) in {res.elapsed_s:.1f} s; "
          f"results in {out}/runs")  # fmt: skip
    if res.lost:
        print(f"softwrist campaign: {res.lost} runs were lost by the cluster; rerun with --resume",
              file=sys.stderr)  # fmt: skip
        return 1
    return 0
