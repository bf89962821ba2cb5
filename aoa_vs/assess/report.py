"""The report's figures (PNG files) and its self-contained HTML page (images as data URIs)."""

from __future__ import annotations

import base64
import html
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..flightgen.sensors import true_name
from ..threads import blas_threads, requested_threads
from . import figures as fg
from .assessment import (
    ESTIMATOR_LABELS,
    GOAL_MSE_DEG,
    GOAL_PSE_DEG,
    PAPER_PSE_DEG,
    VS,
    Assessment,
    typical_and_worst,
)
from .calibrated import FMS_ERROR_COLUMN, VS_AFTER, VS_CAL
from .diagnostics import limit_tables
from .summary import flights_table

if TYPE_CHECKING:
    import pandas as pd


def _figure_split(a: Assessment, regime: str) -> str | None:
    splits = {r.split for r in a.select(dataset=a.main_label, regime=regime)}
    for s in ("validation", "estimation", "structure"):
        if s in splits:
            return s
    return None


def _desc(r) -> str:
    c = r.flight.meta.conditions
    parts = []
    for keys, fmt in ((("gross_weight_lbs",), "W {:.0f} lbs"), (("kcas_kt", "kcas"), "{:.0f} KCAS"),
                      (("altitude_ft",), "{:.0f} ft")):
        for key in keys:
            if isinstance(c.get(key), int | float) and not isinstance(c.get(key), bool):
                parts.append(fmt.format(c[key]))
                break
    return ", ".join(parts)


