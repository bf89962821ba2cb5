"""What limits a virtual sensor's error: diagnostics on the validation flights.

Pure functions of an :class:`~aoa_vs.assess.assessment.Assessment` (no I/O): the noise-free-input
rerun, the error with one input at a time made noise-free, the per-flight bias and its trend
with gross weight, the error RMS by frequency band and where the peak error sits.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .assessment import GOAL_PSE_DEG, VS, VS_NOISE_FREE, Assessment, noise_free_view
from .baselines import FMS_WEIGHT_COLUMN, WEIGHT_COLUMN
from .metrics import band_rms


def diagnostics(a: Assessment) -> dict[str, Any]:
    """What limits the error, per regime, on the main data set's validation flights.

    - the noise-free-input rerun (sensor noise share of the error);
    - the per-flight bias spread and its trend with gross weight (weight unknown to the sensor)
      and with the FMS weight's error (the weight the sensor was given);
    - the error RMS in frequency bands (slow bias vs. turbulence-band and high-frequency error);
    - where the peak error sits (AoA, airspeed, time) on the worst flight.
    """
    out: dict[str, Any] = {}
    bands = [(0.0, 0.1), (0.1, 0.5), (0.5, 2.0), (2.0, 1e9)]
    for regime in a.regimes:
        sel = a.select(dataset=a.main_label, regime=regime, split="validation")
        if not sel:
            continue
        d: dict[str, Any] = {}
        vs = [r.metrics[VS] for r in sel]
        if all(VS_NOISE_FREE in r.metrics for r in sel):
            nf = [r.metrics[VS_NOISE_FREE] for r in sel]
            d["noise_free_inputs"] = {
                "max_mean_abs_error_deg": max(m.mean_abs_error_deg for m in nf),
                "max_peak_abs_error_deg": max(m.peak_abs_error_deg for m in nf),
            }
        bias = np.array([m.bias_deg for m in vs])
        d["flight_bias_deg"] = {"min": float(bias.min()), "max": float(bias.max()),
                                "std": float(bias.std())}
        w = [r.flight.meta.conditions.get("gross_weight_lbs") for r in sel]
        if all(isinstance(x, int | float) for x in w) and np.ptp(w) > 0 and bias.std() > 0:
            w = np.asarray(w, float)
            slope, icpt = np.polyfit(w / 1000.0, bias, 1)
            resid = bias - (slope * w / 1000.0 + icpt)
            d["bias_vs_weight"] = {
                "slope_deg_per_klbs": float(slope),
                "correlation": float(np.corrcoef(w, bias)[0, 1]),
                "bias_std_after_weight_trend_deg": float(resid.std()),
            }
        fms = fms_weight_error_pct(sel)
        if fms is not None and np.ptp(fms) > 0 and bias.std() > 0:
            slope, icpt = np.polyfit(fms, bias, 1)
            d["bias_vs_fms_weight_error"] = {
                "slope_deg_per_pct": float(slope),
                "correlation": float(np.corrcoef(fms, bias)[0, 1]),
                "bias_std_after_trend_deg": float((bias - slope * fms - icpt).std()),
                "fms_weight_error_pct": {"min": float(fms.min()), "max": float(fms.max())},
            }
        rate = sel[0].flight.meta.sample_rate_hz
        per = np.array([band_rms(r.error(), rate, bands) for r in sel])
        names = [f"{lo:g}-{hi:g} Hz" if hi < 1e8 else f">{lo:g} Hz" for lo, hi in bands]
        d["error_rms_by_band_deg"] = {
            n: float(np.sqrt(np.mean(per[:, i] ** 2))) for i, n in enumerate(names)
        }
        worst = max(sel, key=lambda r: r.metrics[VS].peak_abs_error_deg)
        k = int(np.argmax(np.abs(worst.error())))
        d["worst_flight"] = {
            "flight_id": worst.flight_id,
            "peak_abs_error_deg": worst.metrics[VS].peak_abs_error_deg,
            "at_time_s": float(worst.time_s[k]),
            "alpha_true_deg": float(worst.column("alpha_true_deg")[k]),
            "tas_kt": float(worst.column("tas_kt")[k]) if "tas_kt" in worst.flight.data else None,
            "conditions": {k2: v for k2, v in worst.flight.meta.conditions.items()
                           if isinstance(v, int | float | str)},
        }
        d["one_input_noise_free"] = one_input_noise_free(a, regime, sel)
        peaks = np.array([m.peak_abs_error_deg for m in vs])
        d["flights_over_goal_pse"] = int((peaks > GOAL_PSE_DEG).sum())
        out[regime] = d
    return out


def fms_weight_error_pct(sel) -> np.ndarray | None:
    """Per-flight FMS gross-weight error in % of the true weight; None without both columns."""
    cols = (FMS_WEIGHT_COLUMN, WEIGHT_COLUMN)
    if not all(c in r.flight.data.columns for r in sel for c in cols):
        return None
    return np.array([100.0 * float(np.mean(r.column(FMS_WEIGHT_COLUMN) / r.column(WEIGHT_COLUMN))
                                   - 1.0) for r in sel])


def one_input_noise_free(a: Assessment, regime: str, sel) -> dict[str, dict[str, float]]:
    """MSE/PSE with one measured input at a time replaced by its noise-free value.

    Tells which sensor's errors (bias, noise, lag, quantisation) limit the virtual sensor.
    """
    model = a.predictors.get(regime)
    if model is None:
        return {}
    out = {}
    for col in model.required_columns_:
        if col == model.target_:
            continue
        views = [noise_free_view(r.flight, [col], model) for r in sel]
        if any(v is None for v in views):
            continue
        mae, peak = [], []
        for r, v in zip(sel, views, strict=True):
            e = r.target - np.asarray(model.simulate(v))[r.start - model.max_lag_:]
            mae.append(float(np.mean(np.abs(e))))
            peak.append(float(np.max(np.abs(e))))
        out[col] = {"max_mean_abs_error_deg": max(mae), "max_peak_abs_error_deg": max(peak)}
    return out


def _f(v: float | None, nd: int = 3) -> str:
    return "-" if v is None or not np.isfinite(v) else f"{v:.{nd}f}"


def limit_tables(diag: dict[str, Any]) -> list[tuple[str, list[str], list[list[str]]]]:
    """The diagnostics as (title, headers, rows of text) tables for the markdown and HTML."""
    tables = []
    if diag:
        rows = []
        for regime, d in diag.items():
            nf, bw, fb, w = (d.get("noise_free_inputs"), d.get("bias_vs_weight"),
                             d["flight_bias_deg"], d["worst_flight"])
            be = d.get("bias_vs_fms_weight_error")
            rows.append([
                regime,
                f"{_f(nf['max_mean_abs_error_deg'])} / {_f(nf['max_peak_abs_error_deg'])}"
                if nf else "-",
                f"{fb['min']:+.3f} .. {fb['max']:+.3f}",
                f"{bw['slope_deg_per_klbs']:+.4f}, {bw['correlation']:+.2f}" if bw else "-",
                f"{be['slope_deg_per_pct']:+.3f}, {be['correlation']:+.2f}" if be else "-",
                ", ".join(f"{k} {v:.3f}" for k, v in d["error_rms_by_band_deg"].items()),
                f"{w['flight_id']}: {w['peak_abs_error_deg']:.3f} at t={w['at_time_s']:.1f} s, "
                f"AoA {w['alpha_true_deg']:.1f} deg",
            ])
        tables.append(("What limits the error (validation flights)",
                       ["regime", "noise-free inputs MSE / PSE", "flight bias range",
                        "bias vs weight (deg/klbs, r)",
                        "bias vs FMS weight error (deg per %, r)", "error RMS by band",
                        "worst flight"],
                       rows))
    sens = {r: d["one_input_noise_free"] for r, d in diag.items() if d.get("one_input_noise_free")}
    if sens:
        cols = list(dict.fromkeys(c for v in sens.values() for c in v))
        rows = [[regime] + [f"{_f(v[c]['max_mean_abs_error_deg'])} / "
                            f"{_f(v[c]['max_peak_abs_error_deg'])}" if c in v else "-"
                            for c in cols] for regime, v in sens.items()]
        tables.append(("Validation max MSE / PSE with ONE input made noise-free (which sensor "
                       "limits the error)", ["regime", *cols], rows))
    return tables
