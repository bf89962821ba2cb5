import tomllib
from pathlib import Path

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError
from aoa_vs.ingest.mapping import (
    ColumnSpec,
    Constant,
    FileMapping,
    Mapping,
    SourceOptions,
    load_mapping,
)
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
        (lambda d: d.update(colums={}), r"unknown key 'colums' in the top level \(known: "),
        (lambda d: d.pop("columns"), r"missing table \[columns\]$"),
        (lambda d: d["columns"]["az_g"].update(units="g"),
         r"unknown key 'columns.az_g.units' in \[columns.az_g\] \(known: channel, expr, "),
        (lambda d: d["columns"]["az_g"].pop("unit"), r"missing key 'columns.az_g.unit'$"),
        (lambda d: d["columns"]["az_g"].update(unit="kt"),
         r"key 'columns.az_g.unit': kt is a speed, az_g needs an acceleration$"),
        (lambda d: d["columns"]["az_g"].update(unit="parsec"),
         r"key 'columns.az_g.unit': unknown unit 'parsec' \(known: "),
        (lambda d: d["columns"]["az_g"].update(channel="AZ"),
         r"key 'columns.az_g.channel': needs exactly one of 'channel' or 'expr'$"),
        (lambda d: d["columns"]["az_g"].update(expr="os.system(1)"),
         r"key 'columns.az_g.expr': .*not allowed in expression"),
        (lambda d: d["columns"].update(speed={"channel": "V", "unit": "m/s"}),
         r"key 'columns.speed': .*no unit suffix"),
        (lambda d: d["columns"].update(tas_kt=3), r"key 'columns.tas_kt': expected a table"),
        (lambda d: d["columns"].pop("theta_deg"),
         r"key 'columns': lacks contract column\(s\) theta_deg$"),
        (lambda d: d["columns"]["tas_kt"].update(channel=0),
         r"key 'columns.tas_kt.channel': expected a channel name or a 1-based position, got 0$"),
        (lambda d: d["columns"]["tas_kt"].update(range=[5, 1]),
         r"key 'columns.tas_kt.range': min 5 is larger than max 1$"),
        (lambda d: d["columns"]["tas_kt"].update(range=[5, 5]),
         r"key 'columns.tas_kt.range': expected \[low, high\] with low < high$"),
        (lambda d: d["columns"]["tas_kt"].update(optional=True),
         r"key 'columns.tas_kt.optional': tas_kt is a required contract column"),
        (lambda d: d["columns"]["tas_kt"].update(lowpass_hz=0),
         r"key 'columns.tas_kt.lowpass_hz': 0 is out of range \(must be > 0\)$"),
        (lambda d: d["columns"]["tas_kt"].update(lowpass_order=9),
         r"key 'columns.tas_kt.lowpass_order': 9 is out of range \(must be <= 8\)$"),
        (lambda d: d["columns"]["tas_kt"].update(zero_phase=1),
         r"key 'columns.tas_kt.zero_phase': expected true or false, got 1$"),
        (lambda d: d["source"].update(format="xlsx"),
         r"key 'source.format': 'xlsx' is not one of auto, csv"),
        (lambda d: d["source"].update(channel_names=["T", "T"]),
         r"key 'source.channel_names': 'T' is listed twice$"),
        (lambda d: d.update(overrides=[{"columns": {}}]), r"missing key 'overrides\[0\].match'$"),
        (lambda d: d.update(overrides=[{"match": "data/*.mat"}]),
         r"key 'overrides\[0\].match': 'data/\*.mat' is matched against file names"),
        (lambda d: d.update(overrides={"match": "*"}),
         r"key 'overrides': expected an array of tables"),
        (lambda d: d.update(checks={"ranges": False}),
         r"unknown key 'checks.ranges' in \[checks\] \(known: consistency\)$"),
        (lambda d: d.update(checks={"consistency": "no"}),
         r"key 'checks.consistency': expected true or false, got 'no'$"),
        (lambda d: d.update(split_at_gaps="yes"), r"key 'split_at_gaps': expected true or"),
        (lambda d: d.update(overrides=[{"match": "*", "colour": 1}]),
         r"unknown key 'overrides\[0\].colour' in \[overrides\[0\]\]"),
        (lambda d: d.update(overrides=[{"match": "*", "checks": {}}]),
         r"unknown key 'overrides\[0\].checks'"),  # the checks are the mapping's, not a log's
        (lambda d: d.update(overrides=[{"match": "*.mat", "columns": {"az_g": {"unit": "s"}}}]),
         r"key 'overrides\[0\].columns.az_g.unit': s is a time, az_g needs an acceleration$"),
        (lambda d: d.update(overrides=[{"match": "*.mat", "columns": {"az_g": {"channel": 0}}}]),
         r"key 'overrides\[0\].columns.az_g.channel': expected a channel name or"),
    ],
)
def test_mistakes_name_the_key(edit, message):
    """One wording, and the key is the one that gave the value (an override's own)."""
    d = base()
    edit(d)
    with pytest.raises(ConfigError, match=r"^m.toml: " + message):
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
        (lambda d: d.update(constants={"m kg": 1.0}),
         r"key 'constants.m kg': a constant's name must be an identifier$"),
        (lambda d: d.update(constants={"g0": 9.81}), r"key 'constants.g0': 'g0' is a built-in"),
        (lambda d: d.update(constants={"m": True}),
         r"key 'constants.m': expected a finite number or a description string, got True$"),
        (lambda d: d.update(constants={"m": float("inf")}),
         r"key 'constants.m': expected a finite number, got inf$"),
        (lambda d: d.update(overrides=[{"match": "x*", "constants": {"m": "heavy"}}]),
         r"key 'overrides\[0\].constants.m': expected a finite number, got 'heavy'$"),
        (lambda d: d.update(select={"where": "H + 1"}),
         r"key 'select.where': 'H \+ 1' is not a condition"),
        (lambda d: d.update(select={"where": "H > 1", "min_duration_s": -1}),
         r"key 'select.min_duration_s': -1 is out of range \(must be >= 0\)$"),
        (lambda d: d.update(select={"min_duration_s": 1}), r"missing key 'select.where'$"),
        (lambda d: d.update(overrides=[{"match": "x*", "select": {"min_duration_s": -2}}],
                            select={"where": "H > 1"}),
         r"key 'overrides\[0\].select.min_duration_s': -2 is out of range"),
        (lambda d: d.update(select={"when": "H > 1"}),
         r"unknown key 'select.when' in \[select\] \(known: min_duration_s, where\)$"),
        (lambda d: d["source"].update(sample_rate_hz=0),
         r"key 'source.sample_rate_hz': 0 is out of range \(must be > 0\)$"),
        (lambda d: d["source"].update(ignore="*.md"),
         r"key 'source.ignore': expected a list of file-name globs"),
        (lambda d: d["source"].update(ignore=["notes/*.md"]),
         r"key 'source.ignore': expected a list of file-name globs .*cannot contain a folder"),
    ],
)
def test_constant_and_selection_mistakes_name_the_key(edit, message):
    d = base()
    edit(d)
    with pytest.raises(ConfigError, match=r"^<mapping>: " + message):
        Mapping.from_dict(d)


