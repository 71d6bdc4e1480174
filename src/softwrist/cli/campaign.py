"""``softwrist campaign``: Monte Carlo runs and sweeps on Dask, and their report.

* ``softwrist campaign SPEC.toml --out DIR [--scheduler ADDRESS] [--workers N] [--resume]``
* ``softwrist campaign SPEC.toml --only RUN_ID --out DIR``: rerun one run here, with its
  trajectory, metrics and figures;
* ``softwrist campaign report DIR``: DIR/report.md and its figures.

Everything is checked before anything runs: the campaign extra, the spec (its keys, every value
and the run count), the folder and the scheduler's address and security. Bad input exits 2 with
one line; a cluster that cannot be reached or loses runs exits 1.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, NoReturn

from softwrist.campaign.spec import MAX_RUNS, SHIPPED_SPECS, CampaignSpec, StudySpec, load_spec
from softwrist.cli.extras import require_extra
from softwrist.cli.options import Number, check_output_dir
from softwrist.errors import ConfigError

__all__ = ["register", "run"]

_RUN_HELP = (
    "Run every run of SPEC (designs x motions x grid x samples, at most {max_runs:,}) on a Dask "
    "cluster and write one Parquet row per run to DIR/runs as runs finish. SPEC is a TOML file "
    "or a shipped spec: {shipped}. The spec, every value it gives the plant, the run count, "
    "DIR and the scheduler are checked before anything runs. Other forms: `campaign SPEC --only "
    "RUN_ID --out DIR` reruns one run here with its trajectory and figures; `campaign report "
    "DIR` writes DIR/report.md (see `campaign report --help`). A Dask scheduler and its workers "
    "can run code on this computer (results arrive as pickles): use only a cluster you trust, "
    "over tls:// off this machine (docs/campaign.md)."
)
_REPORT_HELP = (
    "Write DIR/report.md and its figures in DIR/report/ from the campaign folder DIR (its "
    "runs/part-*.parquet, spec.toml and campaign.json): the divergence rate per design, box plots "
    "of each metric per design (angles in rad, times in s, tensions in N), the ten worst runs "
    "with the shell-quoted command that reruns each, and what drives the tracking error "
    "(Spearman rank correlations; Sobol indices for saltelli studies). A part file that cannot "
    "be read is refused with its name (exit 2)."
)


def _summary(spec: CampaignSpec) -> str:
    def durations(s: StudySpec) -> str:
        return ", ".join(sorted({f"{m.duration_s or s.duration_s:g}" for m in s.motions}))

    def cases(s: StudySpec) -> str:
        if s.tac is not None:
            plants = ", ".join(s.tac.plants)
            return (f"{len(s.tac.plants)} plants ({plants}) x {s.tac.trials} TAC trials x "
                    f"{s.n_grid} grid points x {s.n_samples} samples")  # fmt: skip
        return (f"{len(s.motions)} motions x {s.n_grid} grid points x {s.n_samples} samples, "
                f"plant {s.plant}, runs of {durations(s)} s")  # fmt: skip

    studies = "; ".join(f"study {s.name}: {len(s.designs)} designs x {cases(s)}"
                        for s in spec.studies)  # fmt: skip
    return f"\nSPEC {spec.source or spec.name}: {spec.n_runs:,} runs ({studies}).\n"


class _Help(argparse.Action):
    """``-h/--help`` of the form on the command line: ``campaign report --help`` the report's,
    ``campaign SPEC --help`` the run's with a summary of SPEC, ``campaign --help`` the run's."""

    def __init__(self, option_strings: list[str], dest: str, **kwargs: Any) -> None:
        super().__init__(option_strings, argparse.SUPPRESS, nargs=0, default=argparse.SUPPRESS,
                         help="show the help of this form of campaign and exit")  # fmt: skip

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: Any, option_string: str | None = None) -> NoReturn:  # fmt: skip
        spec = getattr(namespace, "spec", None)
        if spec == "report":
            text = _report_parser(parser.prog).format_help()
        else:
            text = parser.format_help()
            if spec is not None:
                try:
                    text += _summary(load_spec(spec))
                except ConfigError as exc:
                    text += f"\nSPEC: {exc}\n"
        parser._print_message(text, sys.stdout)
        parser.exit()


def _report_parser(prog: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=f"{prog} report", description=_REPORT_HELP, add_help=False)
    p.add_argument("folder", metavar="DIR", help="the campaign folder (the --out of the campaign)")
    p.add_argument("-h", "--help", action="help", help="show this help and exit")
    return p


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Add the ``campaign`` subcommand."""
    p = sub.add_parser(
        "campaign",
        help="run a campaign spec (Monte Carlo, sweeps) on Dask, or report on one",
        description=_RUN_HELP.format(max_runs=MAX_RUNS, shipped=", ".join(SHIPPED_SPECS)),
        add_help=False,
    )
    p.add_argument("-h", "--help", action=_Help)
    p.add_argument("spec", metavar="SPEC.toml|report", help="the campaign spec, or 'report'")
    p.add_argument("folder", nargs="?", metavar="DIR", help="(report) the campaign folder")
    p.add_argument("--out", metavar="DIR", help="campaign folder: spec.toml, campaign.json, runs/")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, tcp://HOST:PORT (loopback, or any host with "
                        "--insecure) or tls://HOST:PORT with the --tls-* files (default: a local "
                        "cluster on 127.0.0.1)")  # fmt: skip
    p.add_argument("--tls-ca-file", type=Path, metavar="PEM",
                   help="tls://: the CA the scheduler's and workers' certificates are signed by "
                        "(default: distributed.comm.tls.ca-file of the Dask config)")  # fmt: skip
    p.add_argument("--tls-cert", type=Path, metavar="PEM",
                   help="tls://: this client's certificate (default: the Dask config's "
                        "distributed.comm.tls.client.cert)")  # fmt: skip
    p.add_argument("--tls-key", type=Path, metavar="PEM",
                   help="tls://: this client's private key, unless --tls-cert holds it (default: "
                        "the Dask config's distributed.comm.tls.client.key)")  # fmt: skip
    p.add_argument("--insecure", action="store_true",
                   help="allow a plain tcp:// scheduler off this machine (its network and "
                        "everyone on it can read the runs and run code here)")  # fmt: skip
    p.add_argument("--workers", type=Number(int, 1, 64), default=2, metavar="N",
                   help="worker processes of the local cluster, 1..64 (default 2)")  # fmt: skip
    p.add_argument("--resume", action="store_true",
                   help="go on with DIR, skipping finished runs; unreadable part files are set "
                        "aside as NAME.corrupt and their runs run again")  # fmt: skip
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
    from softwrist.campaign.checks import check_values
    from softwrist.campaign.runs import build_case, simulate
    from softwrist.campaign.sampling import iter_runs
    from softwrist.io.logs import write_metrics, write_trajectory
    from softwrist.viz.plots import save_figures

    spec = load_spec(args.spec)
    check_values(spec)
    run_ = next((r for r in iter_runs(spec) if r.run_id == args.only), None)
    if run_ is None:
        raise ConfigError(f"--only {args.only}: no run of {args.spec} has this id")
    if run_.tac is not None:
        from softwrist.campaign.runs import execute_run

        row = execute_run(run_)  # a TAC trial: its row (softwrist tac plots trials)
        print(json.dumps({k: v for k, v in row.items() if v is not None}, indent=1))
        return 1 if row["diverged"] or row["status"] != "ok" else 0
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


