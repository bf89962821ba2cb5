import tomllib
from pathlib import Path

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.ingest.mapping import Mapping, load_mapping
from tests.ingest.synth import MAPPING_TOML, write_mapping


def base() -> dict:
    return tomllib.loads(MAPPING_TOML)


def test_load_and_resolve(tmp_path):
    m = load_mapping(write_mapping(tmp_path / "m.toml"))
    assert m.name == "synth" and len(m.sha256) == 64
    fm = m.resolve("some/dir/flight 7.csv")
    assert fm.flight_id == "flight_7"
    assert fm.columns["alpha_vane_deg"].channel == 4
    assert fm.columns["qbar_psf"].expr.channels == ("RHO", "V")
    assert fm.columns["az_g"].varies and not fm.columns["stabilizer_deg"].varies
    assert not fm.columns["altitude_ft"].varies  # extras are not expected to move


def test_overrides_merge_in_order():
    d = base()
    d["overrides"] = [
        {"match": "*.mat", "columns": {"altitude_ft": {"unit": "ft"}},
         "source": {"variable": "flight"}},
        {"match": "special*.mat", "flight_id": "sp1", "split_at_gaps": True,
         "columns": {"qbar_psf": {"channel": "Q", "unit": "hPa"}},
         "conditions": {"gross_weight_lbs": 40000.0}},
    ]
    m = Mapping.from_dict(d)
    plain = m.resolve("a.csv")
    assert plain.columns["altitude_ft"].unit == "m" and plain.overrides == ()
    mat = m.resolve("a.mat")
    assert mat.columns["altitude_ft"].unit == "ft"
    assert mat.columns["altitude_ft"].channel == "H"  # the override changed the unit only
    assert mat.source.variable == "flight"
    sp = m.resolve("special_1.mat")
    assert sp.overrides == ("*.mat", "special*.mat")
    assert sp.flight_id == "sp1" and sp.split_at_gaps
    assert sp.columns["qbar_psf"].channel == "Q" and sp.columns["qbar_psf"].expr is None
    assert sp.conditions == {"gross_weight_lbs": 40000.0}


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(colums={}), "unknown key colums"),
        (lambda d: d["columns"]["az_g"].update(units="g"), r"unknown key columns\.az_g\.units"),
        (lambda d: d["columns"]["az_g"].pop("unit"), r"columns\.az_g\.unit is missing"),
        (lambda d: d["columns"]["az_g"].update(unit="kt"), r"columns\.az_g\.unit: kt is a speed"),
        (lambda d: d["columns"]["az_g"].update(unit="parsec"), "unknown unit 'parsec'"),
        (lambda d: d["columns"]["az_g"].update(channel="AZ"), "exactly one of 'channel' or 'expr'"),
        (lambda d: d["columns"]["az_g"].update(expr="os.system(1)"), "not allowed in expression"),
        (lambda d: d["columns"].update(speed={"channel": "V", "unit": "m/s"}), "no unit suffix"),
        (lambda d: d["columns"].pop("theta_deg"), "lacks contract column.s. theta_deg"),
        (lambda d: d["columns"]["tas_kt"].update(channel=0), "1-based position"),
        (lambda d: d["columns"]["tas_kt"].update(range=[5, 1]), "low < high"),
        (lambda d: d["columns"]["tas_kt"].update(optional=True), "cannot be optional"),
        (lambda d: d["columns"]["tas_kt"].update(lowpass_hz=0), "lowpass_hz must be a positive"),
        (lambda d: d["columns"]["tas_kt"].update(lowpass_order=9), "lowpass_order must be"),
        (lambda d: d["columns"]["tas_kt"].update(zero_phase=1), "zero_phase must be true"),
        (lambda d: d["source"].update(format="xlsx"), "source.format 'xlsx'"),
        (lambda d: d.update(overrides=[{"columns": {}}]), r"overrides\[0\]\.match"),
        (lambda d: d.update(checks={"ranges": False}), r"unknown key checks\.ranges"),
        (lambda d: d.update(checks={"consistency": "no"}), "checks.consistency must be true"),
        (lambda d: d.update(overrides=[{"match": "*", "colour": 1}]), r"overrides\[0\]\.colour"),
        (lambda d: d.update(overrides=[{"match": "*.mat", "columns": {"az_g": {"unit": "s"}}}]),
         r"columns\.az_g\.unit: s is a time"),
    ],
)
def test_mistakes_name_the_key(edit, message):
    d = base()
    edit(d)
    with pytest.raises(ConfigError, match=message):
        Mapping.from_dict(d, "m.toml")


