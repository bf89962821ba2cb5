"""``validate``: run each regime's virtual sensor on that regime's flights and write a report.

The report directory (built in a staging directory, so it appears complete or not at all)::

    REPORT_DIR/summary.json                          per regime and split: eqs. 21-22 and more
    REPORT_DIR/flights.parquet                       one row per flight: conditions + metrics
    REPORT_DIR/predictions/<regime>/<flight_id>.parquet
        time_s, alpha_true_deg, alpha_vane_deg, alpha_vs_deg
    REPORT_DIR/extra/<label>/predictions/<regime>/<flight_id>.parquet   (extra data sets)
    REPORT_DIR/*.png, REPORT_DIR/report.html

Errors are measured against the true aerodynamic AoA (``against="true"``) or against the vane
(``against="vane"``); ``summary.json`` and the page say which.

Each flight is also checked against the training envelope of its regime's model (the range of
the model's inputs over its estimation flights, :mod:`.envelope`): ``flights.parquet`` has
``envelope_outside_frac``/``envelope_signal``/``envelope_excess_span`` and ``summary.json`` an
``envelope`` entry per regime listing the flights more than 5 % outside.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from ..dataset import Flight, load_flights, regimes_present
from ..errors import AoaVsError, ConfigError, ModelError
from ..fileio import staged_directory
from ..flightgen.sensors import true_name
from . import baselines as bl
from .envelope import REPORT_FRACTION, Envelope, FlightEnvelope, envelope_of, flight_envelope
from .metrics import FlightMetrics, aggregate_metrics, flight_metrics

SUMMARY_SCHEMA_VERSION = 1

#: ``against`` choice -> (column, description).
TARGETS = {
    "true": ("alpha_true_deg", "true aerodynamic AoA (simulation truth, aero/alpha-deg)"),
    "vane": ("alpha_vane_deg", "measured AoA vane signal"),
}
DEFAULT_SPLITS = ("estimation", "validation")
PREDICTION_COLUMNS = ("time_s", "alpha_true_deg", "alpha_vane_deg", "alpha_vs_deg")

#: The paper's result (section 5) and the project's goal, both on validation flights.
PAPER_PSE_DEG = 1.1
GOAL_PSE_DEG = 0.5
GOAL_MSE_DEG = 0.08

VS = "fp-narx"
VS_NOISE_FREE = "fp-narx-noise-free-inputs"
VANE = "vane"

ESTIMATOR_LABELS = {
    VS: "FP-NARX virtual sensor",
    VS_NOISE_FREE: "FP-NARX, noise-free inputs (study)",
    "exact-weight": "FP-NARX, exact weight instead of FMS weight (study)",
    "table1": "paper Table-1 configuration (7 inputs, SDC 22 terms, pooled on ax, TAS)",
    VANE: "AoA vane (measured)",
    "narx": "basic NARX, no pooling",
    "linear": "linear model, same inputs",
    "lift": "lift equation a + b W Nz/qbar",
    "lift-full": "full lift equation (W Nz/qbar, surfaces, q/V; 1 lag)",
    "kinematic": "kinematic atan(Nx/Nz)",
}


@dataclass
class FlightResult:
    """One assessed flight: aligned signals and each estimator's output and statistics."""

    flight: Flight
    dataset: str
    start: int
    target: np.ndarray
    estimates: dict[str, np.ndarray] = field(default_factory=dict)
    metrics: dict[str, FlightMetrics] = field(default_factory=dict)
    envelope: FlightEnvelope | None = None  # None: the model's training flights are unknown

    @property
    def regime(self) -> str:
        return self.flight.regime

    @property
    def split(self) -> str:
        return self.flight.split

    @property
    def flight_id(self) -> str:
        return self.flight.flight_id

    def column(self, name: str) -> np.ndarray:
        return self.flight.data[name].to_numpy(dtype=float)[self.start :]

    @property
    def time_s(self) -> np.ndarray:
        return self.column("time_s")

    def error(self, estimator: str = VS) -> np.ndarray:
        return self.target - self.estimates[estimator]