def write_figures(a: Assessment, summary: Mapping[str, Any], out: Path,
                  executor: Any = None, *, flights: pd.DataFrame | None = None
                  ) -> dict[str, str]:
    """Draw every figure into ``out``; return {file name: caption} in display order.

    Each figure is a pure function of arrays (:mod:`.figures`), drawn and saved by
    :func:`render_figure`; ``executor`` (``concurrent.futures``-style) draws them side by
    side, with the same bytes. ``flights``: :func:`~.summary.flights_table` of ``a`` if the
    caller has it.
    """
    made: dict[str, str] = {}
    jobs: list[tuple[Any, tuple, dict, Path]] = []
    target = a.target_column
    later = _Deferred()

    def save(fig: tuple[Any, tuple, dict], name: str, caption: str) -> None:
        jobs.append((*fig, out / name))
        made[name] = caption

    main = summary["regimes"]
    save(
        later.summary_bars(
            main,
            title=f"Virtual-sensor accuracy per regime (errors vs {fg._target_label(target)})",
            paper_pse_deg=PAPER_PSE_DEG,
            goal_pse_deg=GOAL_PSE_DEG if a.against == "true" else None,
            goal_mse_deg=GOAL_MSE_DEG if a.against == "true" else None,
        ),
        "summary_bars.png",
        "Figure 6 analogue: maximum mean |e| (MSE, eq. 21) and maximum peak |e| (PSE, eq. 22) "
        "over the estimation and validation flights of each regime.",
    )
    for regime in a.regimes:
        split = _figure_split(a, regime)
        if split is None:
            continue
        sel = a.select(dataset=a.main_label, regime=regime, split=split)
        typical, worst = typical_and_worst(sel)
        t = typical.time_s
        save(
            later.aoa_history(t, typical.column("alpha_true_deg"), typical.column("alpha_vane_deg"),
                           title=f"{regime}: AoA of typical {split} flight {typical.flight_id} "
                                 f"({_desc(typical)})"),
            f"aoa_{regime}.png",
            f"Figure 2 analogue ({regime}): true and vane AoA of a typical {split} flight.",
        )
        inputs = [c for c in a.models[regime]["required_columns"] if c in typical.flight.data]
        save(
            later.input_histories(
                t, {c: typical.column(c) for c in inputs},
                truth={c: typical.column(true_name(c)) for c in inputs
                       if true_name(c) in typical.flight.data},
                title=f"{regime}: virtual-sensor inputs, flight {typical.flight_id}",
            ),
            f"inputs_{regime}.png",
            f"Figure 3 analogue ({regime}): the virtual-sensor inputs of the same flight "
            "(measured, and true where the log has it).",
        )
        for kind, r in (("typical", typical), ("worst", worst)):
            save(
                later.vs_performance(
                    r.time_s, r.target, r.estimates[VS], target_column=target,
                    title=f"{regime}: {kind} {split} flight {r.flight_id} ({_desc(r)})",
                ),
                f"vs_{kind}_{regime}.png",
                f"Figures 4/5 analogue ({regime}, {kind} {split} flight: "
                + ("median mean |e|" if kind == "typical" else "largest peak |e|")
                + "): (a) detail, (b) complete flight, (c) simulation error.",
            )
    ests = [e for e in a.estimators() if e != VS]
    if ests:
        vals = {
            e: {row["regime"]: row for row in summary["rows"]
                if row["estimator"] == e and row["split"] == "validation"
                and row["dataset"] == a.main_label}
            for e in [VS, *ests]
        }
        vals = {e: v for e, v in vals.items() if v}
        if len(vals) > 1:
            save(
                later.estimator_bars(vals, ESTIMATOR_LABELS,
                                  title="Validation flights: virtual sensor against baselines"),
                "estimators.png",
                "What each step buys: validation max MSE and PSE of the FP-NARX virtual sensor, "
                "the baselines fitted on the same flights, and the vane itself (log scale).",
            )
    val = [r for r in a.select(dataset=a.main_label) if r.split == _figure_split(a, r.regime)]
    by_regime = {reg: [r for r in val if r.regime == reg] for reg in a.regimes}
    by_regime = {k: v for k, v in by_regime.items() if v}
    if by_regime:
        def cat(rs, col):
            return np.concatenate([r.column(col) for r in rs])

        def err(rs):
            return np.concatenate([r.error() for r in rs])

        save(
            later.error_vs({k: (cat(v, "alpha_true_deg"), err(v)) for k, v in by_regime.items()},
                        xlabel="true AoA [deg]", title="Simulation error against AoA"),
            "error_vs_alpha.png",
            "|e| binned by true AoA (mean, 95th percentile, maximum; grey: samples per bin).",
        )
        if all("tas_kt" in v[0].flight.data for v in by_regime.values()):
            trained = {k: (env.low[env.signals.index("tas_kt")],
                           env.high[env.signals.index("tas_kt")])
                       for k in by_regime if (env := a.envelopes.get(k)) is not None
                       and "tas_kt" in env.signals}
            save(
                later.error_vs({k: (cat(v, "tas_kt"), err(v)) for k, v in by_regime.items()},
                            xlabel="true airspeed (measured) [kt]",
                            title="Simulation error against airspeed", training_range=trained),
                "error_vs_airspeed.png",
                "|e| binned by true airspeed"
                + ("; green: the training envelope's airspeed range (0.1-99.9 percentiles of "
                   "the estimation flights)." if trained else "."),
            )
        save(
            later.error_distribution({k: err(v) for k, v in by_regime.items()},
                                  title="Distribution of the simulation error"),
            "error_distribution.png",
            "Histogram of e (log density) with the Gaussian of the same mean and standard "
            "deviation: heavy tails mean the peak error is set by rare events.",
        )
        pts = {
            k: (np.array([r.flight.meta.conditions["gross_weight_lbs"] for r in v], float),
                np.array([r.metrics[VS].bias_deg for r in v]))
            for k, v in by_regime.items()
            if all(isinstance(r.flight.meta.conditions.get("gross_weight_lbs"), int | float)
                   for r in v)
        }
        if pts:
            save(
                later.bias_vs_condition(pts, xlabel="gross weight [lbs]",
                                     title="Per-flight bias against gross weight"),
                "bias_vs_weight.png",
                "Mean error of each flight against its gross weight: a trend means the sensor "
                "lacks weight information.",
            )
    if summary["extra"]:
        vals = {a.main_label: {r: s["validation"] for r, s in main.items() if "validation" in s}}
        for label, regs in summary["extra"].items():
            vals[label] = {r: s["validation"] for r, s in regs.items() if "validation" in s}
        save(
            later.dataset_bars(vals, title="Validation flights per data set (models trained on "
                                        f"{a.main_label})",
                            goal_pse_deg=GOAL_PSE_DEG if a.against == "true" else None,
                            goal_mse_deg=GOAL_MSE_DEG if a.against == "true" else None),
            "datasets.png",
            "The same models on other data sets (e.g. moderate and severe turbulence).",
        )
    for fig, name, caption in calibration_figures(a, summary, later, flights):
        save(fig, name, caption)
    mapper = executor.map if executor is not None else map
    for _ in mapper(render_figure, *zip(*jobs, strict=True)) if jobs else ():
        pass
    return made


