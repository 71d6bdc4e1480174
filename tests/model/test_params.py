"""Parameter validation and TOML round trips."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import pytest

from softwrist.errors import ConfigError
from softwrist.io.config import PRESETS, apply_overrides, load_wrist, save_wrist
from softwrist.model.params import PayloadParams, TendonParams, WristParams


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: WristParams(length=-0.075), "wrist.length"),
        (lambda: WristParams(disc_mass=math.nan), "wrist.disc_mass"),
        (lambda: WristParams(tendons=TendonParams(angles=(), labels=())), "tendons.angles"),
        (lambda: WristParams(tendons=TendonParams(radius=0.03)), "tendons.radius"),
        (lambda: WristParams(stiffness=0.0), "wrist.stiffness"),
        (lambda: WristParams(disc_positions=(0.01, 0.2)), "wrist.disc_positions[1]"),
        (lambda: PayloadParams(mass=-1.0), "payload.mass"),
        (lambda: TendonParams(tension_max=-1.0), "tendons.tension_max"),
    ],
)
def test_bad_parameters_name_the_field(make, field: str) -> None:
    with pytest.raises(ConfigError) as info:
        make()
    msg = str(info.value)
    assert field in msg
    assert "\n" not in msg


def test_message_gives_value_and_range() -> None:
    with pytest.raises(
        ConfigError, match=r"wrist.length = -0.075 m is out of range; allowed \(0, 2\] m"
    ):
        WristParams(length=-0.075)


@pytest.mark.parametrize("name", list(PRESETS))
def test_presets_load_and_round_trip(name: str, tmp_path: Path) -> None:
    p = load_wrist(name)
    with_hand = replace(p, payload=PayloadParams(mass=0.35))
    for q in (p, with_hand):
        save_wrist(q, tmp_path / "w.toml")
        assert load_wrist(tmp_path / "w.toml") == q


def test_preset_values() -> None:
    a = load_wrist("default")
    assert a == replace(WristParams(), name=a.name)
    b = load_wrist("config-b")
    assert b.length == 0.06 and len(b.disc_positions) == 4
    three = load_wrist("paper-3-tendon")
    assert [round(math.degrees(x)) for x in three.tendons.angles] == [0, 120, 240]
    assert load_wrist("paper-printed").variant == "paper-printed"
    text = (Path(__file__).parents[2] / "src/softwrist/presets/default.toml").read_text()
    assert text.count("assumption") >= 8


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("[wrist]\nlength_m = 'long'\n", "wrist.length_m"),
        ("[wrist]\nlenght_m = 0.07\n", "unknown key wrist.lenght_m"),
        ("[tendons]\nangles_deg = []\nlabels = []\n", "tendons.angles_deg has 0 entries"),
        ("[wrist]\nlength_m = true\n", "wrist.length_m = True is not a number"),
        ("[wrist]\ngravity_on = 'false'\n", "wrist.gravity_on = 'false' must be true or false"),
        ("[payload]\nenabled = 'yes'\n", "payload.enabled"),
        ("[tendons]\nlabels = [1, 1, 2, 4]\n", "has duplicates"),
        ("this is not toml", "invalid TOML"),
    ],
)
def test_bad_files(tmp_path: Path, text: str, fragment: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=fragment):
        load_wrist(f)


def test_overrides() -> None:
    p = apply_overrides(
        WristParams(), {"kb": "0.35", "damping_ratio": "0.1", "payload_mass": "0.4"}
    )
    assert p.stiffness == 0.35 and p.damping_ratio == 0.1 and p.payload is not None
    with pytest.raises(ConfigError, match="unknown parameter"):
        apply_overrides(WristParams(), {"spring": "1"})
    with pytest.raises(ConfigError, match="wrist.stiffness"):
        apply_overrides(WristParams(), {"kb": "-1"})
