"""Part files that cannot be read: set aside and run again on ``--resume`` (a real local
cluster), refused with their name by ``campaign report``; and a report of hostile run ids and
source whose rerun commands split back into the intended argv."""

from __future__ import annotations

import json
import shlex
from collections import Counter
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from campaign_helpers import softwrist

from softwrist.campaign.report import write_report
from softwrist.campaign.results import ResultWriter, read_results, row_schema
from softwrist.campaign.runner import prepare_folder
from softwrist.campaign.sampling import Run, iter_runs
from softwrist.campaign.spec import CampaignSpec, load_spec
from softwrist.cli.main import main

#: Three 0.3 s runs on the ideal rig loop.
SMALL = 'name = "small"\npreset = "ideal"\nduration_s = 0.3\ndesigns = ["robust"]\n'
SMALL += "[grid]\nstiffness_scale = [0.9, 1.0, 1.1]\n"


def fake_row(run: Run, rmse: float = 0.01, **extra: Any) -> dict[str, Any]:
    """A row of ``run`` with made-up metrics (every column the report reads)."""
    row = {"run_id": run.run_id, "index": run.index, "study": run.study.name,
           "design": run.design, "motion": run.motion.name, "sample": run.sample,
           "status": "ok", "diverged": False, "rmse_rad": rmse, "versions": "test"}  # fmt: skip
    row |= {f"param_{k}": v for k, v in run.params}
    return row | extra


def folder_with_parts(tmp_path: Path, n_parts: int = 3) -> tuple[CampaignSpec, Path, list[Path]]:
    """A campaign folder of SMALL with one part file per run (made-up rows)."""
    spec_file = tmp_path / "small.toml"
    spec_file.write_text(SMALL)
    spec = load_spec(spec_file)
    out = tmp_path / "c"
    prepare_folder(spec, out, resume=False)
    writer = ResultWriter(out / "runs", row_schema(spec), max_rows=1)
    for run in list(iter_runs(spec))[:n_parts]:
        writer.add(fake_row(run, 0.01 * (run.index + 1)))
    return spec, out, sorted((out / "runs").glob("part-*.parquet"))


