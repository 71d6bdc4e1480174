"""Every value a campaign gives the plant is range-checked before anything runs, with the rules of
``--plant-set`` and the wrist file, and a spec of too many runs is refused with its count."""

from __future__ import annotations

from pathlib import Path

import pytest

from softwrist.campaign import checks, sampling
from softwrist.campaign.checks import check_values
from softwrist.campaign.spec import MAX_RUNS, load_spec, parse_spec
from softwrist.cli.main import main
from softwrist.cli.options import plant_wrist
from softwrist.errors import ConfigError
from softwrist.model.params import WristParams

HEAD = 'preset = "ideal"\ndesigns = ["robust"]\n'
SOBOL = '\n[sample]\nmethod = "sobol"\nn = 64\n'


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[grid]\nkb = [0.5, -0.5]", "grid.kb = -0.5: wrist.stiffness = -0.5 N m/rad is out of "
         "range; allowed (0, 1000] N m/rad"),
        ("[grid]\nstiffness = [2000.0]", "grid.stiffness = 2000: wrist.stiffness = 2000 N m/rad "
         "is out of range; allowed (0, 1000] N m/rad"),
        ("[grid]\ninertia_scale = [0.0]", "grid.inertia_scale = 0 is out of range; allowed (0, inf)"),
        ("[grid]\nstiffness_scale = [-1.0]", "grid.stiffness_scale = -1 is out of range; allowed "
         "(0, inf)"),
        ("[grid]\ninertia_scale = [1e4]", "grid.inertia_scale = 10000: wrist.disc_mass = 60 kg is "
         "out of range; allowed [0, 10] kg"),
        ("[grid]\ninertia_scale = [30.0]\nhand = [false, true]", "grid.inertia_scale = 30 with "
         "hand = true: payload.mass = 12 kg is out of range; allowed [0, 10] kg"),
        ("[grid]\nzeta = [11.0]", "grid.zeta = 11: wrist.damping_ratio = 11 is out of range; "
         "allowed [0, 10]"),
        ("[grid]\nlength = [0.01]", "grid.length = 0.01: wrist.disc_positions[0] = 0.015 m is out "
         "of range; allowed (0, 0.01] m"),
        ("[grid]\ntendon_radius = [0.05]", "grid.tendon_radius = 0.05: tendons.radius = 0.05 m is "
         "out of range; allowed (0, 0.02) m"),
        ("[grid]\npayload_mass = [-0.1]", "grid.payload_mass = -0.1: payload.mass = -0.1 kg is out "
         "of range; allowed [0, 10] kg"),
        ("[distributions]\nkb = { uniform = [-0.5, 0.5] }" + SOBOL, "distributions.kb = -0.5 (the "
         "low end of uniform = [-0.5, 0.5]): wrist.stiffness = -0.5 N m/rad is out of range"),
        ("[distributions]\ninertia_scale = { uniform = [0.0, 1.0] }" + SOBOL, "distributions."
         "inertia_scale = 0 (the low end of uniform = [0, 1]) is out of range; allowed (0, inf)"),
        ("[distributions]\ndamping_ratio = { normal = [0.1, 0.05] }" + SOBOL, "(drawn by normal = "
         "[0.1, 0.05], sample "),
        ("[distributions]\ndisc_mass = { lognormal = [5.0, 0.5] }" + SOBOL, "(drawn by lognormal "
         "= [5, 0.5], sample "),
        ("duration_s = 1e9", "duration_s = 1e+09 s is out of range; allowed (0, 3600] s"),
        ('motions = [{ motion = "ulnar", duration_s = 0.0 }]', "motions[0].duration_s = 0 s is "
         "out of range; allowed (0, 3600] s"),
        ("[[study]]\nname = 'a'\n[study.grid]\nkb = [0.0]", "study[0].grid.kb = 0: "
         "wrist.stiffness = 0 N m/rad is out of range; allowed (0, 1000] N m/rad"),
    ],
)  # fmt: skip
def test_a_value_out_of_range_exits_2_naming_key_value_and_range_before_any_run(
    text: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(HEAD + text + "\n")
    out = tmp_path / "out"
    assert main(["campaign", str(spec), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(spec) in err and message in err, err
    assert "Traceback" not in err and not out.exists()


def test_the_value_rules_are_those_of_plant_set() -> None:
    """Where ``--plant-set`` refuses a value, the spec check refuses it with the same reason."""
    for name, value in (("kb", -0.5), ("zeta", 11.0), ("length", 0.01), ("payload_mass", -1.0)):
        with pytest.raises(ConfigError) as cli:
            plant_wrist(WristParams(), [f"{name}={value!r}"])
        with pytest.raises(ConfigError) as camp:
            check_values(parse_spec({"preset": "ideal", "grid": {name: [value]}}))
        reason = str(cli.value).split(": ", 1)[1]
        assert str(camp.value).endswith(reason), (str(cli.value), str(camp.value))


def test_good_distributions_pass_and_the_shipped_specs_pass() -> None:
    check_values(parse_spec({"preset": "ideal", "distributions": {
        "damping_ratio": {"uniform": [0.0, 0.2]}, "stiffness_scale": {"lognormal": [1.0, 0.2]},
        "zeta": {"normal": [0.5, 0.05]}}, "sample": {"method": "random", "n": 200}}))  # fmt: skip
    for name in ("mismatch", "monte-carlo"):
        check_values(load_spec(name))


@pytest.mark.parametrize("method", ["sobol", "random", "lhs"])
def test_the_draws_checked_are_the_draws_the_runs_get(
    method: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    spec = parse_spec({"preset": "ideal", "distributions": {"zeta": {"normal": [0.3, 0.1]}},
                       "sample": {"method": method, "n": 300}})  # fmt: skip
    drawn = [dict(r.params)["zeta"] for r in sampling.iter_runs(spec)]
    monkeypatch.setattr(checks, "CHECK_CHUNK", 7)  # the extremes over chunks, not in one
    (low, i), (high, j) = checks._drawn(spec, 0, 0)
    assert (low, high) == (min(drawn), max(drawn))
    assert drawn[i] == low and drawn[j] == high


#: Seven grid parameters of 60 values each (the issue's 2.8e12-run grid), two hands.
BIG_GRID = "[grid]\n" + "".join(
    f"{k} = [{', '.join(f'{0.1 + i / 1000:g}' for i in range(60))}]\n"
    for k in ("zeta", "damping_ratio", "kb", "stiffness", "disc_mass", "backbone_mass", "length")
)


@pytest.mark.parametrize(
    ("text", "count"),
    [
        ('[distributions]\nkb = { normal = [0.5, 0.01] }\n[sample]\nmethod = "sobol"\n'
         "n = 1000000000000", 10**12),
        (BIG_GRID + "hand = [false, true]", 60**7 * 2),
        ('designs = "all"\nmotions = ["ulnar", "radial", "flexion", "extension"]\n'
         '[distributions]\nkb = { uniform = [0.4, 0.6] }\n[sample]\nmethod = "saltelli"\n'
         "n = 100000", None),
    ],
    ids=["sobol-1e12", "grid-5.6e12", "saltelli"],
)  # fmt: skip
def test_a_spec_over_the_run_limit_is_refused_with_its_count_without_enumerating_it(
    text: str,
    count: int | None,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def no_enumeration(*args: object) -> None:
        raise AssertionError("the runs were enumerated")

    for module in (sampling, checks):
        monkeypatch.setattr(module, "unit_points", no_enumeration)
    monkeypatch.setattr(sampling, "iter_runs", no_enumeration)
    spec = tmp_path / "big.toml"
    spec.write_text(("" if "designs" in text else HEAD) + text + "\n")
    if count is None:  # every design, 4 motions, 100000 x (1 + 2) Saltelli rows
        from softwrist.simulation.controllers import CONTROLLERS

        count = len(CONTROLLERS) * 4 * 100_000 * 3
    assert main(["campaign", str(spec), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"the spec has {count:,} runs" in err, err
    assert f"at most {MAX_RUNS:,}" in err and not (tmp_path / "out").exists()
