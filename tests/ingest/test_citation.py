"""Import of both Cessna Citation II flights (skipped where the data are absent).

Known answers from the data's README: samples and seconds above 3000 ft, the ramp masses, and
the plain lift equation over each flight (a = -1.08 / -1.28 deg, b = 12.8 / 13.2 deg per unit
CL, residual RMS 0.127 / 0.146 deg); the sign conventions checked in mappings/citation.toml.
"""

import numpy as np
import pytest

from aoa_vs import dataset
from aoa_vs.errors import DataError
from aoa_vs.ingest.importer import import_logs
from aoa_vs.ingest.units import FT_M, KT_MPS, LBF_N
from tests.ingest.flight_test_data import CITATION, REPO, needs

MAPPING = REPO / "mappings" / "citation.toml"
FLIGHTS = ("reference-2019", "b23-2019")
WING_AREA_M2 = 30.0

pytestmark = needs(CITATION, "Citation")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    out = tmp_path_factory.mktemp("citation")
    res = import_logs([CITATION / f for f in FLIGHTS], MAPPING, out, "clean", "estimation")
    return {r.flight_id: (r, dataset.read_flight(r.path)) for r in res}


def test_both_flights_import_their_part_above_3000_ft(imported):
    (ref, fr), (b23, fb) = imported["reference-2019"], imported["b23-2019"]
    assert (ref.n_samples, b23.n_samples) == (40611, 37783)  # README: 4,061 s and 3,778 s
    assert ref.selection["kept_s"] == pytest.approx(4061.1)
    assert ref.selection["source_duration_s"] == pytest.approx(4832.1)  # 48,321 samples
    assert b23.selection["source_duration_s"] == pytest.approx(4695.1)  # 46,951 samples
    assert ref.selection["parts_kept"] == b23.selection["parts_kept"] == 1
    for f in (fr, fb):
        assert f.meta.sample_rate_hz == 10.0
        assert f.data["altitude_ft"].min() > 3000 and f.data["cas_kt"].min() > 80
    # the reference flight's time comes from time.csv (9.0 s at its first sample), b23's from
    # the mapping's 10 Hz (0 s at its first sample, 5,427 samples before the selection)
    assert fr.data["time_s"].iloc[0] == pytest.approx(673.5)
    assert "time_from" not in fr.meta.extra
    assert fb.data["time_s"].iloc[0] == pytest.approx(542.7)
    assert "no time channel" in fb.meta.extra["time_from"]
    assert fr.meta.extra["constants"]["ramp_mass_kg"] == {"value": 6689.0,
                                                          "from": "override 'reference-2019*'"}
    assert fb.meta.extra["constants"]["ramp_mass_kg"]["value"] == 6704.2
    assert fr.meta.extra["channels_matched_by_case"] == {"Gps_long": "GPS_long",
                                                         "Gps_utcSec": "GPS_utcSec"}
    assert "channels_matched_by_case" not in fb.meta.extra
    # the AoA ranges the README gives for the airborne part
    lo, hi = b23.alpha_range_deg
    assert lo == pytest.approx(-1.78, abs=0.01) and hi == pytest.approx(14.67, abs=0.01)


def lift_equation(f):
    """(a, b, RMS) of alpha = a + b CL, CL = n W / (qbar S) in SI units."""
    d = f.data
    cl = d["az_g"] * d["gross_weight_lbs"] * LBF_N / (d["qbar_psf"] * LBF_N / FT_M**2
                                                      * WING_AREA_M2)
    x = np.column_stack([np.ones(len(d)), cl])
    coef, *_ = np.linalg.lstsq(x, d["alpha_vane_deg"].to_numpy(), rcond=None)
    r = d["alpha_vane_deg"].to_numpy() - x @ coef
    return coef[0], coef[1], float(np.sqrt(np.mean(r**2)))


@pytest.mark.parametrize(("fid", "a", "b", "rms"), [("reference-2019", -1.08, 12.8, 0.127),
                                                    ("b23-2019", -1.28, 13.2, 0.146)])
def test_the_lift_equation_reads_the_vane_as_the_readme_says(imported, fid, a, b, rms):
    got = lift_equation(imported[fid][1])
    assert got[0] == pytest.approx(a, abs=0.01)
    assert got[1] == pytest.approx(b, abs=0.05)
    assert got[2] == pytest.approx(rms, abs=0.001)


@pytest.mark.parametrize("fid", FLIGHTS)
def test_sign_conventions(imported, fid):
    d = imported[fid][1].data
    # ax_g keeps gravity: sin(theta) + dV/dt / g (measured 0.015 / 0.020 g RMS), against
    # 0.05 g for dV/dt / g alone (gravity removed)
    vdot = np.gradient(d["tas_kt"].to_numpy() * KT_MPS, d["time_s"].to_numpy()) / 9.80665
    smooth = np.convolve(vdot, np.ones(25) / 25, mode="same")
    kept = d["ax_g"] - (np.sin(np.radians(d["theta_deg"])) + smooth)
    removed = d["ax_g"] - smooth
    assert abs(kept.mean()) < 0.015 and kept.std() < 0.025 and removed.std() > 2 * kept.std()
    # az_g is the load factor: 1/cos(bank) in level turns beyond 25 deg of bank
    turn = (d["phi_deg"].abs() > 25) & (d["hdot_fps"].abs() < 5)
    ratio = d["az_g"][turn] * np.cos(np.radians(d["phi_deg"][turn]))
    assert turn.sum() > 1000 and np.median(ratio) == pytest.approx(1.0, abs=0.03)
    # qbar from the pressure altitude, SAT and TAS agrees with 0.7 p Mach^2
    q_mach = 0.7 * d["pstat_psf"] * d["mach_mach"] ** 2
    assert np.median(q_mach / d["qbar_psf"]) == pytest.approx(1.0, abs=0.002)
    assert d["gross_weight_lbs"].is_monotonic_decreasing  # fuel burns


def test_a_flight_of_unknown_mass_needs_set(tmp_path):
    other = tmp_path / "another-flight"
    other.symlink_to(CITATION / "b23-2019", target_is_directory=True)
    with pytest.raises(DataError, match="another-flight: constant 'ramp_mass_kg' .* has no value"
                                        " for this log; give it with --set ramp_mass_kg=VALUE"):
        import_logs([other], MAPPING, tmp_path / "d", "clean", "validation")
    (res,) = import_logs([other], MAPPING, tmp_path / "d", "clean", "validation",
                         constants={"ramp_mass_kg": 6700.0})
    f = dataset.read_flight(res.path)
    assert f.meta.extra["constants"]["ramp_mass_kg"] == {"value": 6700.0, "from": "--set"}
    assert res.n_samples == 37783


def test_an_extensionless_duplicate_of_a_channel_is_read_once(tmp_path):
    """As published, b23-2019 holds elevator_dte.txt and a copy named elevator_dte."""
    folder = tmp_path / "b23-2019"
    folder.mkdir()
    for p in (CITATION / "b23-2019").iterdir():
        (folder / p.name).symlink_to(p)
    (folder / "elevator_dte").symlink_to(CITATION / "b23-2019" / "elevator_dte.txt")
    (res,) = import_logs([folder], MAPPING, tmp_path / "d", "clean", "estimation")
    meta = dataset.read_meta(res.path)
    assert meta.extra["source_notes"] == ["elevator_dte.txt repeats elevator_dte (identical "
                                          "values, read once)"]
    assert res.n_samples == 37783