def calibration_figures(a: Assessment, summary: Mapping[str, Any], later: Any,
                        flights: pd.DataFrame | None = None) -> list[tuple[Any, str, str]]:
    """The gross-weight check's figure (to draw later), when the summary has a
    ``weight_check``: [(figure, file name, caption)]."""
    check = summary.get("weight_check")
    if not check:
        return []
    ft = _flights(a, flights)
    ft = ft[(ft["dataset"] == a.main_label) & (ft["split"] == "validation")
            & ft[FMS_ERROR_COLUMN].notna()]
    pts = {r: (g[FMS_ERROR_COLUMN].to_numpy(float), g["cal_weight_error_pct"].to_numpy(float),
               g["cal_weight_flag"].to_numpy(bool))
           for r, g in ft.groupby("regime", sort=False) if r in check}
    design = next(iter(summary["calibration"]["per_regime"].values()))["design"]
    gross = next(iter(check.values()))["gross_pct"]
    fig = later.weight_check(pts, flag_pct=100 * design["flag_error"], gross_pct=gross,
                             title="Gross-weight check: estimated against true error")
    return [(fig, "weight_check.png",
             "The calibration's estimate of the entered weight's error against the truth, per "
             f"validation flight (filled: flagged; dotted: the flag level, dashed: the "
             f"{gross:g} % of a gross error; refused flights keep their last estimate).")]


class _Deferred:
    """``later.aoa_history(...)`` -> (fg.aoa_history, args, kwargs): a figure to draw later."""

    def __getattr__(self, name: str):  # noqa: ANN204
        builder = getattr(fg, name)
        return lambda *args, **kwargs: (builder, args, kwargs)


def render_figure(builder: Any, args: tuple, kwargs: dict, path: Path) -> None:
    """Draw one figure of :mod:`.figures` and save it (a task of an executor, under the BLAS
    limit every per-flight task runs under: :mod:`aoa_vs.threads`)."""
    with blas_threads(requested_threads()):
        fg.save_png(builder(*args, **kwargs), path)


# ----------------------------------------------------------------------------- HTML

_CSS = """
body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1150px;color:#222}
table{border-collapse:collapse;margin:0.6em 0 1.4em;font-size:0.92em}
th,td{border:1px solid #ccc;padding:3px 8px;text-align:right}
th{background:#f0f0f0} td.l,th.l{text-align:left}
.ok{color:#176b1a;font-weight:bold} .bad{color:#a11;font-weight:bold}
figure{margin:1.2em 0} figcaption{font-size:0.9em;color:#444} img{max-width:100%}
code{background:#f4f4f4;padding:0 3px}
"""


def _f(v: Any, nd: int = 3) -> str:
    if isinstance(v, float):
        return "n/a" if not np.isfinite(v) else f"{v:.{nd}f}"
    return html.escape(str(v))


