"""The calibration on board: the scalar calibrator against the accuracy stage's numpy one, and
the on-board chain against the batch ``calibrate_flight`` on real JSBSim flights."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from aoa_vs.calibration import (
    CALIBRATED,
    REFUSED,
    AirframeRecord,
    Calibrator,
    calibrate_flight,
    calibration_of,
    estimate_and_sensitivity,
)
from aoa_vs.errors import ModelError
from aoa_vs.ident import load_model
from aoa_vs.monitor.detector import VaneMonitor
from aoa_vs.runtime import OnboardSensor, load_monitor_spec, load_spec
from aoa_vs.runtime.onboard_calibration import OnboardCalibrator
from aoa_vs.runtime.pipeline import CALIBRATION_COLUMNS, model_calibration

from ..test_calibration import calibration, synthetic

TRACK = ("kappa", "correction_scale", "correction_deg", "p_entry", "p_vane",
         "residual_rms_deg")


#: An airframe record (a few flights' evidence) for the "airframe" case.
RECORD = AirframeRecord(flights=3, mean=(0.004, 0.12), cov=((2.5e-5, -1.0e-5), (-1.0e-5, 0.004)))


@pytest.mark.parametrize("case", ["plain", "gaps", "alarm", "stop", "short", "entry",
                                  "stuck", "offset", "z-entry", "z-ordinary", "airframe"])
def test_scalar_calibrator_gives_the_numpy_calibrators_states(case):
    """Every field of every sample's state, the decisions and the refusal texts included."""
    cal = calibration(stop_weight_std=0.008) if case == "stop" else \
        calibration(flag_z=4.0, flag_error=0.03) if case.startswith("z-") else \
        calibration(airframe_offset_std_deg=0.3, airframe_slope_std=0.01, flag_z=4.0) \
        if case == "airframe" else calibration()
    rec = RECORD if case == "airframe" else None
    f = synthetic(n=800 if case == "short" else 1800,
                  eps=0.09 if case in ("entry", "z-entry", "airframe") else 0.01,
                  b=0.1, beta=3.0 if case == "offset" else 0.0, seed=8, noise=0.03)
    alarm = np.zeros(len(f["y"]), bool)
    if case == "gaps":
        f["y"][:15] = np.nan  # the model's warm-up
        f["vane"][400:410] = np.nan
        f["tas"][700] = 0.0
        f["s"][900] = np.inf
    if case == "alarm":
        alarm[1000:] = True
    if case == "stuck":
        f["vane"][:] = f["vane"][0]
    ref, mine = Calibrator(cal, rec), OnboardCalibrator(cal, rec)
    for *x, a in zip(f["y"], f["s"], f["vane"], f["q"], f["tas"], alarm, strict=True):
        want = dataclasses.asdict(ref.update(*x, bool(a)))
        mine.update(*x, bool(a))
        got = dataclasses.asdict(mine.state())
        for key, value in want.items():  # Cholesky vs LU: rounding (stuck vane: 1e-12)
            if isinstance(value, float):
                assert got[key] == pytest.approx(value, rel=1e-10, abs=1e-11, nan_ok=True), key
            else:
                assert got[key] == value, key
    assert (mine.frozen is None) == (ref.frozen is None) == (case == "short")
    expected = {"plain": CALIBRATED, "gaps": CALIBRATED, "alarm": CALIBRATED,
                "stop": CALIBRATED, "short": "calibrating", "entry": CALIBRATED,
                "stuck": REFUSED, "offset": REFUSED}
    expected |= {"z-entry": CALIBRATED, "z-ordinary": CALIBRATED, "airframe": CALIBRATED}
    assert mine.status == expected[case]
    if case in ("entry", "z-entry", "airframe"):
        assert mine.weight_flag and mine.weight_flag_error == pytest.approx(0.09, abs=0.02)
    if case == "z-ordinary":
        assert not mine.weight_flag
    batch = calibrate_flight(cal, f["y"], f["s"], f["vane"], f["q"], f["tas"], alarm, rec)
    np.testing.assert_allclose(mine.window_sums, ref.window_sums, rtol=1e-12)
    if case != "short":
        np.testing.assert_allclose(mine.window_sums, batch.window_sums, rtol=1e-9)
    mine.reset()
    assert mine.frozen is None and mine.samples == 0 and mine.correct(1.0, 2.0) == 1.0