@pytest.mark.parametrize("build, message", [
    (lambda: ColumnSpec("tas_kt", "m/s", channel="V", range=(3.0, 1.0)),
     r"^ColumnSpec: key 'range': min 3 is larger than max 1$"),
    (lambda: ColumnSpec("tas_kt", "s", channel="V"),
     r"^ColumnSpec: key 'unit': s is a time, tas_kt needs a speed$"),
    (lambda: ColumnSpec("tas_kt", "m/s"), r"^ColumnSpec: key 'channel': needs exactly one"),
    (lambda: ColumnSpec("tas_kt", "m/s", channel="V", lowpass_hz=-1.0),
     r"^ColumnSpec: key 'lowpass_hz': -1 is out of range"),
    (lambda: SourceOptions(sample_rate_hz=-10.0), r"^SourceOptions: key 'sample_rate_hz': -10"),
    (lambda: SourceOptions(format="xlsx"), r"^SourceOptions: key 'format': 'xlsx' is not one"),
    (lambda: Constant("1x", 2.0, "mapping"), r"^Constant: key 'name': a constant's name must"),
    (lambda: FileMapping(SourceOptions(), {}, "f"),
     r"^FileMapping: key 'columns': lacks contract column\(s\) time_s, "),
])
def test_mapping_dataclasses_validate_on_construction(build, message):
    with pytest.raises(FieldError, match=message):
        build()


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
