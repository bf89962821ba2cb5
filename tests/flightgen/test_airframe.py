"""Aircraft descriptions: the shipped ones load, bad files fail naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from aoa_vs.dataset import REGIMES
from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.airframe import known_airframes, load_airframe
from aoa_vs.resources import shipped_dir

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
        ("fokker100", "mac_in = 149.605", "mac_in = -1.0", r"mac_in: must be > 0"),
        ("fokker100", "mac_in = 149.605", "mac_inch = 149.605", r"mac_inch: unknown key"),
        ("fokker100", 'source = "jsbsim"', 'source = "x-plane"', r"source: must be one of"),
        ("fokker100",
         "kcas = [122.0, 132.0]", "kcas = [132.0, 122.0]", r"regimes.landing.kcas: expected"),
        ("fokker100",
         "kcas = [122.0, 132.0]", "kcas = [122.0, 190.0]", r"regimes.landing.kcas: upper speed"),
        ("fokker100",
         "slat_deg = 0.0", "slat_deg = 25.0", r"regimes.landing.slat_deg: aircraft has no"),
        ("fokker100",
         'elevator_cmd = "fcs/elevator-cmd-norm"', "", r"properties.elevator_cmd: missing"),
        ("fokker100", "gear_down = true", 'gear_down = "yes"', r"gear_down: expected true/false"),
        ("fokker100",
         "fuel_tanks = [0, 1]", "fuel_tanks = []", r"mass.fuel_tanks: expected a list"),
        ("fokker100", "n_engines = 2", "n_engines = 0", r"n_engines: must be >= 1"),
        ("fokker100", "[presets]", "[presetz]", r"presetz: unknown key"),
        # the rj90's speed-programme data (crew stall speeds, cruise band)
        ("rj90", "max_cl = 0.60", "max_cl = -0.6", r"regimes.clean.cruise.max_cl: must be > 0"),
        ("rj90",
         "mach = [0.60, 0.80]", "mach = [0.60, 1.20]", r"regimes.clean.cruise.mach: expected"),
        ("rj90",
         "max_cl = 0.60 }", "max_cl = 0.60, fl = 1 }", r"regimes.clean.cruise.fl: unknown key"),
        ("rj90", "cl_max = 2.55", "cl_max = 0", r"regimes.landing.cl_max: must be > 0"),
        ("rj90",
         "wing_area_ft2 = 783.0", "wing_area_ft2 = 'big'", r"wing_area_ft2: expected a finite"),
    ],
)
def test_bad_description_names_file_and_key(tmp_path: Path, name: str, old: str, new: str,
                                            message: str) -> None:
    path = _variant(tmp_path, old, new, name)
    with pytest.raises(ConfigError, match=message) as info:
        load_airframe(path)
    assert str(path) in str(info.value)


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