@dataclass
class Assessment:
    """Everything :func:`validate` computed, before it is written out."""

    against: str
    target_column: str
    results: list[FlightResult]
    models: dict[str, Any]
    data: dict[str, str]
    main_label: str
    notes: list[str]
    predictors: dict[str, Any] = field(default_factory=dict)
    envelopes: dict[str, Envelope | None] = field(default_factory=dict)

    def select(self, *, dataset=None, regime=None, split=None) -> list[FlightResult]:
        return [
            r
            for r in self.results
            if (dataset is None or r.dataset == dataset)
            and (regime is None or r.regime == regime)
            and (split is None or r.split == split)
        ]

    @property
    def regimes(self) -> list[str]:
        return list(self.models)

    @property
    def datasets(self) -> list[str]:
        return list(self.data)

    def estimators(self) -> list[str]:
        seen: dict[str, None] = {}
        for r in self.results:
            seen.update(dict.fromkeys(r.metrics))
        return [k for k in ESTIMATOR_LABELS if k in seen]


# ----------------------------------------------------------------------------- checks


def _as_model(m):
    if isinstance(m, str | Path):
        from ..ident import load_model

        return load_model(m)
    return m


def check_flight(model, flight: Flight, target: str) -> None:
    """Refuse a flight the model cannot be run on: one line naming the flight and the problem."""
    needed = [*model.required_columns_, target, "alpha_true_deg", "alpha_vane_deg"]
    missing = [c for c in dict.fromkeys(needed) if c not in flight.data.columns]
    if missing:
        raise ModelError(
            f"{flight.source}: missing column(s) {', '.join(missing)} needed by the "
            f"{model.regime_} model"
        )
    rate = getattr(model, "sample_rate_hz_", None)
    if rate is not None and not math.isclose(float(rate), flight.meta.sample_rate_hz):
        raise ModelError(
            f"{flight.source}: sampled at {flight.meta.sample_rate_hz:g} Hz, the "
            f"{model.regime_} model was fitted at {float(rate):g} Hz"
        )
    if len(flight) <= model.max_lag_:
        raise ModelError(
            f"{flight.source}: {len(flight)} sample(s), shorter than the model's "
            f"{model.max_lag_} lag(s)"
        )


def _simulate(model, flight: Flight) -> np.ndarray:
    y = np.asarray(model.simulate(flight), dtype=float)
    expected = len(flight) - model.max_lag_
    if y.shape != (expected,):
        raise ModelError(
            f"{flight.source}: model returned {y.shape} samples, expected ({expected},)"
        )
    if not np.all(np.isfinite(y)):
        raise ModelError(f"{flight.source}: {model.regime_} model output is not finite")
    return y


def _aligned(model, flight: Flight, start: int) -> np.ndarray:
    """Model output trimmed to start at sample ``start`` (>= the model's own lag)."""
    return _simulate(model, flight)[start - model.max_lag_ :]


def noise_free_view(flight: Flight, columns: Sequence[str]) -> Flight | None:
    """The flight with each measured input replaced by its noise-free ``_true`` column."""
    swaps = {c: true_name(c) for c in columns}
    swaps = {c: t for c, t in swaps.items() if t in flight.data.columns}
    if not swaps:
        return None
    data = flight.data.copy()
    for c, t in swaps.items():
        data[c] = data[t]
    return Flight(data=data, meta=flight.meta, path=flight.path)


# ----------------------------------------------------------------------------- baselines


def _training_flights(
    model, root: Path, loaded: Mapping[tuple[str, str], list[Flight]] | None = None
) -> tuple[list[Flight], list[Flight]] | None:
    """The model's (structure, estimation) flights from ``root``; None if absent.

    ``loaded`` holds the (regime, split) flight lists already read for the assessment, so the
    estimation flights are not read twice.
    """
    loaded = loaded or {}

    def read(split: str) -> list[Flight]:
        hit = loaded.get((model.regime_, split))
        return hit if hit is not None else load_flights(root, model.regime_, split)

    s_ids = getattr(model, "structure_flights_", None)
    e_ids = getattr(model, "estimation_flights_", None)
    if s_ids is not None and e_ids is not None:
        pool = {f.flight_id: f for s in ("structure", "estimation")
                for f in read(s)}
        if not set(s_ids) | set(e_ids) <= set(pool):
            return None
        return [pool[i] for i in s_ids], [pool[i] for i in e_ids]
    ids = set(getattr(model, "training_flights_", None) or ())
    if not ids:
        return None
    found = {
        split: [f for f in read(split) if f.flight_id in ids]
        for split in ("structure", "estimation")
    }
    n = sum(len(v) for v in found.values())
    if n != len(ids):
        return None
    structure, estimation = found["structure"], found["estimation"]
    if not estimation:  # the ident stage's fallback: estimation flights also gave the structure
        estimation, structure = structure, []
    return structure, estimation