def _table(headers: list[str], rows: list[list[Any]], left: int = 1) -> str:
    head = "".join(f"<th class='l'>{html.escape(h)}</th>" if i < left else
                   f"<th>{html.escape(h)}</th>" for i, h in enumerate(headers))
    body = []
    for row in rows:
        cells = "".join(
            f"<td class='l'>{c}</td>" if i < left else f"<td>{c}</td>" for i, c in enumerate(row)
        )
        body.append(f"<tr>{cells}</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _metric_rows(rows, keys) -> list[list[str]]:
    return [[html.escape(str(r[k])) if k in ("dataset", "regime", "split", "label")
             else (_f(r[k], 2 if "alpha" in k or "nmse" in k else 3) if k != "n_flights"
                   else str(r[k])) for k in keys] for r in rows]


def page(a: Assessment, summary: Mapping[str, Any], pngs: Mapping[str, str], out: Path,
         flights: pd.DataFrame | None = None) -> str:
    tl = summary["target_description"]
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        "<title>AoA virtual sensor assessment</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>AoA virtual sensor: assessment report</h1>",
        f"<p>Errors are measured against the <b>{html.escape(tl)}</b> "
        f"(<code>{html.escape(summary['error_definition'])}</code>). "
        "MSE is the paper's <i>mean (absolute) simulation error</i> (eq. 21), "
        "max over flights of mean |e|; PSE the peak simulation error (eq. 22), max over flights "
        "and time of |e|. All errors in degrees.</p>",
    ]
    data = ", ".join(f"{html.escape(k)}: <code>{html.escape(v)}</code>"
                     for k, v in summary["data"].items())
    parts.append(f"<p>Data: {data}.</p>")
    mrows = [[html.escape(r), html.escape(str(m["target"])), str(m["n_terms"]),
              str(m["n_parameters"]), str(m["max_lag"]), str(m["n_training_flights"]),
              html.escape(", ".join(m["required_columns"]))]
             for r, m in summary["models"].items()]
    parts.append("<h2>Models</h2>")
    parts.append(_table(["regime", "fitted to", "terms", "parameters", "max lag",
                         "training flights", "inputs"], mrows, left=2))

    keys = ["regime", "split", "n_flights", "max_mean_abs_error_deg", "max_peak_abs_error_deg",
            "mean_nmse_pct", "rms_error_deg", "bias_deg", "alpha_min_deg", "alpha_max_deg",
            "alpha_range_deg"]
    heads = ["regime", "split", "flights", "max MSE", "max PSE", "mean NMSE %", "RMS", "bias",
             "AoA min", "AoA max", "AoA range"]
    main_rows = [r for r in summary["rows"]
                 if r["estimator"] == VS and r["dataset"] == summary["main_dataset"]]
    parts.append("<h2>Figure 6: virtual sensor accuracy</h2>")
    parts.append(_table(heads, _metric_rows(main_rows, keys), left=2))
    goal = summary["goal"]
    if goal["per_regime"]:
        grows = []
        for reg, g in goal["per_regime"].items():
            grows.append([
                html.escape(reg), _f(g["max_mean_abs_error_deg"]),
                _f(g["max_peak_abs_error_deg"]),
                _ok(g["meets_paper"]), _ok(g["meets_goal"]) if goal["applies"] else "n/a",
            ])
        parts.append(f"<p>Validation flights against the paper (PSE &le; {PAPER_PSE_DEG} deg) "
                     f"and our goal (PSE &le; {goal['pse_deg']} deg and MSE &le; "
                     f"{goal['mse_deg']} deg, against the true AoA):</p>")
        parts.append(_table(["regime", "max MSE", "max PSE", "paper bar", "goal"], grows))

    parts.extend(_calibration_section(summary))

    others = [r for r in summary["rows"] if r["dataset"] == summary["main_dataset"]
              and r["split"] == "validation"]
    if len({r["estimator"] for r in others}) > 1:
        parts.append("<h2>Baselines (validation flights, fitted on the same training flights)"
                     "</h2>")
        parts.append(_table(["regime", "estimator", "flights", "max MSE", "max PSE",
                             "mean NMSE %", "RMS", "bias"],
                            _metric_rows(others, ["regime", "label", "n_flights",
                                                  "max_mean_abs_error_deg",
                                                  "max_peak_abs_error_deg", "mean_nmse_pct",
                                                  "rms_error_deg", "bias_deg"]), left=2))
    extra = [r for r in summary["rows"] if r["dataset"] != summary["main_dataset"]
             and r["estimator"] == VS]
    if extra:
        parts.append("<h2>Other data sets (same models)</h2>")
        parts.append(_table(["data set", *heads],
                            _metric_rows(extra, ["dataset", *keys]), left=3))

    ft = _flights(a, flights)
    val = ft[(ft["dataset"] == summary["main_dataset"])]
    if len(val):
        worst = val.sort_values(["peak_abs_error_deg", "flight_id"], ascending=[False, True])
        cond = [c for c in ("gross_weight_lbs", "kcas_kt", "kcas", "altitude_ft", "cg_pct_mac")
                if c in worst.columns]
        cols = ["regime", "split", "flight_id", *cond, "mean_abs_error_deg",
                "peak_abs_error_deg", "bias_deg", "rms_error_deg", "envelope_outside_frac",
                "envelope_signal"]
        rows = [[_cell(row[c]) for c in cols] for _, row in worst.head(10).iterrows()]
        parts.append("<h2>The ten flights with the largest peak error</h2>")
        parts.append(_table(cols, rows, left=3))
        parts.append("<p><code>envelope_outside_frac</code>: share of the flight's samples with "
                     "a model input outside the training envelope (see below); "
                     "<code>envelope_signal</code>: the input most often outside.</p>")
    parts.extend(_envelope_section(summary.get("envelope", {})))

    for title, headers, rows in limit_tables(summary.get("diagnostics", {})):
        parts.append(f"<h2>{html.escape(title)}</h2>")
        parts.append(_table(headers, [[html.escape(c) for c in r] for r in rows]))

    for name, caption in pngs.items():
        data = base64.b64encode((out / name).read_bytes()).decode("ascii")
        parts.append(f"<figure><img alt='{html.escape(name)}' "
                     f"src='data:image/png;base64,{data}'>"
                     f"<figcaption>{html.escape(caption)} ({html.escape(name)})</figcaption>"
                     "</figure>")
    if summary["notes"]:
        parts.append("<h2>Notes</h2><ul>")
        parts.extend(f"<li>{html.escape(n)}</li>" for n in summary["notes"])
        parts.append("</ul>")
    parts.append("</body></html>\n")
    return "\n".join(parts)


