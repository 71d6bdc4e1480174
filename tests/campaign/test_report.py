"""The campaign report: its tables against the rows, its rerun commands, and Sobol indices of a
function whose indices are known in closed form."""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import pytest
from campaign_helpers import softwrist

from softwrist.campaign.report import write_report
from softwrist.campaign.results import ResultWriter, read_results, row_schema
from softwrist.campaign.runner import prepare_folder
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec
from softwrist.cli.main import main


def test_report_of_a_cluster_campaign(clean_run: Path) -> None:
    rows = read_results(clean_run / "runs").to_pylist()
    assert softwrist("campaign", "report", str(clean_run)).returncode == 0
    md = (clean_run / "report.md").read_text()
    assert f"{len(rows)} of 12 runs finished" in md
    diverged = sum(r["diverged"] for r in rows)
    assert f"| robust | {len(rows)} | {diverged} |" in md
    for png in ("divergence", "rmse_rad", "steady_state_error_rad", "settling_time_s"):
        assert (clean_run / "report" / f"{png}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"(report/{png}.png)" in md
    worst = max(rows, key=lambda r: r["rmse_rad"])
    assert re.search(rf"\| `{worst['run_id']}` \| robust \|", md)
    assert "| robust | " in md.split("## What drives the error")[1]
    # the first rerun command reproduces the worst run's metrics
    cmd = next(line for line in md.splitlines() if line.startswith("softwrist campaign "))
    args = shlex.split(cmd)[1:]
    args[args.index("--out") + 1] = str(clean_run / args[args.index("--out") + 1])
    res = softwrist(*args)
    assert res.returncode == 0, res.stderr
    out = Path(args[args.index("--out") + 1])
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["rmse_rad"] == worst["rmse_rad"] and (out / "response.png").exists()


def test_sobol_indices_of_an_additive_function(tmp_path: Path) -> None:
    spec_file = tmp_path / "saltelli.toml"
    spec_file.write_text(
        'preset = "ideal"\ndesigns = ["robust"]\n[distributions]\n'
        "kb = { uniform = [0.1, 1.1] }\nzeta = { uniform = [0.0, 1.0] }\n"
        '[sample]\nmethod = "saltelli"\nn = 1024\n'
    )
    spec = load_spec(spec_file)
    out = tmp_path / "c"
    prepare_folder(spec, out, resume=False)
    writer = ResultWriter(out / "runs", row_schema(spec), max_wait_s=1e9, max_rows=10**6)
    for run in iter_runs(spec):  # y = 5 x1 + x2, both of width 1: S1 = ST = 25/26 and 1/26
        x = dict(run.params)
        writer.add({"run_id": run.run_id, "index": run.index, "study": run.study.name,
                    "design": run.design, "motion": run.motion.name, "sample": run.sample,
                    "param_kb": x["kb"], "param_zeta": x["zeta"], "status": "ok",
                    "diverged": False, "rmse_rad": 5 * x["kb"] + x["zeta"], "versions": "test"})  # fmt: skip
    writer.flush()
    md = write_report(out).read_text()
    row = next(line for line in md.splitlines() if line.startswith("| robust | ulnar | - |"))
    cells = [c.strip() for c in row.strip("|").split("|")][3:]
    s1_st = [tuple(float(v) for v in c.split(" / ")) for c in cells]
    for (s1, st), want in zip(s1_st, (25 / 26, 1 / 26), strict=True):
        assert s1 == pytest.approx(want, abs=0.05) and st == pytest.approx(want, abs=0.05)


def test_report_of_a_folder_without_results_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["campaign", "report", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no results" in err
