"""The assessment as tables: ``summary.json``'s content and ``flights.parquet``'s rows.

Pure functions of an :class:`~aoa_vs.assess.assessment.Assessment` (no I/O).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from .assessment import (
    ESTIMATOR_LABELS,
    GOAL_MSE_DEG,
    GOAL_PSE_DEG,
    PAPER_PSE_DEG,
    VS,
    Assessment,
    typical_and_worst,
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
        rows.append(row)
    return pd.DataFrame(rows)