def _calibration_section(summary: Mapping[str, Any]) -> list[str]:
    """Uncalibrated and calibrated side by side, the calibration's outcome, the goal check and
    the gross-weight check (nothing without a calibrated model)."""
    cal = summary.get("calibration")
    if not cal:
        return []
    main = summary["main_dataset"]
    parts = ["<h2>In-flight calibration (validation flights)</h2>",
             f"<p>{html.escape(cal['definition'])}. The calibration runs over the first "
             "seconds after the sensor starts (window below), then freezes; it refuses when "
             "the vane and the sensor disagree beyond the model's error.</p>"]
    rows = []
    for regime in cal["per_regime"]:
        by = {r["estimator"]: r for r in summary["rows"] if r["dataset"] == main
              and r["regime"] == regime and r["split"] == "validation"}
        for est, what in ((VS, "whole flight"), (VS_AFTER, "after the window"),
                          (VS_CAL, "after the window")):
            r = by.get(est)
            if r is None:
                continue
            rows.append([html.escape(regime), html.escape(ESTIMATOR_LABELS[est]),
                         html.escape(what), str(r["n_flights"]),
                         _f(r["max_mean_abs_error_deg"]), _f(r["max_peak_abs_error_deg"]),
                         _f(r["rms_error_deg"]), _f(r["bias_deg"])])
    parts.append(_table(["regime", "estimator", "samples", "flights", "max MSE", "max PSE",
                         "RMS", "bias"], rows, left=3))
    srows = [[html.escape(r), _f(c["window_s"], 1), str(c["validation_flights"]),
              str(c["calibrated"]), str(c["frozen_on_alarm"]), str(c["refused"]),
              html.escape("; ".join(f"{x['flight_id']}: {x['reason']}"
                                    for x in c["refused_flights"][:5]) or "-")]
             for r, c in cal["per_regime"].items()]
    parts.append(_table(["regime", "window (s)", "flights", "calibrated", "frozen on alarm",
                         "refused", "refusals (first 5)"], srows))
    goal = summary["goal_calibrated"]
    grows = [[html.escape(r), _f(g["max_mean_abs_error_deg"]), _f(g["max_peak_abs_error_deg"]),
              str(g["refused"]), _ok(g["meets_goal"]) if goal["applies"] else "n/a"]
             for r, g in goal["per_regime"].items()]
    parts.append(f"<p>The calibrated sensor's goal (issue 11): PSE &le; {goal['pse_deg']} deg "
                 f"and MSE &le; {goal['mse_deg']} deg on the samples after the window, against "
                 "the true AoA; refused flights are not in these figures (they keep the "
                 "uncalibrated sensor):</p>")
    parts.append(_table(["regime", "max MSE", "max PSE", "refused", "goal"], grows))
    check = summary.get("weight_check")
    if check:
        parts.append("<h2>Gross-weight check (validation flights with weight-entry truth)</h2>")
        crow = []
        for r, w in check.items():
            crow.append([html.escape(r), str(w["gross_flights"]),
                         "n/a" if w["detected_pct"] is None else f"{w['detected_pct']:.1f} %",
                         _f(w["delay_median_s"], 1), _f(w["delay_max_s"], 1),
                         _f(w["flag_error_rms_pct"], 2), str(w["ordinary_flights"]),
                         str(w["false_flags"]), _f(w["weight_rms_pct"], 2),
                         str(w["gross_refused"] + w["ordinary_refused"])])
        w0 = next(iter(check.values()))
        parts.append(f"<p>Entered weights off by {w0['gross_pct']:g} % or more must be flagged "
                     f"within {w0['delay_limit_s']:g} s of the window's start (goal "
                     f"{w0['goals']['detected_pct']:g} %), ordinary flights (no entry error, "
                     "the FMS's own ~1 %) never; the estimate's RMS against the truth over the "
                     f"flights not refused, in % of the weight (goal "
                     f"{w0['goals']['weight_rms_pct']:g} %).</p>")
        parts.append(_table(["regime", "gross errors", "flagged in time", "median delay (s)",
                             "max delay (s)", "flagged error RMS (%)", "ordinary flights",
                             "false flags", "estimate RMS (%)", "refused"], crow))
    return parts