def test_bad_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[columns\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_mapping(bad)
    with pytest.raises(ConfigError, match="no such mapping file"):
        load_mapping(tmp_path / "absent.toml")


def test_constants_and_selection_resolve_with_the_overrides():
    d = base()
    d["constants"] = {"mass_kg": "ramp mass, kg", "area_m2": 30.0}
    d["select"] = {"where": "H > 2000 and V > 50", "min_duration_s": 60}
    d["overrides"] = [{"match": "ref-*", "constants": {"mass_kg": 6689}},
                      {"match": "ref-2*", "select": {"min_duration_s": 10}}]
    m = Mapping.from_dict(d)
    other = m.resolve("b23-2019")
    assert other.constants["mass_kg"].value is None
    assert other.constants["mass_kg"].description == "ramp mass, kg"
    assert other.constants["area_m2"].value == 30.0
    assert other.select.where.text == "H > 2000 and V > 50" and other.select.min_duration_s == 60
    ref = m.resolve("/data/ref-2019")
    assert ref.constants["mass_kg"].value == 6689.0
    assert ref.constants["mass_kg"].origin == "override 'ref-*'"
    assert ref.select.min_duration_s == 10
    cli = ref.with_constants({"mass_kg": 6700.0}, "--set")
    assert cli.constants["mass_kg"].value == 6700.0 and cli.constants["mass_kg"].origin == "--set"
    assert m.constant_names(declared_only=True) == {"mass_kg", "area_m2"}
    assert {"mass_kg", "area_m2", "RHO", "H"} <= m.constant_names()


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(constants={"m kg": 1.0}), "constants.m kg: a constant's name must"),
        (lambda d: d.update(constants={"g0": 9.81}), "constants.g0: 'g0' is a built-in"),
        (lambda d: d.update(constants={"m": True}), "constants.m must be a finite number or a "
                                                    "description string"),
        (lambda d: d.update(constants={"m": float("inf")}), "constants.m must be a finite"),
        (lambda d: d.update(overrides=[{"match": "x*", "constants": {"m": "heavy"}}]),
         r"overrides\[0\].constants.m must be a finite number, got 'heavy'"),
        (lambda d: d.update(select={"where": "H + 1"}), "select.where: 'H \\+ 1' is not a "
                                                        "condition"),
        (lambda d: d.update(select={"where": "H > 1", "min_duration_s": -1}),
         "select.min_duration_s must be a number of seconds >= 0"),
        (lambda d: d.update(select={"when": "H > 1"}), "unknown key select.when"),
        (lambda d: d["source"].update(sample_rate_hz=0), "source.sample_rate_hz must be a "
                                                         "positive number"),
        (lambda d: d["source"].update(ignore="*.md"), "source.ignore must be a list"),
    ],
)
def test_constant_and_selection_mistakes_name_the_key(edit, message):
    d = base()
    edit(d)
    with pytest.raises(ConfigError, match=message):
        Mapping.from_dict(d)


def test_attas_gap_override_takes_every_record_of_that_layout():
    """A repeat record (fAttasAilRud2.mat) of the aileron-then-rudder layout, gap included, is
    split like the first, not refused."""
    m = load_mapping(Path(__file__).resolve().parents[2] / "mappings" / "attas.toml")
    assert m.resolve("fAttasAilRud2.mat").split_at_gaps
    assert m.resolve("fAttasAilRud1.mat").split_at_gaps
    assert not m.resolve("fAttasElv1.mat").split_at_gaps


def test_citation_mapping_declares_the_ramp_mass_per_flight():
    m = load_mapping(Path(__file__).resolve().parents[2] / "mappings" / "citation.toml")
    assert m.constant_names(declared_only=True) == {"ramp_mass_kg"}
    assert m.resolve("reference-2019").constants["ramp_mass_kg"].value == 6689.0
    assert m.resolve("b23-2019").constants["ramp_mass_kg"].value == 6704.2
    assert m.resolve("another-flight").constants["ramp_mass_kg"].value is None
    fm = m.resolve("b23-2019")
    assert fm.source.sample_rate_hz == 10.0 and fm.select.min_duration_s == 60.0
    assert fm.columns["stabilizer_deg"].channel == "elevator_dte"
