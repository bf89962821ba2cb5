"""The monitor with the in-flight calibrated sensor, on short real JSBSim flights.

A small landing fault campaign (ideal chain, as tests/cli/test_monitor.py's): 8 fault-free
estimation flights of 40 s train the sensor (``scenarios/fit-monitor.toml``'s design with the
``[calibration]`` table of examples/calibration.toml, spelled out) and calibrate the monitor;
6 validation flights of 40 s, 4 with a stuck, bias or drift fault starting at 12-16 s, inside
the 30 s calibration window.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aoa_vs.calibration import (
    REFUSED,
    calibrate_flight,
    calibration_of,
    read_design,
    weight_sensitivity,
)
from aoa_vs.cli import main
from aoa_vs.dataset import list_flight_files, read_flight
from aoa_vs.ident import FitConfig, fit_dataset, load_model
from aoa_vs.monitor.calibrated import (
    FROZEN_ON_ALARM,
    CalibratedSensor,
    stuck_from_start,
    window_alarm,
)
from aoa_vs.monitor.evaluate import fault_of, model_virtual_sensor, monitor_flight
from aoa_vs.monitor.report import load_monitor

ROOT = Path(__file__).parents[2]

SCENARIO = """
name = "cal-mon"
aircraft = "rj90"
regime = "landing"
seed = 5242

[simulation]
max_attempts = 40

[splits.estimation]
flights = 8
duration_s = 40.0

[splits.validation]
flights = 6
duration_s = 40.0

[turbulence]
level = "light"

[chain]
preset = "ideal"

