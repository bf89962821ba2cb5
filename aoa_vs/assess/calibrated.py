"""The in-flight calibrated sensor in the assessment, and the gross-weight check's figures.

Pure functions (no I/O). :func:`calibrated_run` runs a model's calibration
(:func:`aoa_vs.calibration.calibrate_flight`, the same numbers as the on-board
:class:`~aoa_vs.calibration.Calibrator`) over one flight; ``validate`` scores the
calibrated sensor on the samples after the calibration froze only (estimator
:data:`VS_CAL`), and the uncalibrated one on the same samples (:data:`VS_AFTER`) for the
comparison. A refused calibration has no calibrated output at all: the column is NaN over the
whole flight (the sensor then puts out the uncalibrated estimate, which the ``fp-narx`` rows
already score), and the flight is counted as refused.

:func:`weight_check_stats` turns per-flight weight estimates and their truth into the
gross-weight check's figures (detection of entered weights off by >= 5 % within 30 s of the
window's start, delay, false flags on ordinary flights, RMS of the estimate against the truth);
``validate`` and ``examples/calibration_study.py`` share it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..calibration import (
    CALIBRATED,
    N_SUMS,
    REFUSED,
    AirframeRecord,
    CalibrationSpec,
    CalibrationState,
    airframe_update,
    calibrate_flight,
    weight_sensitivity,
)
from ..dataset import Flight
from ..flightgen.sensors import FMS_WEIGHT_COLUMN, TRUE_WEIGHT_COLUMN
from ..flightgen.weight_entry import MANIFEST_COLUMNS as WEIGHT_TRUTH_COLUMNS
from ..threads import blas_threads, requested_threads

VS_CAL = "fp-narx-cal"
VS_AFTER = "fp-narx-after-window"
#: Column of ``predictions/<regime>/<flight>.parquet``: NaN inside the window and on refusal.
CAL_COLUMN = "alpha_vs_cal_deg"
#: ``cal_state`` values.
STATE_CALIBRATED, STATE_REFUSED, STATE_FROZEN_ON_ALARM = (CALIBRATED, REFUSED,
                                                          "frozen-on-alarm")
#: The truth columns ``flights.parquet`` copies from the manifest's weight-entry record
#: (:mod:`aoa_vs.flightgen.weight_entry`): the drawn entry error and the entered weight's
#: whole error, in % of the true weight.
ENTRY_ERROR_COLUMN = WEIGHT_TRUTH_COLUMNS["error_pct"]
FMS_ERROR_COLUMN = WEIGHT_TRUTH_COLUMNS["fms_error_pct"]

#: The issue's gross-weight check (issue 11): entered weights off by >= 5 % flagged within
#: 30 s of the window's start; ordinary flights (no entry error, only the FMS's ~1 %) never.
GROSS_PCT = 5.0
FLAG_DELAY_S = 30.0
DETECTION_GOAL_PCT = 99.0
WEIGHT_RMS_GOAL_PCT = 0.3


@dataclass(frozen=True)
class CalibratedRun:
    """One flight's calibration: the calibrated estimate over the whole flight (NaN up to and
    including the freeze sample, and everywhere after a refusal) and the frozen state."""

    estimate_deg: np.ndarray
    state: CalibrationState
    window_sums: tuple[float, ...] = (0.0,) * N_SUMS

    @property
    def cal_state(self) -> str:
        """``calibrated``, ``refused`` or ``frozen-on-alarm`` (calibrated, frozen early)."""
        st = self.state
        if st.status == CALIBRATED and st.frozen_by == "monitor alarm":
            return STATE_FROZEN_ON_ALARM
        return st.status


@dataclass(frozen=True)
class CalibrationInputs:
    """What the calibration reads of one flight, per sample over the whole flight: the
    model's estimate (NaN for its first ``max_lag_`` samples), its weight sensitivity, the
    vane, the pitch rate and the airspeed. Arrays only, so a chain of them travels to a
    worker cheaply (:func:`calibrate_airframe`)."""

    estimate: np.ndarray
    sensitivity: np.ndarray
    vane: np.ndarray
    q_dps: np.ndarray
    tas_kt: np.ndarray


def calibration_inputs(model: Any, flight: Flight, cal: CalibrationSpec, estimate: np.ndarray,
                       *, vane: np.ndarray | None = None,
                       sensitivity: np.ndarray | None = None) -> CalibrationInputs:
    """The :class:`CalibrationInputs` of ``model`` on ``flight`` (see :func:`calibrated_run`);
    ``sensitivity`` is the model's :func:`~aoa_vs.calibration.weight_sensitivity` on the
    flight when the caller has it already (two simulations fewer)."""
    d = cal.design
    data = flight.data
    y = np.asarray(estimate, dtype=float).copy()
    y[: model.max_lag_] = np.nan
    s = weight_sensitivity(model, flight, d.weight_column) if sensitivity is None \
        else sensitivity
    v = data[d.vane_column].to_numpy(dtype=float) if vane is None else np.asarray(vane, float)
    return CalibrationInputs(y, s, v, data[d.pitch_rate_column].to_numpy(dtype=float),
                             data[d.airspeed_column].to_numpy(dtype=float))


def run_calibration(cal: CalibrationSpec, x: CalibrationInputs, *,
                    alarm: np.ndarray | None = None,
                    airframe: AirframeRecord | None = None) -> CalibratedRun:
    """The calibration of one flight's :class:`CalibrationInputs` (see
    :func:`calibrated_run`)."""
    tr = calibrate_flight(cal, x.estimate, x.sensitivity, x.vane, x.q_dps, x.tas_kt, alarm,
                          airframe)
    out = tr.calibrated_deg if tr.final.status != REFUSED \
        else np.full(len(x.estimate), np.nan)
    return CalibratedRun(estimate_deg=out, state=tr.final, window_sums=tr.window_sums)


def calibrated_run(model: Any, flight: Flight, cal: CalibrationSpec, estimate: np.ndarray,
                   *, vane: np.ndarray | None = None, alarm: np.ndarray | None = None,
                   airframe: AirframeRecord | None = None,
                   sensitivity: np.ndarray | None = None) -> CalibratedRun:
    """The calibration of ``model``'s estimate on ``flight``.

    ``estimate`` is the model's free-run estimate over the flight's samples (NaN or anything
    for the first ``max_lag_``, which are not used); ``vane`` replaces the flight's vane
    (a study's injected fault); ``alarm`` is the monitor's alarm flag per sample;
    ``airframe`` the record of the flight's airframe over its earlier flights
    (:func:`aoa_vs.calibration.airframe_update` takes the run's state and ``window_sums``);
    ``sensitivity`` the model's weight sensitivity on the flight, if already computed.
    """
    x = calibration_inputs(model, flight, cal, estimate, vane=vane, sensitivity=sensitivity)
    return run_calibration(cal, x, alarm=alarm, airframe=airframe)


def calibrate_airframe(cal: CalibrationSpec, flights: Sequence[CalibrationInputs]
                       ) -> list[CalibratedRun]:
    """The flights of one airframe in their order, as on board: each calibrated with the
    record its earlier flights left (:func:`aoa_vs.calibration.airframe_update`); the first
    starts from no record. A pure function of arrays (a task of an executor, under the BLAS
    limit every per-flight task runs under: :mod:`aoa_vs.threads`)."""
    runs: list[CalibratedRun] = []
    record = None
    with blas_threads(requested_threads()):
        for x in flights:
            run = run_calibration(cal, x, airframe=record)
            record = airframe_update(cal, record, run.state, run.window_sums)
            runs.append(run)
    return runs


def weight_truth(flight: Flight) -> dict[str, float | None]:
    """The flight's weight-entry truth: the manifest's record where the campaign has one, else
    the entered weight's whole error from the logged weights (None without them)."""
    rec = flight.meta.extra.get("weight_entry")
    out: dict[str, float | None] = {ENTRY_ERROR_COLUMN: None, FMS_ERROR_COLUMN: None}
    if isinstance(rec, Mapping):
        out[ENTRY_ERROR_COLUMN] = _num(rec.get("error_pct"))
        out[FMS_ERROR_COLUMN] = _num(rec.get("fms_error_pct"))
    cols = flight.data.columns
    if out[FMS_ERROR_COLUMN] is None and FMS_WEIGHT_COLUMN in cols and TRUE_WEIGHT_COLUMN in cols:
        # arrays, not Series: the same quotients at a fraction of pandas' cost per flight
        ratio = (flight.data[FMS_WEIGHT_COLUMN].to_numpy(dtype=float)
                 / flight.data[TRUE_WEIGHT_COLUMN].to_numpy(dtype=float))
        out[FMS_ERROR_COLUMN] = 100.0 * (float(np.median(ratio)) - 1.0)
    return out


def has_entry_truth(flight: Flight) -> bool:
    """Does the flight come from a campaign with a ``[weight_entry]`` table?"""
    return isinstance(flight.meta.extra.get("weight_entry"), Mapping)


def _num(x: Any) -> float | None:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else None


def flight_columns(run: CalibratedRun, truth: Mapping[str, float | None]) -> dict[str, Any]:
    """The calibration's columns of a ``flights.parquet`` row (estimate next to the truth).

    ``cal_window_s`` is the time of the freeze from the sensor's start (the window's length,
    shorter on an alarm or the stop rule); weight errors in % of the true weight; the weight
    flag's time from the window's start.
    """
    st = run.state
    return {
        "cal_state": run.cal_state,
        "cal_reason": st.reason,
        "cal_window_s": st.time_s,
        "cal_weight_error_pct": 100.0 * st.weight_error,
        "cal_weight_error_std_pct": 100.0 * st.weight_error_std,
        "cal_offset_deg": st.offset_deg,
        "cal_slope": st.slope,
        "cal_vane_offset_deg": st.vane_offset_deg,
        "cal_p_entry": st.p_entry,
        "cal_p_vane": st.p_vane,
        "cal_residual_rms_deg": st.residual_rms_deg,
        "cal_weight_flag": bool(st.weight_flag),
        "cal_weight_flag_time_s": st.weight_flag_time_s if st.weight_flag else math.nan,
        "cal_weight_flag_error_pct": 100.0 * st.weight_flag_error if st.weight_flag
        else math.nan,
        ENTRY_ERROR_COLUMN: truth.get(ENTRY_ERROR_COLUMN),
        FMS_ERROR_COLUMN: truth.get(FMS_ERROR_COLUMN),
    }


# ----------------------------------------------------------------------------- weight check


def _rms(x: Sequence[float]) -> float:
    a = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(a * a))) if a.size else math.nan