def _check_options(args: argparse.Namespace) -> Any:
    """The scheduler's security (None: plain TCP or a local cluster); ConfigError for options
    that do not fit together or an address that is refused."""
    from softwrist.campaign.cluster import TLSFiles, scheduler_security

    files = TLSFiles(args.tls_ca_file, args.tls_cert, args.tls_key)
    if args.scheduler is None:
        if files.given or args.insecure:
            raise ConfigError("--tls-* and --insecure apply to --scheduler only (the local "
                              "cluster listens on 127.0.0.1)")  # fmt: skip
        return None
    return scheduler_security(args.scheduler, files, args.insecure)


def run(args: argparse.Namespace) -> int:
    """Run the campaign (or the report); 0, or 1 when the cluster failed or lost runs."""
    require_extra("campaign", "softwrist campaign")
    if args.spec == "report":
        return _report(args)
    if args.folder is not None:
        raise ConfigError(f"unexpected argument {args.folder!r} (the folder goes in --out)")
    if args.out is None:
        raise ConfigError("--out DIR is required")
    out = Path(args.out)
    check_output_dir(out, "--out")
    if args.only:
        return _only(args, out)
    from softwrist.campaign.runner import ClusterError, check_campaign, open_client, run_campaign

    security = _check_options(args)
    spec = load_spec(args.spec)
    for part, problem in check_campaign(spec, out, args.resume):
        print(f"softwrist campaign: warning: {problem}; it is kept as {part.name}.corrupt and "
              "its runs are run again", file=sys.stderr)  # fmt: skip
    try:
        with open_client(args.scheduler, args.workers, security) as client:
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