def _batch(model, cal, flight, monitor=None, vane=None):
    """The batch reference: model.simulate, the monitor on it (its alarms freeze the
    calibration), calibrate_flight, and the monitor again on the chain's estimate."""
    d = flight.data
    y, s = estimate_and_sensitivity(model, flight, cal.design.weight_column)
    vane = d[cal.design.vane_column].to_numpy() if vane is None else vane

    def monitored(est):
        states = [None] * len(est)
        if monitor is None:
            return states
        m = VaneMonitor(monitor.noise, monitor.config)
        for k in np.flatnonzero(np.isfinite(est) & np.isfinite(vane)):
            states[k] = m.update(vane[k], est[k])
        last = None
        for k, st in enumerate(states):  # the chain reports the last state between samples
            states[k] = last = st if st is not None else last
        return states

    first = monitored(y)
    alarm = np.array([st is not None and st.alarm for st in first])
    tr = calibrate_flight(cal, y, s, vane, d[cal.design.pitch_rate_column],
                          d[cal.design.airspeed_column], alarm)
    chain = np.where(np.isfinite(tr.calibrated_deg), tr.calibrated_deg, y)
    return y, tr, monitored(chain)


def _run(onboard, flight, vane=None):
    rows = flight.data[list(onboard.columns)].to_numpy(copy=True)
    if vane is not None:
        rows[:, onboard.columns.index(onboard.vane_column)] = vane
    outs, track = [], []
    for r in rows.tolist():
        outs.append(onboard.step(r))
        c = onboard.calibration
        track.append([getattr(c, n) for n in TRACK])
    return outs, np.array(track)


def test_runtime_calibration_equals_the_batch_on_validation_flights(demo):
    path = demo.models["calibrated"]
    model = load_model(path)
    cal = calibration_of(model)
    onboard = OnboardSensor.from_files(path)
    assert isinstance(onboard.calibration, OnboardCalibrator)
    statuses = []
    for f in demo.flights("validation"):
        onboard.reset()
        y, tr, _ = _batch(model, cal, f)
        outs, track = _run(onboard, f)
        got = np.array([o.alpha_cal_deg for o in outs])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(tr.calibrated_deg))
        after = np.isfinite(got)
        assert after.sum() > 0.4 * len(f)  # 60 s flights, a 30 s window
        assert np.abs(got[after] - tr.calibrated_deg[after]).max() <= 1e-12
        # the chain's estimate is the calibrated one after the freeze, the raw one before
        chain = np.array([o.alpha_deg for o in outs])
        np.testing.assert_array_equal(chain[after], got[after])
        np.testing.assert_array_equal(np.array([o.estimate.alpha_deg for o in outs])[~after],
                                      chain[~after])
        for k, name in enumerate(TRACK):
            np.testing.assert_allclose(track[:, k], getattr(tr, name), rtol=1e-9, atol=1e-12)
        st = onboard.calibration.state()
        assert (st.status, st.frozen_by, st.reason, st.samples) == (
            tr.final.status, tr.final.frozen_by, tr.final.reason, tr.final.samples)
        assert st.weight_error == pytest.approx(tr.final.weight_error, abs=1e-12)
        statuses.append(st.status)
    assert statuses == [CALIBRATED] * len(statuses)