def truncate(p: Path) -> None:
    data = p.read_bytes()
    p.write_bytes(data[: len(data) // 2])


def garbage(p: Path) -> None:
    p.write_bytes(b"PAR1 this is not a parquet file\n" * 20)


def without_run_id(p: Path) -> None:
    pq.write_table(pq.read_table(p).drop_columns(["run_id"]), p)


def string_rmse(p: Path) -> None:
    t = pq.read_table(p)
    i = t.schema.get_field_index("rmse_rad")
    pq.write_table(t.set_column(i, "rmse_rad", pa.array(["0.01"] * t.num_rows)), p)


def null_run_id(p: Path) -> None:
    t = pq.read_table(p)
    i = t.schema.get_field_index("run_id")
    pq.write_table(t.set_column(i, "run_id", pa.array([None] * t.num_rows, pa.string())), p)


SPOIL = {"truncated": truncate, "garbage": garbage, "no-run-id": without_run_id,
         "string-rmse": string_rmse, "null-run-id": null_run_id}  # fmt: skip


@pytest.mark.parametrize("kind", list(SPOIL))
def test_report_refuses_a_part_it_cannot_read_naming_the_file(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, out, parts = folder_with_parts(tmp_path)
    SPOIL[kind](parts[1])
    assert main(["campaign", "report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(parts[1]) in err and "internal error" not in err, err
    assert not (out / "report.md").exists()


def test_report_of_parts_without_rows_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec, out, _ = folder_with_parts(tmp_path, n_parts=0)
    pq.write_table(row_schema(spec).empty_table(), out / "runs" / "part-0-empty.parquet")
    assert main(["campaign", "report", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no results (1 part files without rows)" in err, err


@pytest.mark.parametrize("meta", ["{not json", '["a list"]', '{"source": 7}', ""])
def test_a_report_reads_past_a_campaign_json_it_cannot_use(meta: str, tmp_path: Path) -> None:
    _, out, _ = folder_with_parts(tmp_path)
    (out / "campaign.json").write_text(meta)
    md = write_report(out).read_text()
    assert "3 of 3 runs finished" in md and f"softwrist campaign {out / 'spec.toml'}" in md


def test_a_report_quotes_hostile_run_ids_and_source_in_its_rerun_commands(tmp_path: Path) -> None:
    spec, out, _ = folder_with_parts(tmp_path, n_parts=0)
    hostile = ["$(touch pwned)", "; rm -rf ~", "a'b\"c `id` | x", "../../etc", "--out=/tmp/x"]
    runs = list(iter_runs(spec))
    writer = ResultWriter(out / "runs", row_schema(spec))
    for i, rid in enumerate(hostile):
        writer.add(fake_row(runs[i % len(runs)], 1.0 + i, run_id=rid, index=i))
    writer.flush()
    source = tmp_path / "spec $(touch pwned); rm -rf ~ `id`.toml"  # the spec, where it was run
    source.write_text(SMALL)
    (out / "campaign.json").write_text(json.dumps({"name": "small", "source": str(source)}))
    md = write_report(out).read_text()
    cmds = [line for line in md.splitlines() if line.startswith("softwrist campaign ")]
    assert len(cmds) == len(hostile)
    ids = []
    for cmd in cmds:
        argv = shlex.split(cmd)
        assert argv[:3] == ["softwrist", "campaign", str(source)] and len(argv) == 6, argv
        assert argv[3].startswith("--only=") and argv[4] == "--out", argv
        ids.append(argv[3].removeprefix("--only="))
        folder = argv[5].removeprefix("rerun/")
        assert argv[5].startswith("rerun/") and folder.replace("_", "").replace("-", "").isalnum()
    assert sorted(ids) == sorted(hostile)
    table = md.split("## Worst runs")[1].split("Rerun one")[0]
    assert sum(line.startswith("| ") for line in table.splitlines()) == 1 + len(hostile)
    assert not (tmp_path / "pwned").exists()


def test_a_rerun_command_runs_the_run_it_names(tmp_path: Path) -> None:
    """The command parses as the campaign command line: the id is --only's value."""
    from softwrist.campaign.report import rerun_command
    from softwrist.cli.main import build_parser

    argv = shlex.split(rerun_command("/a b/$(x).toml", "--out=/tmp/x"))
    args = build_parser().parse_args(argv[1:])
    assert (args.spec, args.only, args.out) == (
        "/a b/$(x).toml",
        "--out=/tmp/x",
        "rerun/--out__tmp_x",
    )


def test_resume_sets_aside_unreadable_parts_and_runs_their_runs_again(tmp_path: Path) -> None:
    spec, out, parts = folder_with_parts(tmp_path)
    good = pq.read_table(parts[0]).column("run_id").to_pylist()
    truncate(parts[1])
    garbage(parts[2])
    bad = {p: p.read_bytes() for p in parts[1:]}
    res = softwrist("campaign", str(tmp_path / "small.toml"), "--out", str(out), "--resume",
                    "--workers", "1", "--no-progress")  # fmt: skip
    assert res.returncode == 0, res.stderr
    for p, data in bad.items():  # named, kept byte for byte, no longer read
        assert str(p) in res.stderr and not p.exists()
        assert p.with_name(p.name + ".corrupt").read_bytes() == data
    assert res.stderr.count("warning:") == 2
    assert "3 runs, 1 already done, 2 written (0 errors" in res.stdout
    ids: Counter[str] = Counter()
    for part in (out / "runs").glob("part-*.parquet"):
        ids.update(pq.read_table(part, columns=["run_id"]).column(0).to_pylist())
    assert ids == Counter(r.run_id for r in iter_runs(spec)) and good[0] in ids
    assert len(read_results(out / "runs")) == 3