def weight_check_stats(rows: Sequence[Mapping[str, Any]], *, gross_pct: float = GROSS_PCT,
                       delay_s: float = FLAG_DELAY_S) -> dict[str, Any]:
    """The gross-weight check's figures from per-flight rows of :func:`flight_columns`.

    * gross flights: the entered weight's whole error ``|weight_fms_error_pct| >= gross_pct``;
      flagged within ``delay_s`` of the window's start, the delay, the flagged error's RMS
      against the truth;
    * ordinary flights: no entry error (``weight_entry_error_pct == 0``, or no entry-error
      record: a campaign without a ``[weight_entry]`` table): only the FMS's own ~1 % error;
      a flag there is a false flag;
    * the weight-error estimate's RMS against the truth over the flights whose calibration
      was not refused (% of the weight); refusals counted per group.
    """
    def truth(r):
        return r.get(FMS_ERROR_COLUMN)

    known = [r for r in rows if truth(r) is not None and np.isfinite(truth(r))]
    gross = [r for r in known if abs(truth(r)) >= gross_pct]
    ordinary = [r for r in known if r.get(ENTRY_ERROR_COLUMN) in (0.0, None)]
    within = [r for r in gross if r["cal_weight_flag"] and r["cal_weight_flag_time_s"] <= delay_s]
    delays = [float(r["cal_weight_flag_time_s"]) for r in within]
    used = [r for r in known if r["cal_state"] != REFUSED]
    err = [r["cal_weight_error_pct"] - truth(r) for r in used]
    err_ord = [r["cal_weight_error_pct"] - truth(r) for r in ordinary if r["cal_state"] != REFUSED]
    return {
        "flights": len(known),
        "gross_pct": gross_pct,
        "delay_limit_s": delay_s,
        "gross_flights": len(gross),
        "gross_flagged_within": len(within),
        "detected_pct": 100.0 * len(within) / len(gross) if gross else None,
        "delay_median_s": float(np.median(delays)) if delays else None,
        "delay_max_s": float(max(delays)) if delays else None,
        "flag_error_rms_pct": _rms([r["cal_weight_flag_error_pct"] - truth(r) for r in within])
        if within else None,
        "gross_refused": sum(r["cal_state"] == REFUSED for r in gross),
        "ordinary_flights": len(ordinary),
        "false_flags": sum(bool(r["cal_weight_flag"]) for r in ordinary),
        "ordinary_refused": sum(r["cal_state"] == REFUSED for r in ordinary),
        "weight_rms_pct": _rms(err) if err else None,
        "weight_rms_flights": len(err),
        "weight_rms_ordinary_pct": _rms(err_ord) if err_ord else None,
        "goals": {"detected_pct": DETECTION_GOAL_PCT, "false_flags": 0,
                  "weight_rms_pct": WEIGHT_RMS_GOAL_PCT},
    }
