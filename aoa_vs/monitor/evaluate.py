"""Run the monitor over whole flights and score it against the injected faults.

A flight's trace (:func:`residual_trace`) lines the vane up with the virtual sensor. Over the
trace the monitor runs exactly as on board (:class:`.detector.VaneMonitor`, one sample at a
time), restarted after each alarm once its classification window is over, so a fault-free
flight yields its false alarms and their rate per flight hour. An alarm before the injected
fault's onset is a false alarm; the first alarm between onset and the fault's end (plus the
classification window) is its detection. The plain fixed threshold (|r| > 5.5 deg, the MCAS
disagree limit) is scored the same way on the same residual.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from ..dataset import Flight
from ..errors import ConfigError, DataError, ModelError
from ..flightgen.faults import FaultSpec
from .calibration import NoiseModel, calibrate, inflate
from .detector import EXPECTED_CLASS, MonitorConfig, VaneMonitor
from .extreme import F_HI, F_LO, extreme_value_inflation, silencing_factor

FIXED_THRESHOLD_DEG = 5.5
NOFAULT_COLUMN = "alpha_vane_nofault_deg"

VirtualSensor = Callable[[Flight], tuple[np.ndarray, int]]


def model_virtual_sensor(model: Any) -> VirtualSensor:
    """Wrap a fitted model: ``flight -> (alpha_vs_deg, first sample index it belongs to)``."""

    def vs(flight: Flight) -> tuple[np.ndarray, int]:
        y = np.asarray(model.simulate(flight), dtype=float)
        lag = int(getattr(model, "max_lag_", len(flight) - len(y)))
        if y.ndim != 1 or len(y) != len(flight) - lag:
            raise ModelError(
                f"{flight.source}: virtual sensor gave {y.shape} samples, expected "
                f"{len(flight) - lag} (= {len(flight)} - max_lag {lag})"
            )
        return y, lag

    return vs


def fault_of(flight: Flight) -> FaultSpec | None:
    """The fault injected into a flight, from its metadata (``extra['faults']``, the record the
    scenario's ``[faults]`` table leaves; ``None`` for a fault-free flight)."""
    rec = flight.meta.extra.get("faults")
    if not rec:
        return None
    try:
        return FaultSpec.from_dict(rec)
    except (TypeError, ValueError) as exc:
        raise DataError(f"{flight.source}: metadata 'fault' is not a fault ({exc})") from None


def turbulence_of(flight: Flight) -> str:
    """The flight's turbulence severity name, as the generator recorded it ('' if unknown)."""
    for where in (flight.meta.conditions, flight.meta.extra):
        for key, val in where.items():
            if "turbulence" in key and isinstance(val, str):
                return val
            if key == "turbulence" and isinstance(val, dict):
                for k in ("severity", "level", "name"):
                    if isinstance(val.get(k), str):
                        return val[k]
    return ""


def residual_trace(flight: Flight, vs: VirtualSensor) -> pd.DataFrame:
    """``time_s``, the AoA signals, ``alpha_vs_deg`` and ``residual_deg`` = vane - VS."""
    y, lag = vs(flight)
    d = flight.data.iloc[lag:]
    out = {
        "time_s": d["time_s"].to_numpy(),
        "alpha_true_deg": d["alpha_true_deg"].to_numpy(),
        "alpha_vane_deg": d["alpha_vane_deg"].to_numpy(),
    }
    if NOFAULT_COLUMN in d:
        out[NOFAULT_COLUMN] = d[NOFAULT_COLUMN].to_numpy()
    out["alpha_vs_deg"] = y
    out["residual_deg"] = out["alpha_vane_deg"] - y
    if not np.all(np.isfinite(y)):
        raise ModelError(f"{flight.source}: virtual sensor output is not finite")
    return pd.DataFrame(out)


#: Inflation factors tried by ``inflation="silent"``, smallest first.
AUTO_INFLATION = (1.0, 1.1, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0, 4.0, 5.0)
#: Rules choosing the inflation from the calibration flights.
INFLATION_RULES = ("auto", "silent")
#: The tests whose statistics scale with the innovation deviation (the stuck test watches the
#: vane alone, so no inflation can silence it).
SIGMA_TESTS = ("mean", "variance")


def calibrate_on_flights(
    flights: Sequence[Flight],
    vs: VirtualSensor,
    *,
    inflation: float | str = 1.0,
    config: MonitorConfig | None = None,
    source: str,
) -> NoiseModel:
    """:func:`.calibration.calibrate` on the fault-free ones among ``flights``.

    The residual of a real virtual sensor is neither Gaussian nor AR(1) (its model error
    follows the manoeuvres), so the thresholds the theory gives for the fitted noise model
    alarm more often than designed; the innovation deviation is inflated:

    * ``"auto"`` (extreme value, :mod:`.extreme`), for the mean and the variance test each
      on its own: each calibration flight's silencing factor (the smallest inflation under
      which the test stays silent, with ``config``) is found by bisection, a Gumbel law is
      fitted to them and the test's inflation is its quantile at the test's share of the
      per-flight false-alarm probability the design allows, ``far_per_hour`` x the median
      calibration flight duration / the number of tests (never below 1);
    * ``"silent"``: the smallest factor of :data:`AUTO_INFLATION` under which the monitor stays
      silent on every calibration flight (a per-flight false-alarm probability of only
      ~1/n_flights);
    * a number: that factor.
    """
    clean = [f for f in flights if fault_of(f) is None]
    if not clean:
        raise DataError(f"{source}: no fault-free flight to calibrate the monitor on")
    rates = {f.meta.sample_rate_hz for f in clean}
    if len(rates) != 1:
        raise DataError(f"{source}: calibration flights have several sample rates {sorted(rates)}")
    rate = rates.pop()
    traces = {f.flight_id: residual_trace(f, vs) for f in clean}
    rule = inflation if isinstance(inflation, str) else "fixed"
    if isinstance(inflation, str) and inflation not in INFLATION_RULES:
        raise ConfigError(f"inflation must be a number >= 1 or one of "
                          f"{', '.join(INFLATION_RULES)}, got {inflation!r}")
    noise = calibrate(
        {k: t["residual_deg"].to_numpy() for k, t in traces.items()},
        {k: t["alpha_vane_deg"].to_numpy() for k, t in traces.items()},
        rate,
        inflation=1.0 if isinstance(inflation, str) else float(inflation),
        source=source,
    )
    config = config or MonitorConfig()
    if rule == "fixed":
        return noise
    if rule == "silent":
        for factor in AUTO_INFLATION:
            cand = inflate(noise, factor)
            if not any(_alarms(t, cand, config) for t in traces.values()):
                return replace(cand, inflation_rule="silent")
        raise DataError(
            f"{source}: the monitor alarms on fault-free calibration flights even with the "
            f"innovation deviation inflated {AUTO_INFLATION[-1]:g}x (virtual sensor too poor?)"
        )
    return _extreme_value(noise, traces, config, rate, source)


def _extreme_value(noise: NoiseModel, traces: dict[str, pd.DataFrame], config: MonitorConfig,
                   rate: float, source: str) -> NoiseModel:
    """Each test that scales with the innovation deviation gets its own extreme-value
    inflation, at its share of the per-flight false-alarm probability (the budget is split
    equally among the tests, as the thresholds split it). One inflation for both made the
    mean test as wide as the variance test needs: on the clean-flight residual, whose short
    bursts set the variance test's factor (~2.2 against ~1.5 for the mean test on development
    seeds), that slowed the detection of drifts."""
    tests = [t for t in SIGMA_TESTS if t in config.tests]
    if not tests:
        return replace(noise, inflation_rule="extreme-value",
                       inflation_fit={"note": "no test scales with the innovation deviation"})
    duration_h = float(np.median([len(t) for t in traces.values()])) / rate / 3600.0
    p = min(config.far_per_hour * duration_h, 0.5) / len(config.tests)
    infl: dict[str, float] = {}
    records: dict[str, dict[str, Any]] = {}
    for test in tests:
        factors = {
            k: silencing_factor(lambda f, t=t, test=test: not _sigma_alarm(
                t, inflate(noise, f, test), config, (test,)))
            for k, t in traces.items()
        }
        bad = [k for k, f in factors.items() if not math.isfinite(f)]
        if bad:
            raise DataError(
                f"{source}: fault-free calibration flight {bad[0]} alarms the {test} test even "
                f"with the innovation deviation inflated {F_HI:g}x (virtual sensor too poor?)"
            )
        conf = config.inflation_confidence
        infl[test], fit = extreme_value_inflation(list(factors.values()), p, conf)
        records[test] = {
            **fit.to_dict(),
            "distribution": "gumbel",
            "p_per_flight": p,
            "flight_duration_h": duration_h,
            "quantile": fit.quantile(p),
            "confidence": conf,
            "quantile_se": fit.quantile_se(p),
            "upper_quantile": fit.upper_quantile(p, conf),
            "tests": [test],
            "censored_at_lower_bound": sum(f <= F_LO for f in factors.values()),
            "max_factor": max(factors.values()),
            "factors": dict(sorted(factors.items())),
        }
    first = tests[0]  # the mean test's when it runs: NoiseModel.inflation
    out = inflate(noise, infl[first])
    if first != "variance" and "variance" in infl:
        out = inflate(out, infl["variance"], "variance")
    record = {**records[first], "per_test": records}
    return replace(out, inflation_rule="extreme-value", inflation_fit=record)


def _sigma_alarm(trace: pd.DataFrame, noise: NoiseModel, config: MonitorConfig,
                 tests: Sequence[str] = SIGMA_TESTS) -> bool:
    """Does one of ``tests`` (of the ones inflation acts on) cross its threshold?"""
    mon = VaneMonitor(noise, config)
    th = mon.thresholds_
    use_mean = "mean" in config.tests and "mean" in tests
    use_var = "variance" in config.tests and "variance" in tests
    for v, y in zip(trace["alpha_vane_deg"].to_numpy(), trace["alpha_vs_deg"].to_numpy(),
                    strict=True):
        s = mon.update(v, y)
        if use_mean:
            h_mean = mon.mean_reference(s.index)[1]
            if s.mean_up > h_mean or s.mean_down > h_mean:
                return True
        if use_var and s.variance > th.h_variance:
            return True
    return False


def _alarms(trace: pd.DataFrame, noise: NoiseModel, config: MonitorConfig) -> bool:
    mon = VaneMonitor(noise, config)
    for v, y in zip(trace["alpha_vane_deg"].to_numpy(), trace["alpha_vs_deg"].to_numpy(),
                    strict=True):
        if mon.update(v, y).alarm:
            return True
    return False


@dataclass(frozen=True)
class AlarmEvent:
    flight_id: str
    detector: str  # "cusum" or "fixed"
    alarm_time_s: float
    test: str
    fault_class: str | None
    onset_estimate_s: float | None
    false_alarm: bool


@dataclass(frozen=True)
class MonitorRun:
    """The monitor over one flight: its statistics per sample and its alarms."""

    stats: pd.DataFrame  # time_s, residual_deg, mean_up, mean_down, variance, stuck, alarm_bool
    events: list[AlarmEvent]


def run_series(
    time_s: np.ndarray,
    vane_deg: np.ndarray,
    vs_deg: np.ndarray,
    noise: NoiseModel,
    config: MonitorConfig | None = None,
    *,
    flight_id: str = "",
    fault: FaultSpec | None = None,
) -> MonitorRun:
    """Feed a recorded flight to :class:`VaneMonitor` sample by sample, restarting after alarms."""
    mon = VaneMonitor(noise, config)
    n = len(time_s)
    cols = {k: np.zeros(n) for k in ("mean_up", "mean_down", "variance", "stuck")}
    alarm = np.zeros(n, dtype=bool)
    events: list[AlarmEvent] = []
    onset = math.inf if fault is None else fault.onset_s
    base = 0  # sample index at the last restart

    def close(state_alarm: int, onset_idx: int | None, test: str, cls: str | None) -> None:
        t_al = float(time_s[base + state_alarm])
        events.append(
            AlarmEvent(
                flight_id=flight_id,
                detector="cusum",
                alarm_time_s=t_al,
                test=test,
                fault_class=cls,
                onset_estimate_s=None if onset_idx is None else float(time_s[base + onset_idx]),
                false_alarm=t_al < onset,
            )
        )

    s = None
    for i in range(n):
        s = mon.update(vane_deg[i], vs_deg[i])
        cols["mean_up"][i] = s.mean_up
        cols["mean_down"][i] = s.mean_down
        cols["variance"][i] = s.variance
        cols["stuck"][i] = s.stuck
        alarm[i] = s.alarm
        if s.alarm and s.fault_class is not None:
            close(s.alarm_index, s.onset_index, s.test, s.fault_class)
            mon.reset()
            base, s = i + 1, None
    if s is not None and s.alarm:  # the flight ended inside the classification window
        close(s.alarm_index, s.onset_index, s.test, mon.finish())
    stats = pd.DataFrame({"time_s": np.asarray(time_s), **cols, "alarm_bool": alarm})
    r = np.asarray(vane_deg) - np.asarray(vs_deg)
    events += fixed_threshold_events(time_s, r, onset, flight_id=flight_id)
    return MonitorRun(stats=stats, events=events)


def fixed_threshold_events(
    time_s: np.ndarray,
    residual_deg: np.ndarray,
    onset_s: float = math.inf,
    *,
    threshold_deg: float = FIXED_THRESHOLD_DEG,
    flight_id: str = "",
) -> list[AlarmEvent]:
    """Alarms of the plain |r| > threshold rule: one per excursion above the threshold."""
    over = np.abs(np.asarray(residual_deg)) > threshold_deg
    starts = np.flatnonzero(over & ~np.r_[False, over[:-1]])
    return [
        AlarmEvent(flight_id, "fixed", float(time_s[i]), "fixed", None, None,
                   float(time_s[i]) < onset_s)
        for i in starts
    ]


@dataclass(frozen=True)
class FlightScore:
    """One flight's outcome (a row of ``flights.parquet``)."""

    flight_id: str
    regime: str
    split: str
    turbulence: str
    duration_s: float
    exposure_s: float  # fault-free time watched (whole flight, or up to the onset)
    faulty: bool
    fault_kind: str | None
    fault_size: float | None
    fault_size_unit: str | None
    fault_onset_s: float | None
    fault_end_s: float | None
    stuck_offset_true_deg: float | None  # |stuck vane - true AoA| at onset
    false_alarms: int
    detected: bool
    delay_s: float | None
    fault_class: str | None
    class_correct: bool | None
    fixed_false_alarms: int
    fixed_detected: bool
    fixed_delay_s: float | None


def score_flight(
    flight: Flight,
    trace: pd.DataFrame,
    run: MonitorRun,
    fault: FaultSpec | None,
    classify_window_s: float,
) -> FlightScore:
    """Compare the alarms with the injected fault."""
    t = trace["time_s"].to_numpy()
    t0, t1 = float(t[0]), float(t[-1])
    dt = 1.0 / flight.meta.sample_rate_hz
    duration = t1 - t0 + dt
    det: dict[str, AlarmEvent | None] = {"cusum": None, "fixed": None}
    fa = {"cusum": 0, "fixed": 0}
    if fault is None:
        exposure = duration
        for ev in run.events:
            fa[ev.detector] += 1
    else:
        exposure = max(0.0, min(fault.onset_s, t1 + dt) - t0)
        window_end = fault.end_s + classify_window_s
        for ev in run.events:
            if ev.false_alarm:
                fa[ev.detector] += 1
            elif det[ev.detector] is None and ev.alarm_time_s <= window_end:
                det[ev.detector] = ev
    stuck_off = None
    if fault is not None and fault.kind == "stuck" and fault.onset_s <= t1:
        k = int(np.searchsorted(t, fault.onset_s))
        stuck_off = float(abs(trace["alpha_vane_deg"].iloc[k] - trace["alpha_true_deg"].iloc[k]))
    c = det["cusum"]
    f = det["fixed"]
    return FlightScore(
        flight_id=flight.flight_id,
        regime=flight.regime,
        split=flight.split,
        turbulence=turbulence_of(flight),
        duration_s=duration,
        exposure_s=exposure,
        faulty=fault is not None,
        fault_kind=None if fault is None else fault.kind,
        fault_size=None if fault is None else fault.size,
        fault_size_unit=None if fault is None else fault.size_unit,
        fault_onset_s=None if fault is None else fault.onset_s,
        fault_end_s=None if fault is None or fault.duration_s is None else fault.end_s,
        stuck_offset_true_deg=stuck_off,
        false_alarms=fa["cusum"],
        detected=c is not None,
        delay_s=None if c is None else c.alarm_time_s - fault.onset_s,
        fault_class=None if c is None else c.fault_class,
        class_correct=None if c is None else c.fault_class == EXPECTED_CLASS[fault.kind],
        fixed_false_alarms=fa["fixed"],
        fixed_detected=f is not None,
        fixed_delay_s=None if f is None else f.alarm_time_s - fault.onset_s,
    )


def monitor_flight(
    flight: Flight, vs: VirtualSensor, noise: NoiseModel, config: MonitorConfig
) -> tuple[pd.DataFrame, MonitorRun, FlightScore]:
    """Trace, run and score one flight."""
    if flight.meta.sample_rate_hz != noise.rate_hz:
        raise DataError(
            f"{flight.source}: sampled at {flight.meta.sample_rate_hz:g} Hz, the monitor was "
            f"calibrated at {noise.rate_hz:g} Hz"
        )
    fault = fault_of(flight)
    trace = residual_trace(flight, vs)
    run = run_series(
        trace["time_s"].to_numpy(),
        trace["alpha_vane_deg"].to_numpy(),
        trace["alpha_vs_deg"].to_numpy(),
        noise,
        config,
        flight_id=flight.flight_id,
        fault=fault,
    )
    return trace, run, score_flight(flight, trace, run, fault, config.classify_window_s)


def scores_frame(scores: Sequence[FlightScore]) -> pd.DataFrame:
    return pd.DataFrame([asdict(s) for s in scores])


def events_frame(events: Sequence[AlarmEvent]) -> pd.DataFrame:
    cols = list(AlarmEvent.__dataclass_fields__)
    return pd.DataFrame([asdict(e) for e in events], columns=cols)
