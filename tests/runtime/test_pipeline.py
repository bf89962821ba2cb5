"""Sensor -> calibration -> monitor, one sample at a time, against the batch monitor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aoa_vs.errors import ModelError
from aoa_vs.ident import load_model
from aoa_vs.monitor.detector import VaneMonitor
from aoa_vs.monitor.evaluate import run_series
from aoa_vs.runtime import OnboardSensor, load_monitor_spec, output_columns
from aoa_vs.runtime.pipeline import MONITOR_COLUMNS


def _feed(onboard: OnboardSensor, flight):
    rows = flight.data[list(onboard.columns)].to_numpy().tolist()
    return [onboard.step(r) for r in rows]


def test_monitor_driven_by_the_runtime_is_the_batch_monitor(faults):
    model = load_model(faults.models["paper"])
    mspec = load_monitor_spec(faults.monitor)
    onboard = OnboardSensor.from_files(faults.models["paper"], faults.monitor)
    assert onboard.columns[-1] == "alpha_vane_deg"
    lag = model.max_lag_
    alarms = faulty = 0
    for f in faults.flights("estimation", "validation"):
        faulty += f.meta.extra.get("faults") is not None
        onboard.reset()
        outs = _feed(onboard, f)
        assert all(o.monitor is None for o in outs[:lag])
        ref = VaneMonitor(mspec.noise, mspec.config)  # fed with the batch simulation
        vane = f.data["alpha_vane_deg"].to_numpy()[lag:]
        y = model.simulate(f)
        for o, v, vs in zip(outs[lag:], vane, y, strict=True):
            s = ref.update(v, vs)
            assert o.monitor.alarm == s.alarm and o.monitor.fault_class == s.fault_class
            assert o.monitor.alarm_index == s.alarm_index
            assert o.monitor.mean_up == pytest.approx(s.mean_up, abs=1e-9)
        # and the first alarm is the batch scorer's
        run = run_series(f.data["time_s"].to_numpy()[lag:], vane, y, mspec.noise, mspec.config)
        first = [e.alarm_time_s for e in run.events if e.detector == "cusum"][:1]
        mine = [float(f.data["time_s"].iloc[i]) for i, o in enumerate(outs)
                if o.monitor is not None and o.monitor.alarm][:1]
        assert mine == first
        alarms += bool(first)
    assert alarms == faulty == 6  # every faulty flight, none of the fault-free ones


class Recorder:
    """A calibration that adds a fixed offset and records what it is given."""

    frozen = None

    def __init__(self, offset: float):
        from .test_calibration import calibration

        self.offset, self.calls = offset, []
        self.calibration = calibration()  # its design names the columns: vane, q, TAS

    def correct(self, raw_deg, dalpha_dlnw_deg):
        self.calls.append(("correct", raw_deg, dalpha_dlnw_deg))
        return raw_deg + self.offset

    def observe(self, raw_deg, dalpha_dlnw_deg, vane_deg, alarm, q_dps, tas_kt):
        self.calls.append(("observe", raw_deg, vane_deg, alarm, q_dps, tas_kt))

    def reset(self):
        self.calls.clear()


def test_calibration_sits_between_the_sensor_and_the_monitor(faults):
    f = faults.flights("estimation")[0]
    cal = Recorder(offset=-10.0)  # so wrong that the monitor must alarm at once
    onboard = OnboardSensor.from_files(faults.models["paper"], faults.monitor, calibration=cal)
    outs = _feed(onboard, f)
    lag = onboard.sensor.spec.max_lag
    # every sample is observed (the window counts from the start), only estimates corrected
    assert [c[0] for c in cal.calls[:lag]] == ["observe"] * lag
    assert all(math.isnan(c[1]) for c in cal.calls[:lag])
    calls = cal.calls[lag:]
    assert len(calls) == 2 * (len(f) - lag)
    assert [c[0] for c in calls[:4]] == ["correct", "observe", "correct", "observe"]
    for k, o in enumerate(outs[lag:]):
        corr, obs = calls[2 * k], calls[2 * k + 1]
        assert corr[1] == o.estimate.alpha_deg and corr[2] == o.estimate.dalpha_dlnw_deg
        assert o.alpha_deg == o.estimate.alpha_deg - 10.0
        row = f.data.iloc[lag + k]
        assert obs[2] == row["alpha_vane_deg"]
        assert obs[3] == o.monitor.alarm  # the alarm of this very sample
        assert (obs[4], obs[5]) == (row["q_dps"], row["tas_kt"])
        assert math.isnan(o.alpha_cal_deg)  # never frozen
    first = next(k for k, o in enumerate(outs) if o.monitor is not None and o.monitor.alarm)
    assert first < lag + 5  # the monitor tested the vane against the corrected estimate


def test_output_columns():
    from aoa_vs.runtime.spec import SensorSpec

    class S:  # only what output_columns reads
        weight_columns, envelope = ("w_lbs",), None

    spec: SensorSpec = S()  # type: ignore[assignment]
    assert output_columns(spec) == ["time_s", "alpha_vs_deg", "dalpha_vs_dlnw_deg",
                                    "sensor_status"]
    assert output_columns(spec, monitor=True)[-len(MONITOR_COLUMNS):] == list(MONITOR_COLUMNS)
    assert "dalpha_vs_dlnw_deg" not in output_columns(spec, sensitivity=False)


def test_monitor_of_another_rate_or_regime_is_refused(faults, demo, tmp_path):
    import json

    d = json.loads(faults.monitor.read_text())
    d["regime"] = "clean"
    other = tmp_path / "monitor.json"
    other.write_text(json.dumps(d))
    with pytest.raises(ModelError, match="monitor of regime 'clean'"):
        OnboardSensor.from_files(demo.models["paper"], other)
    d["regime"], d["noise_model"]["rate_hz"] = "landing", 25.0
    other.write_text(json.dumps(d))
    with pytest.raises(ModelError, match="calibrated at 25 Hz"):
        OnboardSensor.from_files(demo.models["paper"], other)


def test_invalid_samples_reach_the_calibration_as_such(faults):
    cal = Recorder(offset=0.0)
    onboard = OnboardSensor.from_files(faults.models["paper"], faults.monitor, calibration=cal)
    f = faults.flights("estimation")[1]
    rows = f.data[list(onboard.columns)].to_numpy().tolist()
    for r in rows[:30]:
        last = onboard.step(r)
    # a sample without a vane: estimated and corrected, not monitored, observed with it
    n = len(cal.calls)
    vane_nan = list(rows[30])
    vane_nan[onboard.columns.index("alpha_vane_deg")] = math.nan
    out = onboard.step(vane_nan)
    assert out.estimate.valid and out.monitor is last.monitor
    assert [c[0] for c in cal.calls[n:]] == ["correct", "observe"]
    assert math.isnan(cal.calls[-1][2])
    # a bad sensor input: no estimate, nothing corrected or monitored; observed as NaN
    n = len(cal.calls)
    bad = list(rows[31])
    bad[onboard.columns.index("qbar_psf")] = math.nan
    out = onboard.step(bad)
    assert out.estimate.status == "input" and math.isnan(out.alpha_deg)
    assert [c[0] for c in cal.calls[n:]] == ["observe"] and math.isnan(cal.calls[-1][1])
    assert out.monitor is last.monitor
    assert np.isnan(onboard.step(rows[32]).alpha_deg)  # warm-up again
