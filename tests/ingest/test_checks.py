import numpy as np
import pytest

from aoa_vs.errors import DataError
from aoa_vs.ingest import checks
from aoa_vs.ingest.units import convert
from tests.ingest.synth import synth_log


def contract(log=None):
    """The synthetic log's columns in contract units (what the importer checks)."""
    log = log or synth_log()
    return {
        "time_s": log["T"],
        "alpha_true_deg": log["ALPHA"],
        "az_g": -log["AZ"] / 9.80665,
        "ax_g": log["AX"] / 9.80665,
        "qbar_psf": convert(0.5 * log["RHO"] * log["V"] ** 2, "Pa", "psf"),
        "tas_kt": convert(log["V"], "m/s", "kt"),
        "theta_deg": log["THETA"],
        "altitude_ft": convert(log["H"], "m", "ft"),
    }


def test_consistent_log_passes_every_check():
    c = contract()
    checks.check_finite(c, c["time_s"], "f")
    checks.check_time(c["time_s"], "f")
    checks.check_varies(c, set(c), "f")
    checks.check_magnitudes(c, "f")
    checks.check_consistency(c, "f")
    assert abs(checks.flight_path_mismatch_deg(c)) < 0.05


def test_nan_is_named_with_its_time():
    c = contract()
    c["tas_kt"][[100, 120]] = np.nan
    with pytest.raises(DataError, match=r"f: column 'tas_kt' \(from V\) has 2 NaN/inf value\(s\), "
                                        r"first at time 4 s"):
        checks.check_finite(c, c["time_s"], "f", describe=lambda col: "from V")


def test_time_must_increase():
    t = np.array([0.0, 0.1, 0.2, 0.2, 0.3])
    with pytest.raises(DataError, match="not increasing at sample 4"):
        checks.check_time(t, "f")


def test_constant_signal_is_a_dead_channel():
    c = contract()
    c["az_g"] = np.ones_like(c["az_g"])
    with pytest.raises(DataError, match="'az_g' is constant at 1"):
        checks.check_varies(c, {"az_g", "tas_kt"}, "f")
    checks.check_varies(c, {"tas_kt"}, "f")  # not expected to move: fine


def test_az_in_mps2_declared_as_g_is_caught():
    c = contract()
    c["az_g"] = c["az_g"] * 9.80665
    with pytest.raises(DataError, match=r"'az_g' has median 10.1.* g.*m/s\^2 declared as g"):
        checks.check_magnitudes(c, "f")


def test_az_with_body_axis_sign_is_caught():
    c = contract()
    c["az_g"] = -c["az_g"]
    with pytest.raises(DataError, match="normal load factor, .1 in level flight: flip the sign"):
        checks.check_magnitudes(c, "f")


def test_qbar_in_pa_declared_as_psf_is_out_of_range():
    c = contract()
    c["qbar_psf"] = convert(c["qbar_psf"], "psf", "Pa")
    with pytest.raises(DataError, match=r"'qbar_psf' has median 4647 lbf/ft\^2, not plausible"):
        checks.check_magnitudes(c, "f")


def test_static_pressure_in_hpa_declared_as_pa_is_out_of_range():
    c = {"pstat_psf": convert(np.full(10, 549.0), "Pa", "psf")}  # 549 hPa read as Pa
    with pytest.raises(DataError, match="'pstat_psf' reaches 11.4"):
        checks.check_magnitudes(c, "f")


def test_tas_in_mps_declared_as_kt_is_caught_by_the_density():
    c = contract()
    c["tas_kt"] = convert(c["tas_kt"], "kt", "m/s")  # the m/s numbers labelled kt
    checks.check_magnitudes(c, "f")  # 100 "kt" is a plausible speed ...
    with pytest.raises(DataError, match="imply an air density of 3.4"):
        checks.check_consistency(c, "f")  # ... but not with that qbar


def test_cas_above_tas_is_caught():
    c = contract()
    c["cas_kt"] = c["tas_kt"] * 1.5
    with pytest.raises(DataError, match="median CAS/TAS is 1.5"):
        checks.check_consistency(c, "f")


def test_pitch_in_rad_declared_as_deg_is_caught_by_the_flight_path():
    c = contract()
    c["theta_deg"] = np.radians(c["theta_deg"])
    with pytest.raises(DataError, match="flight-path angle .* differs .* by -2.9|an angle in rad"):
        checks.check_consistency(c, "f")


def test_range_override():
    c = {"elevator_deg": np.array([-50.0, 10.0])}
    with pytest.raises(DataError, match="outside the plausible -45..45 deg"):
        checks.check_magnitudes(c, "f")
    checks.check_magnitudes(c, "f", overrides={"elevator_deg": (-60.0, 60.0)})


def test_sampling_step_gaps_and_jitter():
    t = np.concatenate([np.arange(10) * 0.04, 2.0 + np.arange(10) * 0.04])
    step = checks.sample_step(t)
    assert step == 0.04
    np.testing.assert_array_equal(checks.find_gaps(t, step), [9])
    jittered = np.arange(20) * 0.04 + np.tile([0.0, 1e-4], 10)
    assert checks.check_uniform(jittered, 0.04, "f") == pytest.approx(1e-4)
    irregular = np.cumsum(np.tile([0.04, 0.05], 10))
    with pytest.raises(DataError, match="irregular time step .* resample_hz"):
        checks.check_uniform(irregular, checks.sample_step(irregular), "f")
