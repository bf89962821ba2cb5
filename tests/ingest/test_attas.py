"""Import of every provided ATTAS flight-test file (skipped where the data are absent)."""

import tomllib
from pathlib import Path

import numpy as np
import pytest

from aoa_vs import dataset
from aoa_vs.errors import DataError
from aoa_vs.ingest.importer import build_flights, import_logs
from aoa_vs.ingest.mapping import Mapping, load_mapping
from tests.ingest.flight_test_data import ATTAS, needs

REPO = Path(__file__).resolve().parents[2]
MAPPING = REPO / "mappings" / "attas.toml"
FILES = ["fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat", "fAttasAilRud1.mat",
         "fAttas_qst01.asc", "fAttas_qst01_withHeader.asc"]

pytestmark = needs(ATTAS, "ATTAS")

# file -> (AoA range deg, TAS range m/s, altitude range ft), from the data's README.
EXPECTED = {
    "fAttasElv1": ((-0.73, 5.23), (127.0, 130.0), (15900, 16100)),
    "fAttasAil1": ((1.20, 2.66), (129.0, 134.5), (15800, 16000)),
    "fAttasRud1": ((1.62, 2.56), (128.5, 132.0), (15550, 15900)),
    "fAttas_qst01": ((4.81, 15.68), (65.0, 99.7), (16400, 18100)),
}


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("attas")
    res = import_logs([ATTAS / f for f in FILES], MAPPING, out, "clean", "estimation")
    return {r.flight_id: dataset.read_flight(r.path) for r in res}


def test_every_file_imports_at_25_hz(imported):
    assert sorted(imported) == sorted(["fAttasElv1", "fAttasAil1", "fAttasRud1",
                                       "fAttasAilRud1_part1", "fAttasAilRud1_part2",
                                       "fAttas_qst01", "fAttas_qst01_withHeader"])
    for f in imported.values():
        assert f.meta.sample_rate_hz == 25.0
        np.testing.assert_allclose(np.diff(f.data["time_s"]), 0.04, atol=1e-9)
        assert f.meta.aircraft == "DLR ATTAS (VFW-614)"
        assert "measured AoA" in f.meta.extra["columns"]["alpha_true_deg"]["note"]


@pytest.mark.parametrize("fid", sorted(EXPECTED))
def test_units_and_ranges(imported, fid):
    (a_lo, a_hi), (v_lo, v_hi), (h_lo, h_hi) = EXPECTED[fid]
    d = imported[fid].data
    assert a_lo - 0.02 < d["alpha_vane_deg"].min() < a_lo + 0.05
    assert a_hi - 0.05 < d["alpha_vane_deg"].max() < a_hi + 0.02
    v = d["tas_kt"] * 1852.0 / 3600.0
    assert v_lo <= v.min() and v.max() <= v_hi
    assert h_lo <= d["altitude_ft"].min() and d["altitude_ft"].max() <= h_hi
    # sign convention: normal load factor near +1, longitudinal specific force forward
    assert 0.9 < d["az_g"].median() < 1.05
    assert 0.0 < d["ax_g"].median() < 0.1
    # qbar = 0.5 rho V^2 in psf (1 psf = 47.88 Pa)
    assert 30.0 < d["qbar_psf"].min() and d["qbar_psf"].max() < 140.0
    assert (d["cas_kt"] < d["tas_kt"]).all()  # at ~16,000 ft CAS is well below TAS
    np.testing.assert_allclose(d["flap_deg"], 1.0, atol=0.3)  # clean configuration


def test_altitude_agrees_with_static_pressure_in_both_file_types(imported):
    """The per-file unit overrides (ft/hPa in .mat, m/Pa in .asc) give one consistent picture:
    the ISA pressure altitude from PSTAT matches HQNH within a QNH correction."""
    for fid in EXPECTED:
        d = imported[fid].data
        p_pa = d["pstat_psf"].to_numpy() * 47.880258980
        h_isa_ft = (1.0 - (p_pa / 101325.0) ** 0.190263) * 288.15 / 0.0065 / 0.3048
        assert abs(np.median(h_isa_ft - d["altitude_ft"])) < 1000.0, fid


def test_header_file_equals_the_plain_file(imported):
    a, b = imported["fAttas_qst01"].data, imported["fAttas_qst01_withHeader"].data
    assert list(a.columns) == list(b.columns)
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), rtol=1e-6, atol=1e-5)


def test_the_header_units_the_mapping_overrides_are_recorded(imported):
    extra = imported["fAttas_qst01_withHeader"].meta.extra
    assert extra["header_units"]["THE"] == "DEG"
    assert extra["header_unit_overridden"]["theta_deg"] == {"channel": "THE", "header": "DEG",
                                                            "mapping": "rad"}
    assert "alpha_vane_deg" not in extra["header_unit_overridden"]  # ALCG really is in deg


def test_ailrud_is_ail_then_rud(imported):
    for part, single in [("fAttasAilRud1_part1", "fAttasAil1"),
                         ("fAttasAilRud1_part2", "fAttasRud1")]:
        np.testing.assert_array_equal(imported[part].data.to_numpy(),
                                      imported[single].data.to_numpy())


def test_the_header_unit_line_is_wrong_and_that_is_caught():
    """Its unit line says DEG, but pitch is in rad: without the override, import refuses."""
    raw = tomllib.loads(MAPPING.read_text())
    raw["overrides"] = [o for o in raw["overrides"] if "withHeader" not in o["match"]]
    with pytest.raises(DataError, match="flight-path angle .* an angle in rad declared as deg"):
        build_flights(ATTAS / "fAttas_qst01_withHeader.asc", Mapping.from_dict(raw), "clean",
                      "estimation")


def test_mat_units_applied_to_asc_are_caught():
    """Without the .asc override, altitude in m is read as ft and CAS in m/s as kt."""
    raw = tomllib.loads(MAPPING.read_text())
    raw["overrides"] = [o for o in raw["overrides"] if o["match"] != "*.asc"]
    with pytest.raises(DataError, match="pstat_psf.*outside the plausible|CAS/TAS"):
        build_flights(ATTAS / "fAttas_qst01.asc", Mapping.from_dict(raw), "clean", "estimation")


def test_mapping_loads():
    m = load_mapping(MAPPING)
    assert m.resolve("fAttasAilRud1.mat").split_at_gaps
    assert m.resolve("x.asc").columns["altitude_ft"].unit == "m"
    assert m.resolve("x.mat").columns["altitude_ft"].unit == "ft"


def test_a_repeat_record_of_the_ailrud_layout_is_split_not_refused(tmp_path):
    """The gap override matches fAttasAilRud*.mat: a second record of that layout (here the
    first one under another name, in a temporary folder) is split at its gap like the first."""
    repeat = tmp_path / "fAttasAilRud2.mat"
    repeat.symlink_to(ATTAS / "fAttasAilRud1.mat")
    parts = build_flights(repeat, load_mapping(MAPPING), "clean", "estimation")
    assert [f.flight_id for f in parts] == ["fAttasAilRud2_part1", "fAttasAilRud2_part2"]
    assert parts[0].meta.extra["mapping"]["overrides"] == ["fAttasAilRud*.mat"]
