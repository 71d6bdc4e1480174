"""Campaign specs: parsing errors, the samplers' defining properties, run ids, and the shipped
mismatch spec against the grid of benchmarks/bench_mismatch.py."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from softwrist.campaign import sampling
from softwrist.campaign.runs import build_case
from softwrist.campaign.sampling import iter_runs
from softwrist.campaign.spec import load_spec, parse_spec
from softwrist.cli.main import main
from softwrist.model.params import PayloadParams, WristParams
from softwrist.simulation.controllers import CONTROLLERS


def spec_of(**doc):
    base = {"designs": ["robust"], "motions": ["ulnar"], "preset": "ideal"}
    return parse_spec(base | doc)


def params(spec) -> np.ndarray:
    return np.array([[v for _, v in r.params] for r in iter_runs(spec)], dtype=float)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('designs = ["robust", "pid"]', "designs: unknown design 'pid'"),
        ('plant = "fem"', "plant = 'fem'; allowed: cc, cc-c, twin"),
        ('backend = "rust"', "backend = 'rust'; allowed: python, c"),
        (
            'designs = ["pi-travel"]\nbackend = "c"',
            "backend = 'c': design 'pi-travel' has no C export",
        ),
        ('colour = "red"', "unknown key colour"),
        ('motions = [{ motion = "pronation" }]', "motions[0].motion = 'pronation'"),
        ("[grid]\nkb_scale = [1.0]", "grid.kb_scale: unknown parameter 'kb_scale'"),
        ("[grid]\nkb = []", "grid.kb = [] must be a non-empty list"),
        ("[grid]\nkb = [0.3, 0.3]", "grid.kb = [0.3, 0.3] repeats a value"),
        (
            "[distributions]\nkb = { gamma = [1, 2] }",
            "distributions.kb: unknown distribution 'gamma'",
        ),
        (
            "[distributions]\nkb = { uniform = [2, 1] }",
            "distributions.kb.uniform = [2, 1]: low must be below high",
        ),
        (
            "[distributions]\nhand = { uniform = [0, 1] }",
            "distributions.hand: a true/false or grid parameter",
        ),
        (
            "[distributions]\nkb = { normal = [0.5, 0.1] }",
            "sample.n = None must be a positive integer",
        ),
        (
            '[distributions]\nkb = { normal = [0.5, 0.1] }\n[sample]\nmethod = "halton"\nn = 4',
            "sample.method = 'halton'",
        ),
        ("duration_s = -1.0", "duration_s = -1 s is out of range; allowed (0, 3600] s"),
        (
            "[[study]]\nname = 'a'\n[study.grid]\nzeta = [true]",
            "study[0].grid.zeta = True must be a finite number",
        ),
    ],
)
def test_bad_specs_exit_2_with_one_line_naming_the_field(
    text: str, field: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(text + "\n")
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(spec) in err and field in err, err
    assert not (tmp_path / "out").exists()


def test_counts_are_the_product_of_grid_samples_motions_designs() -> None:
    s = parse_spec({"designs": "all", "motions": ["ulnar", "radial", "flexion"],
                    "grid": {"hand": [False, True], "kb": [0.4, 0.5, 0.6]},
                    "distributions": {"zeta": {"uniform": [0, 0.1]}}, "sample": {"n": 7}})  # fmt: skip
    runs = list(iter_runs(s))
    assert s.n_runs == len(runs) == len(CONTROLLERS) * 3 * 6 * 7
    assert [r.index for r in runs] == list(range(len(runs)))
    assert len({r.run_id for r in runs}) == len(runs)


def test_sobol_points_do_not_depend_on_the_chunk_size(monkeypatch: pytest.MonkeyPatch) -> None:
    s = spec_of(distributions={"kb": {"uniform": [0.3, 0.7]}, "zeta": {"normal": [0.1, 0.02]}},
                sample={"method": "sobol", "n": 37})  # fmt: skip
    whole = params(s)
    monkeypatch.setattr(sampling, "CHUNK", 5)
    assert np.array_equal(params(s), whole)
    assert whole.shape == (37, 2) and np.all((whole[:, 0] >= 0.3) & (whole[:, 0] < 0.7))


def test_latin_hypercube_puts_one_point_in_each_stratum_of_each_parameter() -> None:
    n = 50
    s = spec_of(distributions={"kb": {"uniform": [0.0, 1.0]}, "zeta": {"uniform": [0.0, 2.0]}},
                sample={"method": "lhs", "n": n})  # fmt: skip
    p = params(s)
    for col, width in ((0, 1.0), (1, 2.0)):
        assert sorted(np.floor(p[:, col] / width * n).astype(int)) == list(range(n))


def test_random_draws_have_the_distributions_moments() -> None:
    n = 4000
    s = spec_of(distributions={"kb": {"normal": [0.5, 0.05]}, "length": {"lognormal": [0.075, 0.1]},
                               "zeta": {"uniform": [0.1, 0.3]}},
                sample={"method": "random", "n": n})  # fmt: skip
    p = params(s)
    assert abs(p[:, 0].mean() - 0.5) < 4 * 0.05 / math.sqrt(n)
    assert abs(p[:, 0].std() / 0.05 - 1) < 0.05
    assert abs(np.median(np.log(p[:, 1])) - math.log(0.075)) < 4 * 0.1 * 1.26 / math.sqrt(n)
    assert abs(np.log(p[:, 1]).std() / 0.1 - 1) < 0.05
    assert p[:, 2].min() >= 0.1 and p[:, 2].max() < 0.3 and abs(p[:, 2].mean() - 0.2) < 0.005


def test_saltelli_rows_mix_a_and_b_one_column_at_a_time() -> None:
    d, n = 3, 8
    s = spec_of(distributions={k: {"uniform": [0.0, 1.0]} for k in ("kb", "zeta", "length")},
                sample={"method": "saltelli", "n": n})  # fmt: skip
    p = params(s).reshape(n, d + 2, d)
    a, b = p[:, 0], p[:, -1]
    for i in range(d):
        expect = a.copy()
        expect[:, i] = b[:, i]
        assert np.array_equal(p[:, 1 + i], expect)
    assert np.all(a != b)


def test_run_ids_are_stable_and_extending_a_grid_keeps_the_other_runs() -> None:
    def ids(values):
        return {(r.params, r.design): (r.run_id, r.camera_seed)
                for r in iter_runs(spec_of(designs=["robust", "paper"], grid={"kb": values}))}  # fmt: skip

    small, large = ids([0.4, 0.6]), ids([0.4, 0.5, 0.6])
    assert small == ids([0.4, 0.6]) and all(large[k] == v for k, v in small.items())
    cams = {k[0]: v[1] for k, v in large.items()}
    assert all(large[(p, "paper")][1] == cam for p, cam in cams.items())  # designs share noise
    assert len(set(cams.values())) == 3


def test_a_100000_run_spec_is_enumerated_lazily() -> None:
    s = parse_spec({"designs": ["robust", "paper", "pi-travel", "mrac", "computed-torque"], "motions": ["ulnar", "flexion"], "grid": {"hand": [False, True]},
                    "distributions": {"kb": {"lognormal": [0.5, 0.2]}}, "sample": {"n": 5000}})  # fmt: skip
    assert s.n_runs == 100_000
    it = iter_runs(s)
    first = list(itertools.islice(it, 3))
    assert [r.index for r in first] == [0, 1, 2] and it.gi_frame is not None


def nominal(hand: bool) -> WristParams:
    return WristParams(payload=PayloadParams() if hand else None)


def bench_plant(k: float, inertia: float, zeta: float, hand: bool) -> WristParams:
    """The plant of bench_mismatch.py, field by field."""
    m = nominal(hand)
    p = WristParams(
        disc_mass=m.disc_mass * inertia, backbone_mass=m.backbone_mass * inertia,
        disc_inertia_x=m.disc_inertia_x * inertia, disc_inertia_z=m.disc_inertia_z * inertia,
        tendons=replace(m.tendons, mass=m.tendons.mass * inertia),
        stiffness=m.stiffness * k, damping_ratio=zeta,
        payload=None if not hand else PayloadParams(mass=0.4 * inertia,
            inertia_x=m.payload.inertia_x * inertia, inertia_z=m.payload.inertia_z * inertia),
    )  # fmt: skip
    return p


def test_the_shipped_mismatch_spec_is_the_benchmark_grid() -> None:
    spec = load_spec("mismatch")
    grid = {
        (r.design, *(v for _, v in r.params)): r for r in iter_runs(spec) if r.study.name == "grid"
    }
    want = {(n, h, k, i, z) for h in (False, True) for k, i, z in
            itertools.product((0.7, 1.0, 1.3), (0.8, 1.2), (0.0, 0.2))
            for n in set(CONTROLLERS) - {"nmpc"}}  # fmt: skip
    assert set(grid) == want
    for (design, hand, k, inertia, zeta), run in grid.items():
        case = build_case(run)
        assert replace(case.plant, name="") == replace(bench_plant(k, inertia, zeta, hand), name="")
        assert replace(case.model, name="") == replace(nominal(hand), name="")
        assert case.design == design
        assert (case.preset, case.seed, case.duration, case.motion) == ("rig", 0, 10.0, "ulnar")
    extra = [build_case(r) for r in iter_runs(spec) if r.study.name != "grid"]
    kinds = {(c.circle, c.disturbance, c.duration) for c in extra}
    assert len(extra) == 16 and kinds == {(True, False, 8.0), (False, True, 6.0)}


def test_a_mismatch_run_equals_the_benchmark_s_own_simulation() -> None:
    from softwrist.campaign.runs import execute_run
    from softwrist.control.paths import LinePath
    from softwrist.simulation.controllers import make_controller
    from softwrist.simulation.metrics import compute_metrics
    from softwrist.simulation.rig import rig_preset
    from softwrist.simulation.rig_loop import simulate_rig
    from softwrist.simulation.scenarios import paper_scenario

    run = next(r for r in iter_runs(load_spec("mismatch"))
               if r.design == "paper" and dict(r.params) == {"hand": True, "stiffness_scale": 0.7,
                                                            "inertia_scale": 1.2, "damping_ratio": 0.2})  # fmt: skip
    row = execute_run(run)
    model, rig, sc = nominal(True), rig_preset(), paper_scenario("ulnar")
    r = simulate_rig(bench_plant(0.7, 1.2, 0.2, True), make_controller("paper", model, 0.0, rig),
                     LinePath(sc.reference), rig, sc.duration)  # fmt: skip
    m = compute_metrics(r)
    for key in ("rmse_rad", "steady_state_error_rad", "settling_time_s", "peak_tension_N"):
        assert row[key] == getattr(m, key), key
