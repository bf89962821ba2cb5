"""The exported C calibration, compiled with the system compiler, against the Python runtime
(:class:`aoa_vs.runtime.onboard_calibration.OnboardCalibrator`, itself equal to the batch
``calibrate_flight``: tests/runtime/test_onboard_calibration.py)."""

from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.export import export
from aoa_vs.runtime import OnboardSensor

from .cbuild import build, needs_cc, python_output, run_check

pytestmark = needs_cc

#: Numeric columns of the calibration, compared with the Python runtime's.
NUMBERS = ("alpha_vs_cal_deg", "cal_weight_error_pct", "cal_correction_scale",
           "cal_correction_deg", "cal_p_entry", "cal_p_vane", "cal_residual_rms_deg")
#: Largest difference allowed per column: double, float (and float with a double calibrator).
DOUBLE = 1e-9
FLOAT = {"alpha_vs_cal_deg": 1e-3, "cal_weight_error_pct": 1e-2, "cal_correction_scale": 1e-4,
         "cal_correction_deg": 1e-3, "cal_p_entry": 1e-3, "cal_p_vane": 1e-3,
         "cal_residual_rms_deg": 1e-3}


def _builds(folder):
    return {"double": build(folder), "float": build(folder, single=True),
            "float, double calibration": build(folder, single=True,
                                               defines=("AOA_VS_CAL_DOUBLE",))}


@pytest.fixture(scope="module")
def sensor_builds(demo, tmp_path_factory):
    folder = tmp_path_factory.mktemp("c-calibration") / "export"
    export(demo.models["calibrated"], folder)
    return _builds(folder)


@pytest.fixture(scope="module")
def monitor_builds(faults, tmp_path_factory):
    folder = tmp_path_factory.mktemp("c-calibration-monitor") / "export"
    export(faults.models["calibrated"], folder, faults.monitor)
    return _builds(folder)


def _compare(py, c, kind, worst):
    assert list(c.columns) == list(py.columns)
    assert (c["cal_status"] == py["cal_status"]).all(), kind
    np.testing.assert_array_equal(c["weight_flag_bool"], py["weight_flag_bool"])
    for col in NUMBERS:
        a, b = c[col].to_numpy(float), py[col].to_numpy(float)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        d = float(np.abs(a - b)[np.isfinite(b)].max(initial=0.0))
        worst[kind][col] = max(worst[kind].get(col, 0.0), d)


def _check(worst):
    print("\nC vs Python, calibration: " + "; ".join(
        f"{k}: " + ", ".join(f"{c} {v:.2g}" for c, v in w.items()) for k, w in worst.items()))
    for kind, w in worst.items():
        for col, d in w.items():
            assert d <= (DOUBLE if kind == "double" else FLOAT[col]), (kind, col, d)


def test_c_calibration_matches_python_on_validation_flights(demo, sensor_builds):
    onboard = OnboardSensor.from_files(demo.models["calibrated"])
    worst = {k: {} for k in sensor_builds}
    for f in demo.flights("validation"):
        py = python_output(onboard, f.data)
        assert py["cal_status"].iloc[-1] == "calibrated"
        assert np.isfinite(py["alpha_vs_cal_deg"]).sum() > 0.4 * len(f)
        for kind, exe in sensor_builds.items():
            err: list[str] = []
            _compare(py, run_check(exe, f.data, err), kind, worst)
            assert "aoa_vs_check: calibration calibrated at t=29.98 s (window)" in err[0]
    _check(worst)


def test_c_calibration_freezes_on_the_alarm_at_the_pythons_sample(faults, monitor_builds):
    onboard = OnboardSensor.from_files(faults.models["calibrated"], faults.monitor)
    worst = {k: {} for k in monitor_builds}
    frozen = 0
    for f in faults.flights("validation"):  # a fault each, inside the 30 s window
        py = python_output(onboard, f.data)
        assert onboard.calibration.frozen.frozen_by == "monitor alarm"
        first = int(np.argmax(py["alarm_bool"].to_numpy()))
        assert (py["cal_status"].iloc[:first] == "calibrating").all()
        assert (py["cal_status"].iloc[first:] != "calibrating").all()
        for kind, exe in monitor_builds.items():
            err: list[str] = []
            c = run_check(exe, f.data, err)
            np.testing.assert_array_equal(c["alarm_bool"], py["alarm_bool"])
            assert (c["fault_class"] == py["fault_class"]).all()
            _compare(py, c, kind, worst)
            assert "(monitor alarm)" in err[0]
        frozen += 1
    assert frozen == 6
    _check(worst)


def test_stuck_vane_is_refused_in_c_as_in_python(demo, sensor_builds):
    onboard = OnboardSensor.from_files(demo.models["calibrated"])
    data = demo.flights("validation")[2].data.copy()
    data["alpha_vane_deg"] = float(data["alpha_vane_deg"].iloc[20])
    py = python_output(onboard, data)
    assert py["cal_status"].iloc[-1] == "refused"
    reason = onboard.calibration.frozen.reason
    for kind, exe in sensor_builds.items():
        err: list[str] = []
        c = run_check(exe, data, err)
        assert (c["cal_status"] == py["cal_status"]).all(), kind
        np.testing.assert_array_equal(c["alpha_vs_cal_deg"].isna(), py["alpha_vs_cal_deg"].isna())
        assert ": refused, " in err[0]
        name = err[0].split(": refused, ")[1].split(";")[0]
        assert {"short window": "of data", "vane still": "does not move",
                "residual": "residual RMS", "scale": "in scale",
                "vane offset": "offset by"}[name] in reason


def test_gross_weight_entry_is_flagged_in_c_at_the_pythons_sample(demo, sensor_builds):
    """An entered weight 12 % high: the z-test of the design (examples/calibration.toml)
    flags it in C at the sample and with the error the Python runtime gives."""
    onboard = OnboardSensor.from_files(demo.models["calibrated"])
    assert onboard.calibration.calibration.design.flag_z > 0
    data = demo.flights("validation")[0].data.copy()
    data["gross_weight_fms_lbs"] = data["gross_weight_fms_lbs"] * 1.12
    py = python_output(onboard, data)
    first = int(np.argmax(py["weight_flag_bool"].to_numpy()))
    assert py["weight_flag_bool"].iloc[-1] and 10.0 <= first / 50.0 <= 30.0
    worst = {k: {} for k in sensor_builds}
    for kind, exe in sensor_builds.items():
        c = run_check(exe, data, [])
        _compare(py, c, kind, worst)
    _check(worst)