def test_monitor_alarm_freezes_the_calibration_at_the_batch_sample(faults):
    path = faults.models["calibrated"]
    model, mspec = load_model(path), load_monitor_spec(faults.monitor)
    cal = calibration_of(model)
    onboard = OnboardSensor.from_files(path, faults.monitor)
    assert "alpha_vane_deg" in onboard.columns  # the monitor reads the vane
    by = []
    for f in faults.flights("validation"):  # 30 s flights, a stuck, bias or drift fault each
        onboard.reset()
        y, tr, states = _batch(model, cal, f, mspec)
        outs, _ = _run(onboard, f)
        alarms = [o.monitor is not None and o.monitor.alarm for o in outs]
        assert alarms == [s is not None and s.alarm for s in states]
        k_alarm = alarms.index(True)
        st = onboard.calibration.state()
        assert st.frozen_by == tr.final.frozen_by == "monitor alarm"
        assert onboard.calibration.frozen_index == k_alarm
        assert (st.status, st.reason, st.samples) == (tr.final.status, tr.final.reason,
                                                      tr.final.samples)
        got = np.array([o.alpha_cal_deg for o in outs])
        np.testing.assert_array_equal(np.isnan(got), np.isnan(tr.calibrated_deg))
        after = np.isfinite(got)
        assert np.abs(got[after] - tr.calibrated_deg[after]).max(initial=0.0) <= 1e-12
        for o, s in zip(outs, states, strict=True):  # after the freeze: on the calibrated
            if s is not None:
                assert o.monitor.mean_up == pytest.approx(s.mean_up, abs=1e-9)
                assert o.monitor.fault_class == s.fault_class
        by.append(st.status)
    assert len(by) == 6 and set(by) <= {CALIBRATED, REFUSED}


def test_vane_stuck_from_the_start_is_refused_and_leaves_the_raw_sensor(demo):
    path = demo.models["calibrated"]
    model = load_model(path)
    cal = calibration_of(model)
    f = demo.flights("validation")[0]
    onboard = OnboardSensor.from_files(path)
    lag = onboard.sensor.spec.max_lag
    stuck = np.full(len(f), float(f.data["alpha_vane_deg"].iloc[lag]))
    _, tr, _ = _batch(model, cal, f, vane=stuck)
    outs, _ = _run(onboard, f, vane=stuck)
    st = onboard.calibration.state()
    assert st.status == tr.final.status == REFUSED and st.reason == tr.final.reason
    assert st.reason.startswith("vane and sensor")
    raw = np.array([o.estimate.alpha_deg for o in outs])
    got = np.array([o.alpha_cal_deg for o in outs])
    after = np.isfinite(got)
    assert after.any()
    np.testing.assert_array_equal(got[after], raw[after])  # the uncalibrated sensor


def test_output_rows_carry_the_calibration(demo):
    onboard = OnboardSensor.from_files(demo.models["calibrated"])
    cols = onboard.output_columns()
    assert cols[:3] == ["time_s", "alpha_vs_deg", "alpha_vs_cal_deg"]
    assert cols[-len(CALIBRATION_COLUMNS):] == list(CALIBRATION_COLUMNS)
    f = demo.flights("validation")[0]
    rows = f.data[list(onboard.columns)].to_numpy().tolist()
    lines = [onboard.output_row(0.02 * k, onboard.step(r)) for k, r in enumerate(rows)]
    assert all(len(r) == len(cols) for r in lines)
    status = [r[cols.index("cal_status")] for r in lines]
    n = round(30 * 50)
    assert set(status[: n - 1]) == {"calibrating"} and set(status[n - 1:]) == {CALIBRATED}
    assert lines[n - 1][2] == "nan" and lines[n][2] != "nan"
    # without calibration: the model's entry is ignored on request
    plain = OnboardSensor.from_files(demo.models["calibrated"], calibrate=False)
    assert plain.calibration is None and "alpha_vs_cal_deg" not in plain.output_columns()


def test_calibration_that_does_not_fit_the_sensor_is_a_model_error(demo):
    spec = load_spec(demo.models["calibrated"])
    assert spec.weight_columns == ("gross_weight_fms_lbs",)  # the calibration's
    assert model_calibration(load_spec(demo.models["paper"])) is None
    with pytest.raises(ModelError, match="calibration scales"):
        model_calibration(spec.with_weight_columns(()))
    with pytest.raises(ModelError, match="d alpha / d ln W"):
        OnboardSensor.from_files(demo.models["calibrated"], sensitivity=False)
    assert math.isnan(OnboardCalibrator(calibration()).calibrated_deg)