[faults]
probability = 0.67
splits = ["validation"]
onset_s = [12.0, 16.0]
[faults.stuck]
offset_deg = [3.0, 5.0]
[faults.bias]
size_deg = [3.0, 4.0]
[faults.drift]
rate_dps = [1.5, 2.0]
"""


def fit_config() -> FitConfig:
    return FitConfig.from_dict({
        "target": "alpha_vane_deg",
        "inputs": ["az_g", "ax_g", "qbar_psf", "tas_kt", "elevator_deg", "stabilizer_deg",
                   "theta_deg", "q_dps", "cl_proxy_norm", "w_over_qbar_norm"],
        "max_terms": 22, "nu": 1, "degree": 2, "selection": "sdc", "scheduling": {},
        "derived": {"cl_proxy_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000",
                    "w_over_qbar_norm": "gross_weight_fms_lbs / qbar_psf / 1000"},
        "calibration": read_design(ROOT / "examples" / "calibration.toml"),
    }, "test fit configuration")


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    root = tmp_path_factory.mktemp("calmon")
    scen = root / "cal-mon.toml"
    scen.write_text(SCENARIO)
    data, model = root / "data", root / "landing.json"
    main(["generate", str(scen), "--out", str(data), "--jobs", "2"])
    fit_dataset(data, "landing", fit_config()).save(model)
    out = root / "monitor"
    main(["monitor", str(model), str(data), "--out", str(out), "--calibration-split",
          "estimation", "--calibration-residuals", "in-sample", "--inflation", "1.5",
          "--no-figures", "--quiet"])
    return root, data, model, out


def _sensor(model_path, out):
    model = load_model(model_path)
    noise, config = load_monitor(out / "monitor.json")
    return model, CalibratedSensor(lambda _f: model, calibration_of(model), noise, config), \
        noise, config


def _validation(data):
    return [read_flight(p) for p in list_flight_files(data, "landing", "validation")]


def test_monitor_report_carries_the_calibration(pipeline):
    _, data, _, out = pipeline
    s = json.loads((out / "summary.json").read_text())
    doc = json.loads((out / "monitor.json").read_text())
    assert doc["in_flight_calibration"] is True
    ifc = s["in_flight_calibration"]
    assert ifc["window_s"] == 30.0
    # the mean test's calibrated-phase reference starts with the window's end, on board too
    assert s["config"]["calibrated_after_s"] == doc["config"]["calibrated_after_s"] == 30.0
    assert load_monitor(out / "monitor.json")[1].calibrated_after_s == 30.0
    flights = pd.read_parquet(out / "flights.parquet")
    assert {"cal_state", "cal_window_s", "cal_weight_error_pct", "cal_offset_deg"} <= set(
        flights.columns)
    assert sum(ifc["states"].values()) == len(flights) == 6
    # every fault here starts inside the window and is large: the monitor must see it there
    faulty = flights[flights["faulty"]]
    assert len(faulty) >= 2 and faulty["detected"].all()
    assert ifc["faults_in_window"]["flights"] == len(faulty)
    assert set(faulty["cal_state"]) <= {FROZEN_ON_ALARM, REFUSED}
    # fault-free flights calibrate over the whole window
    clean = flights[~flights["faulty"]]
    assert (clean["cal_state"] == "calibrated").all()
    assert np.allclose(clean["cal_window_s"], 29.98)
    sfs = ifc["stuck_from_start"]
    assert sfs["flights"] == len(clean) and sfs["rate"] == 1.0 and not sfs["absorbed"]
    assert s["targets"]["stuck_from_start_caught_or_refused"]["monitor"]["met"] is True


def test_stuck_vane_from_the_start_is_caught_or_refused_never_absorbed(pipeline):
    _, data, model_path, out = pipeline
    model, vs, noise, config = _sensor(model_path, out)
    clean = [f for f in _validation(data) if fault_of(f) is None]
    assert clean
    base = model_virtual_sensor(model)
    for f in clean:
        stuck = stuck_from_start(f)
        assert np.all(stuck.data["alpha_vane_deg"] == f.data["alpha_vane_deg"].iloc[0])
        _, run, score = monitor_flight(stuck, vs, noise, config)
        st = vs.states[f.flight_id]
        assert score.detected or st.status == REFUSED
        # the monitor's stuck test fires within a second, before min_window_s: refused for
        # lack of data, and the sensor stays the uncalibrated one
        assert score.detected and score.delay_s < 1.0
        assert st.status == REFUSED and st.frozen_by == "monitor alarm"
        y, lag = vs(stuck)
        assert np.array_equal(y, base(stuck)[0])


def test_alarm_in_the_window_freezes_on_what_came_before(pipeline):
    _, data, model_path, out = pipeline
    model, vs, noise, config = _sensor(model_path, out)
    faulty = [f for f in _validation(data) if fault_of(f) is not None]
    f = next(f for f in faulty if fault_of(f).kind in ("bias", "drift"))
    y, lag = vs(f)
    st = vs.states[f.flight_id]
    assert st.frozen_by == "monitor alarm"
    y_raw = np.asarray(model.simulate(f))
    k = window_alarm(f.data["alpha_vane_deg"].to_numpy()[lag:], y_raw, noise, config, 1500)
    assert k is not None
    onset = fault_of(f).onset_s
    t = f.data["time_s"].to_numpy()
    assert t[lag + k] >= onset - 1e-9  # not a false alarm
    assert st.time_s == pytest.approx((lag + k) / f.meta.sample_rate_hz)
    # samples from the alarm on are not used: garbage there changes nothing
    d = f.data.copy()
    d.loc[lag + k:, "alpha_vane_deg"] = 40.0
    g = replace(f, data=d)
    cal = vs.calibration
    full = np.concatenate([np.full(lag, np.nan), y_raw])
    alarm = np.zeros(len(full), bool)
    alarm[lag + k] = True
    dd = cal.design
    tr = calibrate_flight(cal, full, weight_sensitivity(model, g, dd.weight_column),
                          d[dd.vane_column].to_numpy(), d[dd.pitch_rate_column].to_numpy(),
                          d[dd.airspeed_column].to_numpy(), alarm)
    assert tr.final == replace(st, calibrated_deg=tr.final.calibrated_deg)
    # a frozen calibration that was applied: the sensor after the freeze is the corrected one
    if st.status != REFUSED:
        after = np.arange(len(full)) > lag + k
        corr = st.correction_scale * weight_sensitivity(model, f, dd.weight_column) \
            + st.correction_deg
        assert np.allclose(y[after[lag:]], (full - corr)[after])


def test_no_calibration_option_gives_the_plain_monitor(pipeline, tmp_path):
    root, data, model, out = pipeline
    plain = tmp_path / "plain"
    main(["monitor", str(model), str(data), "--out", str(plain), "--calibration-split",
          "estimation", "--calibration-residuals", "in-sample", "--inflation", "1.5",
          "--no-figures", "--quiet", "--no-in-flight-calibration"])
    s = json.loads((plain / "summary.json").read_text())
    assert "in_flight_calibration" not in s
    assert "cal_state" not in pd.read_parquet(plain / "flights.parquet").columns
    # the calibration flights are the same, their residual is not: the noise models differ
    a = json.loads((plain / "monitor.json").read_text())["noise_model"]
    b = json.loads((out / "monitor.json").read_text())["noise_model"]
    assert a["n_samples"] == b["n_samples"] and a["sigma_e_deg"] != b["sigma_e_deg"]


def test_calibrated_monitor_on_two_workers_gives_the_same_report(pipeline, tmp_path):
    _, data, model, out = pipeline
    two = tmp_path / "two"
    main(["monitor", str(model), str(data), "--out", str(two), "--calibration-split",
          "estimation", "--calibration-residuals", "in-sample", "--inflation", "1.5",
          "--no-figures", "--quiet", "--jobs", "2"])
    for name in ("summary.json", "monitor.json", "flights.parquet", "alarms.parquet"):
        assert (two / name).read_bytes() == (out / name).read_bytes(), name