def fit_baselines(
    model, structure: Sequence[Flight], estimation: Sequence[Flight], notes: list[str],
    studies: bool = False,
) -> dict[str, Any]:
    """Fit every baseline on the flights the model was trained on; notes say what was skipped.

    ``studies`` adds the study rows of :func:`aoa_vs.assess.baselines.study_configs` (the
    exact-weight variant of the model and the paper's Table-1 configuration).
    """
    out: dict[str, Any] = {}
    try:
        cfg = bl.model_config(model)
    except ModelError as exc:
        cfg = None
        notes.append(f"{model.regime_}: identified baselines skipped ({exc})")
    if cfg is not None:
        from ..ident import FPNARX

        variants = [(k, cfg.replace(**o)) for k, o in bl.identified_variants(model)]
        if studies:
            variants += list(bl.study_configs(cfg))
        for key, config in variants:
            try:
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    out[key] = FPNARX(config).fit(list(structure), list(estimation))
            except AoaVsError as exc:
                notes.append(f"{model.regime_}: baseline {key} not fitted ({exc})")
            notes.extend(f"{model.regime_}: baseline {key}: {w.message}" for w in caught)
    target = getattr(model, "target_", "alpha_vane_deg")
    simple = (
        ("lift", bl.LiftEquationAoA(target=target)),
        ("lift-full", bl.LiftEquationAoA(target=target, **bl.FULL_LIFT)),
        ("kinematic", bl.KinematicAoA()),
    )
    for key, est in simple:
        try:
            out[key] = est.fit(structure, estimation)
        except AoaVsError as exc:
            notes.append(f"{model.regime_}: baseline {key} not fitted ({exc})")
    return out


# ----------------------------------------------------------------------------- assessment


def assess(
    models: Sequence,
    data_root: str | Path,
    *,
    against: str = "true",
    baselines: bool = True,
    extra_data: Mapping[str, str | Path] | None = None,
    splits: Sequence[str] = DEFAULT_SPLITS,
    main_label: str = "main",
    noise_study: bool = True,
    studies: bool = False,
) -> Assessment:
    """Run every model (and its baselines) on its regime's flights; nothing is written.

    ``studies``: also fit the exact-weight and Table-1 study rows (``make paper`` does).
    """
    if against not in TARGETS:
        raise ConfigError(f"against={against!r}: must be one of {', '.join(TARGETS)}")
    target, _ = TARGETS[against]
    models = [_as_model(m) for m in models]
    if not models:
        raise ConfigError("no model given")
    by_regime: dict[str, Any] = {}
    for m in models:
        if m.regime_ in by_regime:
            raise ModelError(f"two models for regime {m.regime_!r}; give one per regime")
        by_regime[m.regime_] = m
    root = Path(data_root)
    present = regimes_present(root)
    for regime in by_regime:
        if regime not in present:
            raise ModelError(
                f"{root}: no flights of regime {regime!r} for its model "
                f"(regimes present: {', '.join(present) or 'none'})"
            )
    extra = {str(k): Path(v) for k, v in (extra_data or {}).items()}
    if main_label in extra:
        raise ConfigError(f"extra data label {main_label!r} is taken by the main data set")
    data = {main_label: root, **extra}

    notes: list[str] = []
    flights = _load_checked(data, by_regime, splits, target, notes)
    if not any(label == main_label for label, _, _ in flights):
        raise ModelError(f"{root}: none of the splits {', '.join(splits)} has flights")
    loaded: dict[tuple[str, str], list[Flight]] = {}
    for label, _, f in flights:
        if label == main_label:
            loaded.setdefault((f.regime, f.split), []).append(f)

    fitted: dict[str, dict[str, Any]] = {}
    envelopes: dict[str, Envelope | None] = {}
    for regime, m in by_regime.items():
        fitted[regime] = {}
        train = _training_flights(m, root, loaded)
        envelopes[regime] = _training_envelope(m, train, root, notes)
        if not baselines:
            continue
        if train is None:
            notes.append(f"{regime}: baselines skipped (model's training flights not in {root})")
            continue
        fitted[regime] = fit_baselines(m, *train, notes, studies=studies)

    results = [
        _assess_flight(label, m, f, fitted[m.regime_], target, noise_study, notes)
        for label, m, f in flights
    ]
    for r in results:
        env = envelopes[r.regime]
        if env is not None:
            r.envelope = flight_envelope(env, r.flight)

    model_info = {r: _model_info(m) for r, m in by_regime.items()}
    for regime, preds in fitted.items():
        model_info[regime]["baselines"] = {
            k: {
                "label": ESTIMATOR_LABELS[k],
                "n_parameters": _n_params(p),
                "training_flights": sorted(p.training_flights_),
            }
            for k, p in preds.items()
        }
    return Assessment(
        against=against,
        target_column=target,
        results=results,
        models=model_info,
        data={k: str(v) for k, v in data.items()},
        main_label=main_label,
        notes=notes,
        predictors=by_regime,
        envelopes=envelopes,
    )


