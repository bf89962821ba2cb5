"""Campaign statistics of the monitor: detection rates, delays, false alarms, targets."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..flightgen.faults import FAULT_KINDS, SIZE_UNITS
from .detector import FAULT_CLASSES

#: Size bins (absolute value, in the kind's unit) for the detection rate per size.
SIZE_BINS: dict[str, tuple[float, ...]] = {
    "deg": (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, math.inf),
    "deg/s": (0.0, 0.25, 0.5, 1.0, 2.0, 4.0, math.inf),
    "s": (0.0, 0.1, 0.25, 0.5, 1.0, math.inf),
}

#: The issue's targets: (kind, minimum size, size column, delay limit s, required rate).
TARGETS = {
    "stuck_2deg_within_1s": ("stuck", 2.0, "stuck_offset_true_deg", 1.0, 0.99),
    "drift_1dps_within_2s": ("drift", 1.0, "fault_size", 2.0, 0.99),
}


def _num(col: pd.Series) -> pd.Series:
    """A numeric column (None for flights the quantity does not apply to becomes NaN)."""
    return pd.to_numeric(col, errors="coerce").astype(float)


def delay_stats(delays: pd.Series) -> dict[str, float | None]:
    d = pd.to_numeric(delays, errors="coerce").dropna().to_numpy(dtype=float)
    if d.size == 0:
        return {"n": 0, "mean_s": None, "median_s": None, "p90_s": None, "p99_s": None,
                "max_s": None}
    return {
        "n": int(d.size),
        "mean_s": float(d.mean()),
        "median_s": float(np.median(d)),
        "p90_s": float(np.quantile(d, 0.9)),
        "p99_s": float(np.quantile(d, 0.99)),
        "max_s": float(d.max()),
    }


def _detector_cols(prefix: str) -> tuple[str, str, str]:
    return (f"{prefix}detected", f"{prefix}delay_s", f"{prefix}false_alarms")


def detection_table(scores: pd.DataFrame, prefix: str = "") -> dict[str, Any]:
    """Per fault kind: rate, delays, classification, and the rate per size bin."""
    det, delay, _ = _detector_cols(prefix)
    out: dict[str, Any] = {}
    faulty = scores[scores["faulty"]]
    for kind in FAULT_KINDS:
        g = faulty[faulty["fault_kind"] == kind]
        if g.empty:
            continue
        size_col = "stuck_offset_true_deg" if kind == "stuck" else "fault_size"
        size = _num(g[size_col]).abs()
        edges = SIZE_BINS[SIZE_UNITS[kind]]
        bins = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            b = g[(size >= lo) & (size < hi)]
            if b.empty:
                continue
            bins.append({
                "size_min": lo,
                "size_max": None if math.isinf(hi) else hi,
                "n": int(len(b)),
                "rate": float(b[det].mean()),
                "median_delay_s": delay_stats(b[delay])["median_s"],
            })
        rec: dict[str, Any] = {
            "size_measure": "|stuck vane - true AoA| at onset" if kind == "stuck" else "|size|",
            "size_unit": SIZE_UNITS[kind],
            "n": int(len(g)),
            "detected": int(g[det].sum()),
            "rate": float(g[det].mean()),
            "delay": delay_stats(g[delay]),
            "by_size": bins,
        }
        if not prefix:
            got = g[g[det]]
            rec["class_correct_rate"] = (
                float(got["class_correct"].astype(bool).mean()) if len(got) else None
            )
            rec["classes"] = {c: int((got["fault_class"] == c).sum()) for c in FAULT_CLASSES}
        out[kind] = rec
    return out


def false_alarm_table(scores: pd.DataFrame, prefix: str = "") -> dict[str, Any]:
    """False alarms per flight hour on the fault-free flights, per turbulence level, and on the
    fault-free part (before onset) of the faulty flights."""
    _, _, fa = _detector_cols(prefix)
    out: dict[str, Any] = {}
    clean = scores[~scores["faulty"]]
    for turb, g in sorted(clean.groupby(clean["turbulence"].replace("", "unknown"))):
        out[str(turb)] = _fa_row(g, fa)
    if scores["faulty"].any():
        out["before_fault_onset"] = _fa_row(scores[scores["faulty"]], fa)
    return out


def _fa_row(g: pd.DataFrame, col: str) -> dict[str, Any]:
    hours = float(g["exposure_s"].sum()) / 3600.0
    n = int(g[col].sum())
    return {
        "flights": int(len(g)),
        "hours": hours,
        "false_alarms": n,
        "per_flight_hour": n / hours if hours > 0 else None,
        "flights_with_false_alarm": int((g[col] > 0).sum()),
        # a one-sided 95 % upper bound on the rate (Poisson; 3/T when none were seen)
        "upper95_per_flight_hour": _poisson_upper(n) / hours if hours > 0 else None,
    }


def _poisson_upper(n: int, conf: float = 0.95) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(conf, 2 * (n + 1)) / 2.0)


def target_table(scores: pd.DataFrame) -> dict[str, Any]:
    """The issue's pass/fail targets, for the monitor and the fixed threshold."""
    out: dict[str, Any] = {}
    for name, (kind, size_min, size_col, limit_s, rate_req) in TARGETS.items():
        g = scores[(scores["fault_kind"] == kind) & (_num(scores[size_col]).abs() >= size_min)]
        rec: dict[str, Any] = {"n": int(len(g)), "required_rate": rate_req}
        for label, prefix in (("monitor", ""), ("fixed_5p5deg", "fixed_")):
            det, delay, _ = _detector_cols(prefix)
            ok = g[det].astype(bool) & (_num(g[delay]) <= limit_s)
            rate = float(ok.mean()) if len(g) else None
            rec[label] = {"rate": rate, "met": bool(rate is not None and rate >= rate_req)}
        out[name] = rec
    light = scores[(~scores["faulty"]) & (scores["turbulence"] == "light")]
    out["no_false_alarm_light"] = {
        "flights": int(len(light)),
        "monitor": {"false_alarms": int(light["false_alarms"].sum()),
                    "met": bool(len(light) and light["false_alarms"].sum() == 0)},
        "fixed_5p5deg": {"false_alarms": int(light["fixed_false_alarms"].sum()),
                         "met": bool(len(light) and light["fixed_false_alarms"].sum() == 0)},
    }
    return out


def summarize(scores: pd.DataFrame) -> dict[str, Any]:
    """Everything ``summary.json`` reports about the flights' scores."""
    faulty = scores[scores["faulty"]]
    return {
        "flights": {
            "total": int(len(scores)),
            "faulty": int(len(faulty)),
            "fault_free": int(len(scores) - len(faulty)),
            "hours": float(scores["duration_s"].sum()) / 3600.0,
            "by_regime": {str(k): int(v) for k, v in scores["regime"].value_counts().items()},
        },
        "monitor": {
            "detection": detection_table(scores),
            "false_alarms": false_alarm_table(scores),
        },
        "fixed_threshold_5p5deg": {
            "detection": detection_table(scores, "fixed_"),
            "false_alarms": false_alarm_table(scores, "fixed_"),
        },
        "targets": target_table(scores) if len(scores) else {},
    }
