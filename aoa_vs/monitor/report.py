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
from .calibrated import CalibratedSensor, score_columns, stuck_from_start, stuck_from_start_summary
from .calibration import NoiseModel
from .crossval import CALIBRATION_RESIDUALS, DEFAULT_FOLDS, cross_validated_models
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
                 config: MonitorConfig, calibration: Any = None
                 ) -> tuple[str, Any, list[Any], dict[str, Any], dict[str, Any] | None]:
    """(flight id, score, alarm events, calibration columns, stuck-from-start row) of one
    flight file (a task of an executor: the worker reads the file and builds the virtual
    sensor from the model itself). With ``calibration`` (a model's ``CalibrationSpec``) the
    sensor is the in-flight calibrated one (:mod:`.calibrated`) and a fault-free flight is
    flown again with its vane stuck from its first sample."""
    with blas_threads(requested_threads()):
        f = _read(path, need)
        if calibration is None:
            _, run, score = monitor_flight(f, model_virtual_sensor(model), noise, config)
            return f.flight_id, score, run.events, {}, None
        vs = CalibratedSensor(lambda _f: model, calibration, noise, config)
        _, run, score = monitor_flight(f, vs, noise, config)
        cols = score_columns(vs.states[f.flight_id])
        stuck = None
        if fault_of(f) is None:
            _, _, st = monitor_flight(stuck_from_start(f), vs, noise, config)
            stuck = {**asdict(st), **score_columns(vs.states[f.flight_id])}
    return f.flight_id, score, run.events, cols, stuck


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
    in_flight_calibration: bool = True,
) -> dict[str, Any]:
    """Calibrate the monitor on fault-free flights, run it on ``data`` and write ``out``.

    ``residuals="cv"``: the calibration residuals of the model's training flights are
    out-of-fold (``folds`` folds, :mod:`.crossval`); ``"in-sample"``: the model's own.
    Every calibration and monitored flight is checked before any computing. ``progress``
    receives stage messages, ``tick`` is called once per monitored flight. ``executor`` (any
    object with a ``concurrent.futures``-style ``map``: a process pool,
    ``distributed.Client.get_executor()``) monitors the flights there, with the same report.

    With ``in_flight_calibration`` and a model that carries a calibration entry, the
    residual is the vane against the in-flight calibrated sensor (:mod:`.calibrated`), for
    the monitor's own calibration flights as for the monitored ones; every fault-free
    monitored flight is also flown again with its vane stuck from its first sample, which
    the monitor must catch or the calibration refuse (``summary.json``:
    ``in_flight_calibration``; ``flights.parquet``: ``cal_*`` columns).
    """
    from ..calibration import calibration_of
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
    cal_spec = calibration_of(model) if in_flight_calibration and model.calibration_ else None
    # the mean test's calibrated-phase reference applies once the sensor's window is over
    config = replace(config, calibrated_after_s=None if cal_spec is None
                     else float(cal_spec.design.window_s))
    if cal_spec is not None:
        d = cal_spec.design
        need += [c for c in (d.vane_column, d.pitch_rate_column, d.airspeed_column,
                             d.weight_column) if c not in need]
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
    def own(_flight: Flight) -> Any:
        return model

    model_for = own
    if residuals == "cv":
        model_for = cross_validated_models(model, cal, folds, source=str(cal_root),
                                           progress=say)
    if cal_spec is None:
        cal_vs = (lambda f: model_virtual_sensor(model_for(f))(f)) if residuals == "cv" else vs
    else:
        say("in-flight calibrated sensor: the calibration runs on every flight")
        cal_vs = CalibratedSensor(model_for, cal_spec)
    noise = calibrate_on_flights(cal, cal_vs, inflation=inflation, config=config,
                                 source=str(cal_root))
    if cal_spec is not None:
        vs = CalibratedSensor(own, cal_spec, noise, config)
    noise = replace(noise, residuals=residuals, folds=folds if residuals == "cv" else 0)
    say(f"innovation deviation {noise.sigma_e_deg:.3f} deg (inflation {noise.inflation:.4g}, "
        f"{noise.inflation_rule}), variance test {noise.sigma_e_variance_deg:.3f} deg")
    thresholds = design_thresholds(noise, config)
    say(f"monitoring {len(flights)} flight(s) of {data}")
    # one flight in memory at a time (per worker); only scores and alarms are kept
    scores, events, by_id, cal_cols, stuck_rows = [], [], {}, [], []
    mapper = executor.map if executor is not None else map
    n = len(flights)
    tasks = mapper(monitor_file, flights, [need] * n, [model] * n, [noise] * n, [config] * n,
                   [cal_spec] * n)
    for path, (fid, score, evs, cols, stuck) in zip(flights, tasks, strict=True):
        scores.append(score)
        events += evs
        by_id[fid] = path
        cal_cols.append(cols)
        if stuck is not None:
            stuck_rows.append(stuck)
        if tick is not None:
            tick()
    sdf = scores_frame(scores)
    if cal_spec is not None:
        sdf = pd.concat([sdf, pd.DataFrame(cal_cols, index=sdf.index)], axis=1)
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
        "predicted_drift_delay_s": {
            f"{v:g}dps": thresholds.predicted_drift_delay_s(v, noise) for v in (0.5, 1.0, 2.0)
        },
        "predicted_drift_delay_calibrated_s": {
            f"{v:g}dps": thresholds.predicted_drift_delay_s(v, noise, calibrated=True)
            for v in (0.5, 1.0, 2.0)
        } if config.calibrated_after_s is not None else None,
        **summarize(sdf),
    }
    if cal_spec is not None:
        summary["in_flight_calibration"] = _calibration_summary(sdf, cal_spec, stuck_rows)
        sfs = summary["in_flight_calibration"]["stuck_from_start"]
        summary["targets"]["stuck_from_start_caught_or_refused"] = {
            "flights": sfs["flights"], "required_rate": 1.0,
            "monitor": {"rate": sfs["rate"], "met": sfs["target"]["met"]}}
    monitor_doc = {
        "schema_version": MONITOR_SCHEMA_VERSION,
        "regime": regime,
        "model": str(model_path),
        "noise_model": noise.to_dict(),
        "config": asdict(config),
        "thresholds": asdict(thresholds),
        "in_flight_calibration": cal_spec is not None,
    }
    with staged_directory(out) as tmp:
        (tmp / "summary.json").write_text(json_text(summary, sort_keys=True), encoding="utf-8")
        (tmp / "monitor.json").write_text(json_text(monitor_doc, sort_keys=True), encoding="utf-8")
        sdf.to_parquet(tmp / "flights.parquet", index=False)
        edf.to_parquet(tmp / "alarms.parquet", index=False)
        if figures:
            _figures(tmp, sdf, by_id, vs, noise, config)
    return summary


def _calibration_summary(sdf: pd.DataFrame, cal: Any, stuck_rows: list[dict[str, Any]]
                         ) -> dict[str, Any]:
    """How the calibration ended on the monitored flights, and the stuck-from-start test."""
    states = sdf["cal_state"].value_counts()
    faulty = sdf[sdf["faulty"]]
    in_window = faulty[_num_col(faulty["fault_onset_s"]) < cal.design.window_s]
    return {
        "window_s": cal.design.window_s,
        "design": cal.design.to_dict(),
        "states": {str(k): int(v) for k, v in states.items()},
        "fault_free_refused": int((sdf[~sdf["faulty"]]["cal_state"] == "refused").sum()),
        "faults_in_window": {
            "flights": int(len(in_window)),
            "detected": int(in_window["detected"].sum()),
            "refused": int((in_window["cal_state"] == "refused").sum()),
            "frozen_on_alarm": int((in_window["cal_state"] == "frozen-on-alarm").sum()),
        },
        "stuck_from_start": stuck_from_start_summary(stuck_rows),
    }


def _num_col(col: pd.Series) -> pd.Series:
    return pd.to_numeric(col, errors="coerce").astype(float)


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