def _training_envelope(model, train: tuple[list[Flight], list[Flight]] | None, root: Path,
                       notes: list[str]) -> Envelope | None:
    """The envelope of the model's estimation flights (None, with a note, if unavailable).

    The estimation flights, not the structure flights: phase (b) fits the coefficients there
    (eq. 20), so they are the range over which the model's numbers were identified.
    """
    if train is None or not train[1]:
        notes.append(f"{model.regime_}: training envelope not computed (model's training "
                     f"flights not in {root}); envelope columns left empty")
        return None
    try:
        return envelope_of(model, train[1])
    except AoaVsError as exc:
        notes.append(f"{model.regime_}: training envelope not computed ({exc})")
        return None


def _load_checked(data: Mapping[str, Path], by_regime: Mapping[str, Any],
                  splits: Sequence[str], target: str, notes: list[str]):
    """Every (label, model, flight) to assess, each checked before any output exists."""
    out: list[tuple[str, Any, Flight]] = []
    for label, droot in data.items():
        here = regimes_present(droot)
        for regime, m in by_regime.items():
            if regime not in here:
                notes.append(f"{label}: no {regime} flights")
                continue
            for split in splits:
                for f in load_flights(droot, regime, split):
                    check_flight(m, f, target)
                    out.append((label, m, f))
    return out


def _assess_flight(label: str, model, f: Flight, preds: Mapping[str, Any], target: str,
                   noise_study: bool, notes: list[str]) -> FlightResult:
    """Run the model, its noise-free-input variant, the vane and the baselines on one flight.

    All outputs start at the same sample (the largest lag among them) so they are compared on
    the same instants.
    """
    start = max([model.max_lag_, *[p.max_lag_ for p in preds.values()]])
    y = f.data[target].to_numpy(dtype=float)[start:]
    res = FlightResult(flight=f, dataset=label, start=start, target=y)
    res.estimates[VS] = _aligned(model, f, start)
    if noise_study:
        clean = noise_free_view(f, model.required_columns_)
        if clean is not None:
            res.estimates[VS_NOISE_FREE] = _aligned(model, clean, start)
    if target != "alpha_vane_deg":
        res.estimates[VANE] = f.data["alpha_vane_deg"].to_numpy(dtype=float)[start:]
    for key, p in preds.items():
        try:
            res.estimates[key] = _aligned(p, f, start)
        except AoaVsError as exc:
            notes.append(f"{f.flight_id}: baseline {key} failed ({exc})")
    res.metrics = {k: flight_metrics(y, v) for k, v in res.estimates.items()}
    return res


