"""Aircraft descriptions: the shipped ones load, bad files fail naming file and key."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import pytest

from aoa_vs.dataset import REGIMES
from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError
from aoa_vs.flightgen.airframe import (
    Limits,
    Range,
    airframe_sha256,
    known_airframes,
    load_airframe,
)
from aoa_vs.resources import shipped_dir

from .scenarios import copy_rj90

SHIPPED = known_airframes()


def test_shipped_descriptions_are_the_project_and_two_stock_aircraft() -> None:
    assert {"rj90", "fokker100", "737"} <= set(SHIPPED)
    assert load_airframe("rj90").source == "project"
    assert load_airframe("737").source == "jsbsim"


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_description_loads(name: str) -> None:
    af = load_airframe(name)
    assert af.name == name
    assert tuple(r.name for r in af.regimes) == REGIMES
    assert af.regime("landing").flap_deg > af.regime("takeoff").flap_deg >= 0
    assert af.regime("clean").flap_deg == 0
    assert af.regime("landing").gamma_deg < 0 < af.regime("takeoff").gamma_deg
    prop, scale = af.stabilizer_property
    assert prop and scale > 0


def test_cg_conversion_round_trips() -> None:
    af = load_airframe("fokker100")
    assert af.cg_pct_mac(af.lemac_in) == 0.0
    assert af.cg_pct_mac(af.cg_x_in(25.0)) == pytest.approx(25.0)


def test_unknown_aircraft_lists_the_known_ones() -> None:
    with pytest.raises(ConfigError, match="unknown aircraft 'nope'.*fokker100"):
        load_airframe("nope")


def test_unknown_regime_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown regime 'cruise'"):
        load_airframe("fokker100").regime("cruise")


def _variant(tmp_path: Path, old: str, new: str, name: str = "fokker100") -> Path:
    text = (shipped_dir("aircraft") / f"{name}.toml").read_text()
    assert old in text
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(
    ("name", "old", "new", "message"),
    [
        ("fokker100", "mac_in = 149.605", "mac_in = -1.0",
         r"key 'mac_in': -1 is out of range \(must be > 0\)$"),
        ("fokker100", "mac_in = 149.605", "mac_inch = 149.605",
         r"missing key 'mac_in' \(the file has 'mac_inch'\)$"),
        ("fokker100", "lemac_in = 662.08", "lemac_in = 662.08\nlemac = 1",
         r"unknown key 'lemac' in the top level \(known: derive, description, "),
        ("fokker100", 'source = "jsbsim"', 'source = "x-plane"',
         r"key 'source': 'x-plane' is not one of project, jsbsim$"),
        ("fokker100", "kcas = [131.0, 150.0]", "kcas = [150.0, 131.0]",
         r"key 'regimes.landing.kcas': min 150 is larger than max 131$"),
        ("fokker100", "kcas = [131.0, 150.0]", "kcas = [131.0, 190.0]",
         r"key 'regimes.landing.kcas': upper speed 190 exceeds limits.max_kcas 180$"),
        ("fokker100", "kcas = [131.0, 150.0]", "kcas = [0.0, 150.0]",
         r"key 'regimes.landing.kcas': speeds must be > 0, got 0$"),
        ("fokker100", "slat_deg = 0.0", "slat_deg = 25.0",
         r"key 'regimes.landing.slat_deg': aircraft has no slats \(has_slats = false\)$"),
        ("fokker100", 'elevator_cmd = "fcs/elevator-cmd-norm"', "",
         r"missing key 'properties.elevator_cmd'$"),
        ("fokker100", 'elevator_cmd = "fcs/elevator-cmd-norm"', 'elevator_cmd = ""',
         r"key 'properties.elevator_cmd': must not be empty$"),
        ("fokker100", "gear_down = true", 'gear_down = "yes"',
         r"key 'regimes.landing.gear_down': expected true or false, got 'yes'$"),
        ("fokker100", "fuel_tanks = [0, 1]", "fuel_tanks = []",
         r"key 'mass.fuel_tanks': expected at least one integer, got \[\]$"),
        ("fokker100", "fuel_tanks = [0, 1]", "fuel_tanks = [0, -1]",
         r"key 'mass.fuel_tanks': -1 is out of range \(must be >= 0\)$"),
        ("fokker100", "n_engines = 2", "n_engines = 0",
         r"key 'n_engines': 0 is out of range \(must be >= 1\)$"),
        ("fokker100", "[presets]", "[presetz]", r"unknown key 'presetz' in the top level"),
        ("fokker100", "pitch_trim_deg_per_norm = 20.0535", "",
         r"key 'scaling.pitch_trim_deg_per_norm': must be > 0 without a stabilizer"),
        ("fokker100", "min_alpha_deg = 0.5, max_kcas = 180.0",
         "min_alpha_deg = 20.0, max_kcas = 180.0",
         r"key 'regimes.landing.limits.min_alpha_deg': 20 is not below max_alpha_deg 11.5$"),
        # the rj90's speed-programme data (crew stall speeds, cruise band), slats, stabilizer
        ("rj90", "max_cl = 0.60", "max_cl = -0.6",
         r"key 'regimes.clean.cruise.max_cl': -0.6 is out of range \(must be > 0\)$"),
        ("rj90", "mach = [0.60, 0.80]", "mach = [0.60, 1.20]",
         r"key 'regimes.clean.cruise.mach': expected 0 < min <= max < 1, got \[0.6, 1.2\]$"),
        ("rj90", "max_cl = 0.60 }", "max_cl = 0.60, fl = 1 }",
         r"unknown key 'regimes.clean.cruise.fl' in \[regimes.clean.cruise\] \(known: "
         r"altitude_ft, mach, max_cl\)$"),
        ("rj90", "max_alpha_mach = [0.20, 0.40,", "max_alpha_mach = [0.40, 0.20,",
         r"key 'regimes.clean.limits.max_alpha_mach': must be strictly increasing$"),
        ("rj90", "4.32, 3.87]", "4.32]",
         r"key 'regimes.clean.limits.max_alpha_at_mach_deg': 11 value\(s\) for 12 "
         r"max_alpha_mach point\(s\)$"),
        ("rj90", "max_alpha_at_mach_deg = [12.0,", "max_alpha_at_mach_deg = [13.0,",
         r"key 'regimes.clean.limits.max_alpha_at_mach_deg': 13 is out of range "
         r"\(must be <= 12\)$"),
        ("rj90", "cl_max = 2.55", "cl_max = 0",
         r"key 'regimes.landing.cl_max': 0 is out of range \(must be > 0\)$"),
        ("rj90", "wing_area_ft2 = 783.0", "wing_area_ft2 = 'big'",
         r"key 'wing_area_ft2': expected a finite number, got 'big'$"),
        ("rj90", "slat_cmd_per_deg = 0.04", "",
         r"key 'scaling.slat_cmd_per_deg': must be > 0 with has_slats = true, got 0$"),
    ],
)
def test_bad_description_names_file_and_key(tmp_path: Path, name: str, old: str, new: str,
                                            message: str) -> None:
    path = _variant(tmp_path, old, new, name)
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(path))}: {message}"):
        load_airframe(path)


def test_invalid_toml_is_a_config_error(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("name = [unclosed\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_airframe(path)


def test_rj90_regimes_carry_the_speed_programme_data() -> None:
    af = load_airframe("rj90")
    assert af.wing_area_ft2 == 783.0
    assert all(r.wing_area_ft2 == 783.0 and r.cl_max for r in af.regimes)
    cruise = af.regime("clean").cruise
    assert (cruise.altitude_ft.lo, cruise.altitude_ft.hi) == (25000.0, 39000.0)
    assert (cruise.mach.lo, cruise.mach.hi) == (0.60, 0.80)
    assert af.regime("landing").cruise is None


def test_description_dataclasses_validate_on_construction() -> None:
    """Built in Python, a bad description fails where it is made, naming the class and field."""
    af = load_airframe("rj90")
    reg = af.regime("landing")
    with pytest.raises(FieldError, match=r"^Range: key 'hi': 1 is below lo 2$"):
        Range(2.0, 1.0)
    with pytest.raises(FieldError, match=r"^Regime: key 'kcas': upper speed 1000 exceeds"):
        replace(reg, kcas=Range(100.0, 1000.0))
    with pytest.raises(FieldError, match=r"^Limits: key 'max_kcas': -1 is out of range"):
        replace(reg.limits, max_kcas=-1.0)
    with pytest.raises(FieldError, match=r"^CruiseBand: key 'mach': expected 0 < min"):
        replace(af.regime("clean").cruise, mach=Range(0.5, 1.2))
    with pytest.raises(FieldError, match=r"^Mass: key 'fuel_tanks': expected at least one"):
        replace(af.mass, fuel_tanks=())
    with pytest.raises(FieldError, match=r"^Airframe: key 'scaling.pitch_trim_deg_per_norm': "
                                         r"must be > 0 without a stabilizer"):
        replace(af, has_stabilizer=False)
    with pytest.raises(FieldError, match=r"^Airframe: key 'regimes': expected the regimes "
                                         r"landing, takeoff, clean"):
        replace(af, regimes=af.regimes[:2])
    with pytest.raises(FieldError, match=r"^Airframe: key 'properties.stabilizer_pos_deg': a "
                                         r"property name is needed with has_stabilizer"):
        replace(af, properties=replace(af.properties, stabilizer_pos_deg=""))
    bigger = replace(af, wing_area_ft2=800.0)  # the aircraft's area is every regime's
    assert all(r.wing_area_ft2 == 800.0 for r in bigger.regimes)


def test_aoa_limit_schedule_interpolates_holds_its_ends_and_caps_at_max_alpha() -> None:
    lim = Limits(max_alpha_deg=12.0, max_kcas=320.0, max_bank_deg=60.0,
                 max_alpha_mach=(0.2, 0.5, 0.8), max_alpha_at_mach_deg=(12.0, 9.0, 4.5))
    assert lim.scheduled and lim.lowest_max_alpha_deg == 4.5
    assert lim.max_alpha_at(0.1) == 12.0 and lim.max_alpha_at(0.9) == 4.5
    assert lim.max_alpha_at(0.35) == pytest.approx(10.5, abs=1e-12)
    assert lim.max_alpha_at(0.7) == pytest.approx(6.0, abs=1e-12)
    plain = Limits(max_alpha_deg=12.0, max_kcas=320.0, max_bank_deg=60.0)
    assert not plain.scheduled and plain.max_alpha_at(0.8) == 12.0
    assert plain.lowest_max_alpha_deg == 12.0
    # the rj90's clean limit falls with Mach as its stall AoA does; the flap regimes' do not
    af = load_airframe("rj90")
    clean = af.regime("clean").limits
    assert clean.max_alpha_at(0.2) == 12.0 and 4.0 < clean.max_alpha_at(0.78) < 5.0
    assert not af.regime("landing").limits.scheduled


def test_aircraft_hash_is_the_files_bytes_not_where_they_are_or_when(tmp_path: Path) -> None:
    a = copy_rj90(tmp_path / "a")
    b = copy_rj90(tmp_path / "deeper" / "b")
    os.utime(b, (0, 0))
    sha = load_airframe(a).sha256
    assert len(sha) == 64 and load_airframe(b).sha256 == sha == load_airframe("rj90").sha256
    # not read by JSBSim, not hashed: the model's source script
    (b.parent / "rj90" / "build_rj90.py").write_text("# edited\n")
    assert load_airframe(b).sha256 == sha
    for path in (b, b.parent / "rj90" / "Engines" / "rj90_tf14k.xml"):
        data = path.read_bytes()
        i = data.index(b"1")
        path.write_bytes(data[:i] + b"2" + data[i + 1:])  # one byte
        assert load_airframe(b).sha256 != sha
        path.write_bytes(data)
        assert load_airframe(b).sha256 == sha


def test_aircraft_hash_known_answer_and_stock_models(tmp_path: Path) -> None:
    # file names under the description's folder and lengths frame the bytes, sorted by name
    (tmp_path / "m").mkdir()
    (tmp_path / "x.toml").write_bytes(b"a")
    (tmp_path / "m" / "m.xml").write_bytes(b"bc")
    fake = SimpleNamespace(path=tmp_path / "x.toml", model="m", source="project")
    expected = hashlib.sha256(b"m/m.xml\x002\x00bc" b"x.toml\x001\x00a").hexdigest()
    assert airframe_sha256(fake) == expected
    # a stock model lives in the JSBSim wheel (identified by jsbsim_version): the description
    stock = tmp_path / "737.toml"
    shutil.copy(shipped_dir("aircraft") / "737.toml", stock)
    assert load_airframe(stock).sha256 == load_airframe("737").sha256 == hashlib.sha256(
        b"737.toml\x00" + str(stock.stat().st_size).encode() + b"\x00"
        + stock.read_bytes()).hexdigest()
