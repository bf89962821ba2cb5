"""Scoring flights against their injected faults, the fixed threshold, auto inflation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aoa_vs.dataset import Flight, FlightMeta
from aoa_vs.errors import ConfigError, DataError
from aoa_vs.flightgen.faults import FaultSpec, apply_vane_fault
from aoa_vs.monitor.detector import MonitorConfig
from aoa_vs.monitor.evaluate import (
    AUTO_INFLATION,
    calibrate_on_flights,
    fault_of,
    fixed_threshold_events,
    monitor_flight,
    turbulence_of,
)
from aoa_vs.monitor.summary import summarize

from ._synth import RATE, flight

CFG = MonitorConfig(bias_deg=1.0, variance_ratio=2.0)


def _flight(seed: int, fault: FaultSpec | None = None, split: str = "validation",
            spikes: bool = False, bursts: bool = False) -> Flight:
    t, a, v, vs = flight(seed)
    if bursts:  # zero-mean bursts of white model error: the variance test's, not the mean's
        rng = np.random.default_rng(seed + 1000)
        for c in rng.integers(100, len(t) - 300, 2):
            vs[c:c + 250] += rng.normal(0.0, 0.2, 250)
    if spikes:  # heavy-tailed model error: short 1 deg excursions the AR(1) fit does not expect
        rng = np.random.default_rng(seed)
        for c in rng.integers(100, len(t) - 100, 6):
            vs[c:c + 40] += rng.choice([-1, 1]) * 1.0
    data = pd.DataFrame({"time_s": t, "alpha_true_deg": a,
                         "alpha_vane_deg": apply_vane_fault(t, v, fault),
                         "alpha_vane_nofault_deg": v, "alpha_vs_deg": vs})
    extra = {"turbulence": {"level": "light", "severity": 3}}
    if fault is not None:
        extra["faults"] = fault.to_dict()
    meta = FlightMeta(flight_id=f"f{seed:04d}", regime="landing", split=split,
                      sample_rate_hz=RATE, aircraft="synthetic", extra=extra)
    return Flight(data=data, meta=meta)


def _vs(f: Flight):
    return f.data["alpha_vs_deg"].to_numpy(), 0


def test_fault_and_turbulence_from_metadata():
    spec = FaultSpec("drift", onset_s=10.0, size=0.5)
    f = _flight(1, spec)
    assert fault_of(f) == spec and turbulence_of(f) == "light"
    assert fault_of(_flight(2)) is None
    bad = Flight(data=f.data, meta=FlightMeta(**{**f.meta.__dict__,
                                                 "extra": {"faults": {"kind": "icing",
                                                                      "onset_s": 1.0}}}))
    with pytest.raises(ConfigError, match="FaultSpec: key 'kind': 'icing' is not one of stuck"):
        fault_of(bad)


def test_score_false_alarm_detection_and_fixed_rule():
    cal = [_flight(s, split="estimation") for s in range(20)]
    noise = calibrate_on_flights(cal, _vs, source="synthetic")
    spec = FaultSpec("bias", onset_s=50.0, size=6.0)
    f = _flight(30, spec)
    # a false alarm before the onset: a 3 deg glitch in the vane at 20 s
    f.data.loc[(f.data.time_s >= 20.0) & (f.data.time_s < 21.0), "alpha_vane_deg"] += 3.0
    trace, run, score = monitor_flight(f, _vs, noise, CFG)
    assert score.faulty and score.fault_kind == "bias"
    assert score.false_alarms >= 1 and score.detected
    assert 0 <= score.delay_s < 0.1 and score.fault_class == "bias" and score.class_correct
    assert score.fixed_detected and score.fixed_false_alarms == 0
    assert score.exposure_s == pytest.approx(50.0)
    s = summarize(pd.DataFrame([score.__dict__]))
    assert s["monitor"]["detection"]["bias"]["rate"] == 1.0
    assert s["monitor"]["false_alarms"]["before_fault_onset"]["false_alarms"] >= 1


def test_fixed_threshold_counts_excursions():
    t = np.arange(10) / RATE
    r = np.array([0, 6, 6, 0, 0, -7, 0, 6, 0, 0], dtype=float)
    ev = fixed_threshold_events(t, r, onset_s=t[6])
    assert [e.alarm_time_s for e in ev] == [t[1], t[5], t[7]]
    assert [e.false_alarm for e in ev] == [True, True, False]


def test_silent_inflation_silences_calibration_flights():
    gauss = [_flight(s, split="estimation") for s in range(10)]
    assert calibrate_on_flights(gauss, _vs, inflation="silent", config=CFG,
                                source="s").inflation == 1.0
    heavy = [_flight(s, split="estimation", spikes=True) for s in range(10)]
    plain = calibrate_on_flights(heavy, _vs, source="s")
    auto = calibrate_on_flights(heavy, _vs, inflation="silent", config=CFG, source="s")
    assert auto.inflation_rule == "silent"
    assert auto.inflation > 1.0 and auto.inflation in AUTO_INFLATION
    assert auto.sigma_e_deg == pytest.approx(plain.sigma_e_deg * auto.inflation)
    for f in heavy:
        assert not [e for e in monitor_flight(f, _vs, auto, CFG)[1].events
                    if e.detector == "cusum"]


def test_extreme_value_inflation_on_theory_residuals():
    # Gaussian AR(1) model error, the theory's residual: the thresholds already meet the design
    # rate, so the Gumbel quantile at the design per-flight probability is ~1
    gauss = [_flight(s, split="estimation") for s in range(20)]
    ev = calibrate_on_flights(gauss, _vs, inflation="auto", config=CFG, source="s")
    fit = ev.inflation_fit
    assert ev.inflation_rule == "extreme-value" and fit["method"] == "mle" and fit["n"] == 20
    # each test at its share of the per-flight false-alarm probability
    assert fit["p_per_flight"] == pytest.approx(1e-3 * 100.0 / 3600.0 / len(CFG.tests))
    assert set(fit["per_test"]) == {"mean", "variance"}
    assert fit["per_test"]["mean"]["quantile"] == fit["quantile"]
    assert ev.variance_inflation == pytest.approx(
        max(1.0, fit["per_test"]["variance"]["quantile"]))
    assert 0.9 < fit["quantile"] < 1.1 and 1.0 <= ev.inflation < 1.1
    assert max(fit["factors"].values()) < 1.0  # every flight silent at the design thresholds
    # heavy-tailed model error needs margin, more than "all 10 silent" gives
    heavy = [_flight(s, split="estimation", spikes=True) for s in range(10)]
    ev = calibrate_on_flights(heavy, _vs, inflation="auto", config=CFG, source="s")
    silent = calibrate_on_flights(heavy, _vs, inflation="silent", config=CFG, source="s")
    assert ev.inflation > max(ev.inflation_fit["factors"].values()) > 1.0
    assert ev.inflation > silent.inflation / 1.1  # the grid's step is 10 %
    plain = calibrate_on_flights(heavy, _vs, source="s")
    assert ev.sigma_e_deg == pytest.approx(plain.sigma_e_deg * ev.inflation)
    with pytest.raises(ConfigError, match="inflation must be a number >= 1 or one of.*'loud'"):
        calibrate_on_flights(heavy, _vs, inflation="loud", config=CFG, source="s")


def test_each_test_gets_its_own_inflation():
    """Zero-mean bursts of model error (what sets the clean-flight residual's inflation):
    the variance test needs a wide scale, the mean test does not and keeps its own; the
    variance test runs on sigma_e_variance_deg."""
    bursty = [_flight(s, split="estimation", bursts=True) for s in range(20)]
    ev = calibrate_on_flights(bursty, _vs, inflation="auto", config=CFG, source="s")
    per = ev.inflation_fit["per_test"]
    assert per["variance"]["max_factor"] > 1.5 > 1.0 > per["mean"]["max_factor"]
    assert ev.variance_inflation > 1.4 * ev.inflation
    plain = calibrate_on_flights(bursty, _vs, source="s")
    assert ev.sigma_e_deg == pytest.approx(plain.sigma_e_deg * ev.inflation)
    assert ev.sigma_e_variance_deg == pytest.approx(plain.sigma_e_deg * ev.variance_inflation)
    # the fixed rule keeps one scale for both
    assert plain.variance_inflation is None and plain.sigma_e_variance_deg == plain.sigma_e_deg


def test_calibration_needs_fault_free_flights():
    with pytest.raises(DataError, match="no fault-free"):
        calibrate_on_flights([_flight(1, FaultSpec("bias", onset_s=1.0, size=1.0))], _vs,
                             source="x")