def _model_info(m) -> dict[str, Any]:
    terms = getattr(m, "terms_", None)
    return {
        "target": getattr(m, "target_", None),
        "max_lag": int(m.max_lag_),
        "n_terms": len(terms) if terms is not None else None,
        "n_parameters": _n_params(m),
        "required_columns": list(m.required_columns_),
        "n_training_flights": len(getattr(m, "training_flights_", None) or ()),
        "sample_rate_hz": getattr(m, "sample_rate_hz_", None),
    }


def _n_params(m) -> int | None:
    for attr in ("n_parameters_", "coef_"):
        v = getattr(m, attr, None)
        if v is not None:
            return int(v) if np.isscalar(v) else int(np.size(v))
    return None


# ----------------------------------------------------------------------------- summary


def typical_and_worst(results: Sequence[FlightResult], estimator: str = VS):
    """(typical, worst) flights: the median mean-|e| flight and the largest-peak-|e| flight."""
    ranked = sorted(results, key=lambda r: (r.metrics[estimator].mean_abs_error_deg, r.flight_id))
    typical = ranked[(len(ranked) - 1) // 2]
    worst = max(results, key=lambda r: (r.metrics[estimator].peak_abs_error_deg, r.flight_id))
    return typical, worst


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


# ----------------------------------------------------------------------------- writing


def _write_prediction(path: Path, r: FlightResult) -> None:
    table = pa.table(
        {
            "time_s": r.time_s,
            "alpha_true_deg": r.column("alpha_true_deg"),
            "alpha_vane_deg": r.column("alpha_vane_deg"),
            "alpha_vs_deg": r.estimates[VS],
        }
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, compression="zstd")


def prediction_path(report_dir: Path, r: FlightResult, main_label: str) -> Path:
    base = report_dir if r.dataset == main_label else report_dir / "extra" / r.dataset
    return base / "predictions" / r.regime / f"{r.flight_id}.parquet"


def write_report(a: Assessment, out_dir: str | Path, *, figures: bool = True) -> dict[str, Any]:
    """Write the whole report directory atomically; return the summary."""
    from . import report
    from .diagnostics import diagnostics

    summary = build_summary(a)
    summary["diagnostics"] = diagnostics(a)
    with staged_directory(out_dir) as tmp:
        for r in a.results:
            _write_prediction(prediction_path(tmp, r, a.main_label), r)
        flights_table(a).to_parquet(tmp / "flights.parquet", index=False, compression="zstd")
        pngs = report.write_figures(a, summary, tmp) if figures else {}
        summary["figures"] = sorted(pngs)
        (tmp / "summary.json").write_text(to_json(summary))
        report.write_html(a, summary, pngs, tmp / "report.html")
    return summary


def json_safe(obj: Any) -> Any:
    """``obj`` with non-finite floats as None, so the file is strict JSON (no NaN/Infinity)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.generic):
        return json_safe(obj.item())
    return obj


def to_json(obj: Any) -> str:
    """Strict, stable JSON text of a summary."""
    return json.dumps(json_safe(obj), indent=2, allow_nan=False) + "\n"


def validate(
    models: Sequence,
    data_root: str | Path,
    out_dir: str | Path,
    *,
    against: str = "true",
    baselines: bool = True,
    extra_data: Mapping[str, str | Path] | None = None,
    splits: Sequence[str] = DEFAULT_SPLITS,
    main_label: str = "main",
    figures: bool = True,
) -> dict[str, Any]:
    """Assess the models (paths or fitted models, one per regime) on ``data_root``.

    ``extra_data`` maps a label (e.g. ``"moderate"``) to another data set assessed with the
    same models (extra rows, e.g. other turbulence levels). Returns the summary written to
    ``out_dir/summary.json``. Bad input raises :class:`aoa_vs.errors.AoaVsError` before anything
    is written; ``out_dir`` is replaced only by a complete report.
    """
    a = assess(
        models,
        data_root,
        against=against,
        baselines=baselines,
        extra_data=extra_data,
        splits=splits,
        main_label=main_label,
    )
    return write_report(a, out_dir, figures=figures)