def _cell(v: Any) -> str:
    if v is None or (isinstance(v, float) and np.isnan(v)):
        return "n/a"
    if isinstance(v, float) and np.isinf(v):
        return "inf"
    return _f(v, 3) if isinstance(v, float) else html.escape(str(v))


def _envelope_section(env: Mapping[str, Any]) -> list[str]:
    """Per regime: the training envelope's bounds and the flights mostly outside it."""
    if not env:
        return []
    parts = ["<h2>Training envelope</h2>",
             "<p>Per model input, the 0.1 and 99.9 percentiles of the estimation flights' "
             "samples; a sample is outside when beyond a bound by more than the margin. "
             "Outside the envelope the virtual sensor extrapolates.</p>"]
    for regime, e in env.items():
        if not e.get("available"):
            parts.append(f"<p>{html.escape(regime)}: not computed (the model's training "
                         "flights are not in the data set).</p>")
            continue
        rows = [[html.escape(s), _f(b["low"], 4), _f(b["high"], 4)]
                for s, b in e["signals"].items()]
        parts.append(f"<p>{html.escape(regime)}: {len(e['training_flights'])} estimation "
                     f"flight(s), margin {100 * e['margin_of_span']:g} % of the span.</p>")
        parts.append(_table(["input", "low", "high"], rows))
        far = e["flights_outside"]
        pct = f"{100 * e['report_fraction']:g} %"
        if not far:
            parts.append(f"<p>No {html.escape(regime)} flight is more than {pct} outside.</p>")
            continue
        frows = [[html.escape(f["dataset"]), html.escape(f["split"]),
                  html.escape(f["flight_id"]), _f(100 * f["outside_frac"], 1),
                  html.escape(str(f["signal"])), _cell(f["excess_span"])] for f in far]
        parts.append(f"<p>{html.escape(regime)} flights more than {pct} outside:</p>")
        parts.append(_table(["data set", "split", "flight", "outside %", "signal",
                             "worst excess (spans)"], frows, left=3))
    return parts


def _ok(flag: bool) -> str:
    return "<span class='ok'>met</span>" if flag else "<span class='bad'>not met</span>"


def write_html(a: Assessment, summary: Mapping[str, Any], pngs: Mapping[str, str],
               path: Path, *, flights: pd.DataFrame | None = None) -> None:
    path.write_text(page(a, summary, pngs, path.parent, flights), encoding="utf-8")


def _flights(a: Assessment, flights: pd.DataFrame | None) -> pd.DataFrame:
    """The caller's :func:`~.summary.flights_table` of ``a``, else a new one."""
    return flights_table(a) if flights is None else flights
