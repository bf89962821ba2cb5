"""The assessment as tables: ``summary.json``'s content and ``flights.parquet``'s rows.

Pure functions of an :class:`~aoa_vs.assess.assessment.Assessment` (no I/O).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from .assessment import (
    CAL_GOAL_MSE_DEG,
    CAL_GOAL_PSE_DEG,
    ESTIMATOR_LABELS,
    GOAL_MSE_DEG,
    GOAL_PSE_DEG,
    PAPER_PSE_DEG,
    VS,
    Assessment,
    typical_and_worst,
)
from .calibrated import (
    CAL_COLUMN,
    STATE_FROZEN_ON_ALARM,
    STATE_REFUSED,
    VS_AFTER,
    VS_CAL,
    flight_columns,
    has_entry_truth,
    weight_check_stats,
)
from .envelope import REPORT_FRACTION
from .inputs import DEFAULT_SPLITS, TARGETS
from .metrics import aggregate_metrics

SUMMARY_SCHEMA_VERSION = 1


def summary_rows(a: Assessment) -> list[dict[str, Any]]:
    """One row per (data set, regime, split, estimator), in a stable order."""
    rows = []
    for label in a.datasets:
        for regime in a.regimes:
            for split in DEFAULT_SPLITS + tuple(
                s for s in sorted({r.split for r in a.results}) if s not in DEFAULT_SPLITS
            ):
                sel = a.select(dataset=label, regime=regime, split=split)
                if not sel:
                    continue
                for est in a.estimators():
                    per = [r.metrics[est] for r in sel if est in r.metrics]
                    if not per:
                        continue
                    row = {
                        "dataset": label,
                        "regime": regime,
                        "split": split,
                        "estimator": est,
                        "label": ESTIMATOR_LABELS[est],
                    }
                    row.update(aggregate_metrics(per))
                    rows.append(row)
    return rows


def build_summary(a: Assessment) -> dict[str, Any]:
    rows = summary_rows(a)
    nested: dict[str, dict] = {}
    for row in rows:
        if row["estimator"] != VS:
            continue
        drop = ("dataset", "regime", "split", "estimator", "label")
        cell = {k: v for k, v in row.items() if k not in drop}
        sel = a.select(dataset=row["dataset"], regime=row["regime"], split=row["split"])
        typical, worst = typical_and_worst(sel)
        cell["typical_flight_id"] = typical.flight_id
        cell["worst_flight_id"] = worst.flight_id
        nested.setdefault(row["dataset"], {}).setdefault(row["regime"], {})[row["split"]] = cell
    goal = _goal_check(nested.get(a.main_label, {}), a.against)
    return {
        "schema_version": SUMMARY_SCHEMA_VERSION,
        "against": a.against,
        "target_column": a.target_column,
        "target_description": TARGETS[a.against][1],
        "error_definition": f"e[t] = {a.target_column}[t] - alpha_vs_deg[t] (eq. 4)",
        "metric_definitions": {
            "max_mean_abs_error_deg": "paper's MSE, eq. 21: max over flights of mean |e|",
            "max_peak_abs_error_deg": "paper's PSE, eq. 22: max over flights and time of |e|",
            "mean_nmse_pct": "mean over flights of eq. 5",
            "rms_error_deg": "RMS of e over all samples of all flights",
            "bias_deg": "mean of e over all samples of all flights",
        },
        "data": a.data,
        "main_dataset": a.main_label,
        "models": a.models,
        "envelope": envelope_summary(a),
        "regimes": nested.get(a.main_label, {}),
        "extra": {k: v for k, v in nested.items() if k != a.main_label},
        "estimators": {k: ESTIMATOR_LABELS[k] for k in a.estimators()},
        "rows": rows,
        "paper_pse_deg": PAPER_PSE_DEG,
        "goal": goal,
        **calibration_summary(a, rows),
        "notes": a.notes,
    }


def _goal_check(main: Mapping[str, Mapping], against: str) -> dict[str, Any]:
    per = {}
    for regime, splits in main.items():
        v = splits.get("validation")
        if v is None:
            continue
        per[regime] = {
            "max_peak_abs_error_deg": v["max_peak_abs_error_deg"],
            "max_mean_abs_error_deg": v["max_mean_abs_error_deg"],
            "meets_paper": v["max_peak_abs_error_deg"] <= PAPER_PSE_DEG,
            "meets_goal": v["max_peak_abs_error_deg"] <= GOAL_PSE_DEG
            and v["max_mean_abs_error_deg"] <= GOAL_MSE_DEG,
        }
    return {
        "pse_deg": GOAL_PSE_DEG,
        "mse_deg": GOAL_MSE_DEG,
        "measured_against": against,
        "applies": against == "true",
        "per_regime": per,
        "met": bool(per) and against == "true" and all(p["meets_goal"] for p in per.values()),
    }


def calibration_summary(a: Assessment, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """``calibration``, ``goal_calibrated`` and ``weight_check`` (``{}`` when no model has a
    calibration entry; ``weight_check`` only when the validation flights carry weight-entry
    truth, i.e. the campaign has a ``[weight_entry]`` table)."""
    regimes = [g for g in a.regimes
               if any(r.calibration is not None for r in a.select(regime=g))]
    if not regimes:
        return {}
    cal: dict[str, Any] = {}
    goal: dict[str, Any] = {}
    check: dict[str, Any] = {}
    for regime in regimes:
        sel = a.select(dataset=a.main_label, regime=regime, split="validation")
        runs = [r for r in sel if r.calibration is not None]
        states = [r.calibration.cal_state for r in runs]
        design = a.predictors[regime].calibration_["design"]
        cal[regime] = {
            "window_s": design["window_s"],
            "design": design,
            "validation_flights": len(runs),
            "calibrated": states.count("calibrated"),
            "refused": states.count(STATE_REFUSED),
            "frozen_on_alarm": states.count(STATE_FROZEN_ON_ALARM),
            "refused_flights": [{"flight_id": r.flight_id, "reason": r.calibration.state.reason}
                                for r in runs if r.calibration.cal_state == STATE_REFUSED],
        }
        row = {x["estimator"]: x for x in rows if x["dataset"] == a.main_label
               and x["regime"] == regime and x["split"] == "validation"}
        v, u = row.get(VS_CAL), row.get(VS_AFTER)
        goal[regime] = {
            "max_peak_abs_error_deg": v["max_peak_abs_error_deg"] if v else None,
            "max_mean_abs_error_deg": v["max_mean_abs_error_deg"] if v else None,
            "uncalibrated_max_peak_abs_error_deg": u["max_peak_abs_error_deg"] if u else None,
            "uncalibrated_max_mean_abs_error_deg": u["max_mean_abs_error_deg"] if u else None,
            "flights": v["n_flights"] if v else 0,
            "refused": cal[regime]["refused"],
            "meets_goal": bool(v) and v["max_peak_abs_error_deg"] <= CAL_GOAL_PSE_DEG
            and v["max_mean_abs_error_deg"] <= CAL_GOAL_MSE_DEG,
        }
        if any(has_entry_truth(r.flight) for r in runs):
            check[regime] = weight_check_stats(
                [flight_columns(r.calibration, r.weight_truth) for r in runs])
    out: dict[str, Any] = {
        "calibration": {
            "estimator": VS_CAL,
            "column": CAL_COLUMN,
            "definition": f"{CAL_COLUMN}: the calibrated estimate after the calibration froze; "
                          "NaN inside the window and over the whole flight when the "
                          "calibration was refused (the sensor then keeps the uncalibrated "
                          f"estimate); {VS_CAL} and {VS_AFTER} rows: the samples after the "
                          "freeze of the flights that were calibrated",
            "per_regime": cal,
        },
        "goal_calibrated": {
            "pse_deg": CAL_GOAL_PSE_DEG,
            "mse_deg": CAL_GOAL_MSE_DEG,
            "measured_against": a.against,
            "applies": a.against == "true",
            "per_regime": goal,
            "met": a.against == "true" and all(g["meets_goal"] for g in goal.values()),
        },
    }
    if check:
        out["weight_check"] = check
    return out


def envelope_summary(a: Assessment) -> dict[str, Any]:
    """Per regime: the training envelope and the flights more than 5 % outside it."""
    out: dict[str, Any] = {}
    for regime in a.regimes:
        env = a.envelopes.get(regime)
        if env is None:
            out[regime] = {"available": False}
            continue
        far = [r for r in a.results if r.regime == regime and r.envelope is not None
               and r.envelope.outside_frac > REPORT_FRACTION]
        out[regime] = {
            "available": True,
            **env.to_dict(),
            "report_fraction": REPORT_FRACTION,
            "flights_outside": [
                {"dataset": r.dataset, "split": r.split, "flight_id": r.flight_id,
                 "outside_frac": r.envelope.outside_frac, "signal": r.envelope.signal,
                 "excess_span": r.envelope.excess_span}
                for r in far
            ],
        }
    return out


def flights_table(a: Assessment) -> pd.DataFrame:
    """One row per assessed flight: identity, drawn conditions, flight statistics, metrics."""
    rows = []
    for r in a.results:
        row: dict[str, Any] = {
            "dataset": r.dataset,
            "regime": r.regime,
            "split": r.split,
            "flight_id": r.flight_id,
            "duration_s": float(r.time_s[-1] - r.time_s[0]),
        }
        for k, v in sorted(r.flight.meta.conditions.items()):
            if isinstance(v, int | float | str) and not isinstance(v, bool):
                row[k] = v
        for col, name in (("tas_kt", "tas_mean_kt"), ("qbar_psf", "qbar_mean_psf")):
            if col in r.flight.data.columns:
                row[name] = float(r.column(col).mean())
        row["alpha_true_mean_deg"] = float(r.column("alpha_true_deg").mean())
        for est, m in r.metrics.items():
            prefix = "" if est == VS else f"{est.replace('-', '_')}__"
            for k, v in m.as_dict().items():
                if k in ("n_samples", "alpha_min_deg", "alpha_max_deg") and est != VS:
                    continue
                row[prefix + k] = v
        e = r.envelope
        row["envelope_outside_frac"] = e.outside_frac if e is not None else None
        row["envelope_signal"] = e.signal if e is not None else None
        row["envelope_excess_span"] = e.excess_span if e is not None else None
        if r.calibration is not None:
            row.update(flight_columns(r.calibration, r.weight_truth or {}))
        rows.append(row)
    return pd.DataFrame(rows)


