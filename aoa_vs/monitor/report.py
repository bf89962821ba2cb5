"""``monitor_dataset``: calibrate, run and score the vane monitor on a dataset, write the report.

REPORT layout (built in a staged directory, so it appears complete or not at all)::

    OUT/summary.json         detection per fault kind and size, delays, false alarms per flight
                             hour per turbulence level, the issue's targets, fixed 5.5 deg rule
    OUT/monitor.json         what an on-board monitor needs: noise model, config, thresholds
    OUT/flights.parquet      one row per monitored flight (fault, outcome, delay, class)
    OUT/alarms.parquet       every alarm of every flight (monitor and fixed threshold)
    OUT/traces/<id>.parquet  residual and statistics of the flights in the figures
    OUT/figures/*.png        example flights per fault kind, worst fault-free flight,
                             delay distribution, detection rate against size
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from ..dataset import SPLITS, Flight, list_flight_files, read_flight
from ..errors import ConfigError, DataError, ModelError, one_line
from ..fileio import json_text, staged_directory
from ..flightgen.faults import FAULT_KINDS
from ..threads import blas_threads, requested_threads
from .calibration import NoiseModel
from .crossval import CALIBRATION_RESIDUALS, DEFAULT_FOLDS, cross_validated_sensor
from .detector import MonitorConfig, design_thresholds
from .evaluate import (
    NOFAULT_COLUMN,
    calibrate_on_flights,
    events_frame,
    fault_of,
    model_virtual_sensor,
    monitor_flight,
    scores_frame,
)
from .summary import summarize

MONITOR_SCHEMA_VERSION = 1


def _files(root: str | Path, regime: str, splits: Sequence[str]) -> list[Path]:
    files: list[Path] = []
    for s in splits:
        if s not in SPLITS:
            raise DataError(f"unknown split {s!r} (one of {', '.join(SPLITS)})")
        files += list_flight_files(root, regime, s)
    return files


def _read(path: Path, cols: Sequence[str]) -> Flight:
    f = read_flight(path)
    missing = [c for c in cols if c not in f.data.columns]
    if missing:
        raise DataError(f"{path}: missing column(s) {', '.join(missing)} the model needs")
    return f


def monitor_file(path: Path, need: Sequence[str], model: Any, noise: NoiseModel,
                 config: MonitorConfig) -> tuple[str, Any, list[Any]]:
    """(flight id, score, alarm events) of one flight file (a task of an executor: the
    worker reads the file and builds the virtual sensor from the model itself)."""
    with blas_threads(requested_threads()):
        f = _read(path, need)
        _, run, score = monitor_flight(f, model_virtual_sensor(model), noise, config)
    return f.flight_id, score, run.events


def _check_all(paths: Sequence[Path], cols: Sequence[str], model: Any) -> None:
    """Read and check every flight before any computing: contract, columns, the model's rate.

    The flights are read again one at a time when monitored (memory stays flat); reading them
    twice costs little against finding a bad 900th flight after the calibration.
    """
    rate = float(model.sample_rate_hz_)
    for path in paths:
        f = _read(path, cols)
        if not math.isclose(f.meta.sample_rate_hz, rate):
            raise DataError(f"{path}: sampled at {f.meta.sample_rate_hz:g} Hz, the "
                            f"{model.regime_} model was fitted at {rate:g} Hz")
        if len(f) <= model.max_lag_:
            raise DataError(f"{path}: {len(f)} sample(s), shorter than the model's "
                            f"{model.max_lag_} lag(s)")


def monitor_dataset(
    model_path: str | Path,
    data: str | Path,
    out: str | Path,
    *,
    config: MonitorConfig | None = None,
    calibration: str | Path | None = None,
    calibration_splits: Sequence[str] = ("structure", "estimation"),
    splits: Sequence[str] = ("validation",),
    inflation: float | str = "auto",
    residuals: str = "cv",
    folds: int = DEFAULT_FOLDS,
    figures: bool = True,
    progress: Callable[[str], None] | None = None,
    tick: Callable[[], None] | None = None,
    executor: Any = None,
) -> dict[str, Any]:
    """Calibrate the monitor on fault-free flights, run it on ``data`` and write ``out``.

    ``residuals="cv"``: the calibration residuals of the model's training flights are
    out-of-fold (``folds`` folds, :mod:`.crossval`); ``"in-sample"``: the model's own.
    Every calibration and monitored flight is checked before any computing. ``progress``
    receives stage messages, ``tick`` is called once per monitored flight. ``executor`` (any
    object with a ``concurrent.futures``-style ``map``: a process pool,
    ``distributed.Client.get_executor()``) monitors the flights there, with the same report.
    """
    from ..ident import load_model

    if residuals not in CALIBRATION_RESIDUALS:
        raise ConfigError(f"calibration residuals must be one of "
                          f"{', '.join(CALIBRATION_RESIDUALS)}, got {residuals!r}")
    say = progress or (lambda _m: None)
    config = config or MonitorConfig()
    model = load_model(model_path)
    regime = model.regime_
    vs = model_virtual_sensor(model)
    need = list(model.required_columns_)
    cal_root = Path(calibration) if calibration is not None else Path(data)
    cal_files = _files(cal_root, regime, calibration_splits)
    if not cal_files:
        raise DataError(
            f"{cal_root}: no {regime} flights in split(s) {', '.join(calibration_splits)} to "
            "calibrate the monitor on (use --calibration DIR, e.g. the model's training data)"
        )
    flights = _files(data, regime, splits)
    if not flights:
        raise DataError(f"{data}: no {regime} flights in split(s) {', '.join(splits)} to monitor")
    _check_all([*cal_files, *flights], need, model)
    cal = [_read(p, need) for p in cal_files]
    say(f"calibrating on {len(cal)} fault-free {regime} flight(s) of {cal_root} "
        f"({residuals} residuals)")
    cal_vs = vs
    if residuals == "cv":
        cal_vs = cross_validated_sensor(model, cal, folds, source=str(cal_root), progress=say)
    noise = calibrate_on_flights(cal, cal_vs, inflation=inflation, config=config,
                                 source=str(cal_root))
    noise = replace(noise, residuals=residuals, folds=folds if residuals == "cv" else 0)
    say(f"innovation deviation {noise.sigma_e_deg:.3f} deg (inflation {noise.inflation:.4g}, "
        f"{noise.inflation_rule})")
    thresholds = design_thresholds(noise, config)
    say(f"monitoring {len(flights)} flight(s) of {data}")
    # one flight in memory at a time (per worker); only scores and alarms are kept
    scores, events, by_id = [], [], {}
    mapper = executor.map if executor is not None else map
    n = len(flights)
    for path, (fid, score, evs) in zip(flights, mapper(monitor_file, flights, [need] * n,
                                                       [model] * n, [noise] * n, [config] * n),
                                       strict=True):
        scores.append(score)
        events += evs
        by_id[fid] = path
        if tick is not None:
            tick()
    sdf = scores_frame(scores)
    edf = events_frame(events)
    summary = {
        "schema_version": MONITOR_SCHEMA_VERSION,
        "model": str(model_path),
        "regime": regime,
        "data": str(data),
        "splits": list(splits),
        "calibration": {
            "data": str(cal_root),
            "splits": list(calibration_splits),
            "residuals": noise.residuals,
            "folds": noise.folds,
            "flights": noise.n_flights,
            "hours": noise.n_samples / noise.rate_hz / 3600.0,
        },
        "noise_model": {k: v for k, v in noise.to_dict().items() if k != "per_flight"},
        "model_sigma_deg": _model_sigma(model, noise),
        "config": asdict(config),
        "thresholds": asdict(thresholds),
        "predicted_mean_test_delay_s": {
            f"{b:g}deg": thresholds.predicted_mean_delay_s(b, noise) for b in (0.5, 1.0, 2.0, 4.0)
        },
        **summarize(sdf),
    }
    monitor_doc = {
        "schema_version": MONITOR_SCHEMA_VERSION,
        "regime": regime,
        "model": str(model_path),
        "noise_model": noise.to_dict(),
        "config": asdict(config),
        "thresholds": asdict(thresholds),
    }
    with staged_directory(out) as tmp:
        (tmp / "summary.json").write_text(json_text(summary, sort_keys=True), encoding="utf-8")
        (tmp / "monitor.json").write_text(json_text(monitor_doc, sort_keys=True), encoding="utf-8")
        sdf.to_parquet(tmp / "flights.parquet", index=False)
        edf.to_parquet(tmp / "alarms.parquet", index=False)
        if figures:
            _figures(tmp, sdf, by_id, vs, noise, config)
    return summary


def load_monitor(path: str | Path) -> tuple[NoiseModel, MonitorConfig]:
    """Read ``monitor.json`` back: ``VaneMonitor(*load_monitor(p))`` is the on-board monitor."""
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise DataError(f"{path}: cannot read monitor file ({exc})") from None
    if not isinstance(d, dict) or d.get("schema_version") != MONITOR_SCHEMA_VERSION:
        version = d.get("schema_version") if isinstance(d, dict) else None
        raise DataError(f"{path}: monitor schema {version!r}, expected "
                        f"{MONITOR_SCHEMA_VERSION}")
    try:
        cfg = dict(d["config"])
        cfg["tests"] = tuple(cfg["tests"])
        return NoiseModel.from_dict(d["noise_model"]), MonitorConfig(**cfg)
    except KeyError as exc:
        raise ModelError(f"{path}: monitor file lacks key {exc.args[0]!r}") from None
    except (TypeError, ValueError) as exc:  # a key of the wrong kind, unknown or missing
        raise ModelError(f"{path}: malformed monitor file ({one_line(exc)})") from None
    except ConfigError as exc:  # a value out of range
        raise ConfigError(f"{path}: {exc}") from None


def _model_sigma(model: Any, noise: NoiseModel) -> dict[str, Any] | None:
    """The pooled model's per-flight residual deviations (sqrt sigma_ek^2, eq. 14), and how
    they compare with the calibration's on the same flights (they agree when the model's
    target is the vane: the same residual, but free-run here)."""
    s2 = getattr(model, "sigma2_", None)
    if not s2:
        return None
    s = np.sqrt(np.array(list(s2.values()), dtype=float))
    common = sorted(set(s2) & set(noise.per_flight))
    pf = noise.per_flight
    # RMS, not standard deviation: sigma_ek^2 includes the flight's own mean error
    ratio = [math.hypot(pf[f]["mean_deg"], pf[f]["sigma_r_deg"]) / math.sqrt(s2[f])
             for f in common if s2[f] > 0]
    return {"flights": int(s.size), "min": float(s.min()), "median": float(np.median(s)),
            "max": float(s.max()), "target": getattr(model, "target_", None),
            "calibration_over_model": {"flights": len(ratio),
                                       "min": float(min(ratio)) if ratio else None,
                                       "max": float(max(ratio)) if ratio else None}}


def _figures(tmp: Path, sdf: pd.DataFrame, flights: dict[str, Path], vs: Any,
             noise: NoiseModel, config: MonitorConfig) -> None:
    from .figures import delay_figure, flight_figure, rate_figure

    figdir = tmp / "figures"
    trdir = tmp / "traces"
    figdir.mkdir()
    trdir.mkdir()
    th = design_thresholds(noise, config)
    picks: list[tuple[str, str]] = []
    for kind in FAULT_KINDS:
        g = sdf[sdf["fault_kind"] == kind]
        if g.empty:
            continue
        det = g[g["detected"]]
        if len(det):
            picks.append((f"{kind}_detected", det["flight_id"].iloc[0]))
        miss = g[~g["detected"]]
        if len(miss):
            picks.append((f"{kind}_missed", miss["flight_id"].iloc[0]))
    clean = sdf[~sdf["faulty"]]
    if len(clean):
        worst = clean.sort_values(["false_alarms", "flight_id"], ascending=[False, True])
        picks.append(("fault_free_worst", worst["flight_id"].iloc[0]))
    for label, fid in picks:
        f = read_flight(flights[fid])
        trace, run, _ = monitor_flight(f, vs, noise, config)  # deterministic: same as scored
        flight_figure(figdir / f"flight_{label}.png", f"{fid}", trace, run, th, fault_of(f))
        cols = ["time_s", "alpha_true_deg", "alpha_vane_deg", "alpha_vs_deg", "residual_deg"]
        if NOFAULT_COLUMN in trace:
            cols.insert(3, NOFAULT_COLUMN)
        tr = trace[cols].reset_index(drop=True)
        st = run.stats.drop(columns=["time_s"]).reset_index(drop=True)
        # the CUSUM statistics are dimensionless log-likelihood ratios
        st.columns = [c if c == "alarm_bool" else f"cusum_{c}_norm" for c in st.columns]
        pd.concat([tr, st], axis=1).to_parquet(trdir / f"{fid}.parquet", index=False)
    if sdf["faulty"].any():
        delay_figure(figdir / "delays.png", sdf)
        rate_figure(figdir / "detection_vs_size.png", sdf)
