"""The monitor with the in-flight calibrated virtual sensor (issue 11, docs/calibration.md).

With a model that carries a calibration entry the monitor's residual is the vane against the
sensor the aircraft would use: the uncalibrated estimate while the calibration window runs,
the frozen calibrated one after it (the uncalibrated one again when the calibration was
refused). During the window a monitor alarm freezes the calibration at once, on what was
known before the alarm (:class:`aoa_vs.runtime.calibration.Calibrator`'s rule): a vane fault
the monitor sees is never learned as a per-flight offset, and a fault present from the
start is either caught by the monitor or makes the calibration refuse (its vane and the
sensor disagree beyond the model's error, or it has too little data before the alarm).

The batch form here gives the same samples as the on-board chain: in the window the
monitor's residual does not depend on the calibration, so its first alarm is found first and
handed to :func:`~aoa_vs.runtime.calibration.calibrate_flight` as the alarm flag.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dataset import Flight
from ..errors import ModelError
from ..flightgen.faults import FaultSpec, apply_vane_fault
from ..runtime.calibration import (
    CALIBRATED,
    REFUSED,
    CalibrationSpec,
    CalibrationState,
    calibrate_flight,
    weight_sensitivity,
)
from .calibration import NoiseModel
from .detector import MonitorConfig, VaneMonitor

#: ``cal_state`` of a flight whose calibration a monitor alarm froze (and that was not refused).
FROZEN_ON_ALARM = "frozen-on-alarm"


def cal_state(st: CalibrationState) -> str:
    """``calibrated``, ``refused`` or ``frozen-on-alarm``."""
    if st.status == CALIBRATED and st.frozen_by == "monitor alarm":
        return FROZEN_ON_ALARM
    return st.status


def window_alarm(vane: np.ndarray, vs: np.ndarray, noise: NoiseModel, config: MonitorConfig,
                 n: int) -> int | None:
    """Index of the monitor's first alarm among the first ``n`` samples (None: none)."""
    mon = VaneMonitor(noise, config)
    for i in range(min(n, len(vs))):
        if mon.update(vane[i], vs[i]).alarm:
            return i
    return None


@dataclass
class CalibratedSensor:
    """A monitor's virtual sensor (``flight -> (alpha_vs_deg, first sample)``) that calibrates.

    ``model_for(flight)`` is the model that estimates the flight (the model itself, or its
    out-of-fold refit for a training flight); ``noise``/``config`` the monitor whose alarms
    freeze the calibration (None: no alarms, e.g. while the monitor itself is being
    calibrated on fault-free flights). Each call records the flight's frozen state in
    ``states``.
    """

    model_for: Callable[[Flight], Any]
    calibration: CalibrationSpec
    noise: NoiseModel | None = None
    config: MonitorConfig | None = None
    states: dict[str, CalibrationState] = field(default_factory=dict)

    def with_monitor(self, noise: NoiseModel, config: MonitorConfig) -> CalibratedSensor:
        return CalibratedSensor(self.model_for, self.calibration, noise, config)

    def __call__(self, flight: Flight) -> tuple[np.ndarray, int]:
        model = self.model_for(flight)
        cal = self.calibration
        d = cal.design
        y = np.asarray(model.simulate(flight), dtype=float)
        lag = int(model.max_lag_)
        if y.ndim != 1 or len(y) != len(flight) - lag:
            raise ModelError(f"{flight.source}: virtual sensor gave {y.shape} samples, "
                             f"expected {len(flight) - lag}")
        data = flight.data
        vane = data[d.vane_column].to_numpy(dtype=float)
        full = np.concatenate([np.full(lag, np.nan), y])
        alarm = np.zeros(len(full), bool)
        if self.noise is not None:
            n_window = max(1, round(d.window_s * cal.rate_hz))
            k = window_alarm(vane[lag:], y, self.noise, self.config or MonitorConfig(),
                             n_window - lag)
            if k is not None:
                alarm[lag + k] = True
        s = weight_sensitivity(model, flight, d.weight_column)
        tr = calibrate_flight(cal, full, s, vane, data[d.pitch_rate_column].to_numpy(float),
                              data[d.airspeed_column].to_numpy(float), alarm)
        self.states[flight.flight_id] = tr.final
        out = np.where(np.isfinite(tr.calibrated_deg), tr.calibrated_deg, full)
        return out[lag:], lag


def score_columns(st: CalibrationState | None) -> dict[str, Any]:
    """The calibration's columns of a monitor ``flights.parquet`` row."""
    if st is None:
        return {}
    return {"cal_state": cal_state(st), "cal_reason": st.reason, "cal_window_s": st.time_s,
            "cal_weight_error_pct": 100.0 * st.weight_error, "cal_offset_deg": st.offset_deg}


def stuck_from_start(flight: Flight) -> Flight:
    """``flight`` with its vane stuck at its first value from its first sample on, recorded
    in its metadata as the generator records an injected fault."""
    from dataclasses import replace

    d = flight.data.copy()
    t = d["time_s"].to_numpy(dtype=float)
    spec = FaultSpec(kind="stuck", onset_s=float(t[0]))
    d["alpha_vane_deg"] = apply_vane_fault(t, d["alpha_vane_deg"].to_numpy(dtype=float), spec)
    extra = {**flight.meta.extra, "faults": spec.to_dict()}
    return Flight(data=d, meta=replace(flight.meta, extra=extra), path=flight.path)


def stuck_from_start_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Caught (any alarm), refused, or absorbed (neither) among stuck-from-start flights."""
    n = len(rows)
    caught = sum(bool(r["detected"]) for r in rows)
    refused = sum(r["cal_state"] == REFUSED for r in rows)
    either = sum(bool(r["detected"]) or r["cal_state"] == REFUSED for r in rows)
    delays = [r["delay_s"] for r in rows if r["detected"] and r["delay_s"] is not None]
    return {"flights": n, "caught": caught, "refused": refused, "caught_or_refused": either,
            "rate": either / n if n else None,
            "absorbed": [r["flight_id"] for r in rows
                         if not r["detected"] and r["cal_state"] != REFUSED],
            "delay_max_s": max(delays) if delays else None,
            "target": {"rate": 1.0, "met": bool(n) and either == n}}


__all__ = ["FROZEN_ON_ALARM", "CalibratedSensor", "cal_state", "score_columns",
           "stuck_from_start", "stuck_from_start_summary", "window_alarm"]
