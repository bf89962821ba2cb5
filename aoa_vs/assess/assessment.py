"""The assessment: models + checked inputs -> an :class:`Assessment`, nothing read or written.

Each regime's virtual sensor runs in free-run simulation on its regime's flights, beside its
baselines (fitted on the model's own training flights) and the vane; every flight is also
placed against the model's training envelope (:mod:`.envelope`). Errors are measured against
the true aerodynamic AoA (``against="true"``) or against the vane (``against="vane"``).
:func:`assess` is the convenience that gathers the inputs (:mod:`.inputs`) and computes.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..calibration import weight_sensitivity
from ..dataset import ArrayFlight, Flight
from ..errors import AoaVsError, ModelError
from ..estimator import AoAEstimator, VirtualSensor
from ..flightgen.sensors import true_name
from ..threads import blas_threads, requested_threads
from . import baselines as bl
from .calibrated import (
    VS_AFTER,
    VS_CAL,
    CalibratedRun,
    CalibrationInputs,
    calibrate_airframe,
    calibration_inputs,
    weight_truth,
)
from .envelope import Envelope, FlightEnvelope, envelope_of, flight_envelope
from .inputs import DEFAULT_SPLITS, Inputs, gather
from .metrics import FlightMetrics, flight_metrics

#: The paper's result (section 5) and the project's goal, both on validation flights.
PAPER_PSE_DEG = 1.1
GOAL_PSE_DEG = 0.5
GOAL_MSE_DEG = 0.08
#: The calibrated sensor's goal (issue 11), on the samples after the calibration window.
CAL_GOAL_PSE_DEG = 0.5
CAL_GOAL_MSE_DEG = 0.10

VS = "fp-narx"
VS_NOISE_FREE = "fp-narx-noise-free-inputs"
VANE = "vane"

ESTIMATOR_LABELS = {
    VS: "FP-NARX virtual sensor",
    VS_CAL: "FP-NARX virtual sensor, in-flight calibrated (samples after the window)",
    VS_AFTER: "FP-NARX virtual sensor, uncalibrated (samples after the window)",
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
    #: The in-flight calibration (None: the model has no calibration entry).
    calibration: CalibratedRun | None = None
    #: The weight-entry truth (:func:`.calibrated.weight_truth`), with the calibration.
    weight_truth: dict[str, float | None] | None = None
    #: The model's weight sensitivity over the flight, computed with the estimates for the
    #: calibration (None: not computed, :func:`add_calibrated` computes it).
    sensitivity: np.ndarray | None = None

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



def _simulate(model, flight: Any) -> np.ndarray:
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


def noise_free_view(flight: Flight, columns: Sequence[str], model: Any = None
                    ) -> Any:
    """The flight with each measured input replaced by its noise-free ``_true`` column.

    Given the model that will run on it (an FPNARX), only the model's columns, as an
    :class:`~aoa_vs.dataset.ArrayFlight` sharing the flight's arrays (no copy of the
    whole frame per view); else a Flight. ``None`` when no column has a ``_true`` twin.
    """
    swaps = {c: true_name(c) for c in columns}
    swaps = {c: t for c, t in swaps.items() if t in flight.data.columns}
    if not swaps:
        return None
    from ..ident import FPNARX

    if isinstance(model, FPNARX):
        names = [c for c in model.required_columns_ if c in flight.data.columns]
        return ArrayFlight.view(flight, names, {c: flight.data[t].to_numpy(dtype=float)
                                                for c, t in swaps.items() if c in names})
    data = flight.data.copy()
    for c, t in swaps.items():
        data[c] = data[t]
    return Flight(data=data, meta=flight.meta, path=flight.path)



def baseline_specs(model: VirtualSensor, notes: list[str], studies: bool = False
                   ) -> list[tuple[str, Any]]:
    """(key, what to fit) of every baseline of ``model``: a fit configuration for the
    identified ones, an unfitted estimator for the simple ones; notes say what is skipped."""
    specs: list[tuple[str, Any]] = []
    cfg = model.config_
    if cfg is None:
        notes.append(f"{model.regime_}: identified baselines skipped (the model carries no "
                     "fit configuration)")
    else:
        specs += [(k, cfg.replace(**o)) for k, o in bl.identified_variants(model)]
        if studies:
            specs += list(bl.study_configs(cfg))
    target = model.target_
    specs += [
        ("lift", bl.LiftEquationAoA(target=target)),
        ("lift-full", bl.LiftEquationAoA(target=target, **bl.FULL_LIFT)),
        ("kinematic", bl.KinematicAoA()),
    ]
    return specs


def fit_baseline(regime: str, key: str, spec: Any, structure: Sequence[Flight | Path],
                 estimation: Sequence[Flight | Path]) -> tuple[AoAEstimator | None, list[str]]:
    """Fit one baseline (see :func:`baseline_specs`); returns it (None if it failed) and its
    notes. Flights may be given as files (read here: a worker reads its own)."""
    from ..dataset import read_flight
    from ..ident import FPNARX, FitConfig

    notes: list[str] = []
    if isinstance(spec, FitConfig):  # the identification reads files itself

        fitted = None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                fitted = FPNARX(spec).fit(list(structure), list(estimation))
            except AoaVsError as exc:
                notes.append(f"{regime}: baseline {key} not fitted ({exc})")
        notes.extend(f"{regime}: baseline {key}: {w.message}" for w in caught)
        return fitted, notes

    def flights(items):
        return [read_flight(f) if isinstance(f, Path) else f for f in items]

    try:
        with blas_threads(requested_threads()):
            return spec.fit(flights(structure), flights(estimation)), notes
    except AoaVsError as exc:
        return None, [f"{regime}: baseline {key} not fitted ({exc})"]


def fit_baselines(
    model: VirtualSensor, structure: Sequence[Flight], estimation: Sequence[Flight],
    notes: list[str], studies: bool = False, executor: Any = None,
) -> dict[str, AoAEstimator]:
    """Fit every baseline on the flights the model was trained on; notes say what was skipped.

    ``studies`` adds the study rows of :func:`aoa_vs.assess.baselines.study_configs` (the
    exact-weight variant of the model and the paper's Table-1 configuration). ``executor``
    (``concurrent.futures``-style) fits them side by side.
    """
    return _fit_all([(model, structure, estimation, notes)], studies, executor)[0]


def _fit_all(jobs: Sequence[tuple[VirtualSensor, Sequence[Flight], Sequence[Flight], list[str]]],
             studies: bool, executor: Any) -> list[dict[str, AoAEstimator]]:
    """:func:`fit_baselines` of several models at once, one task per baseline; each job's
    notes go to its own list, in the order a serial fit gives them.

    With an executor, only the identified baselines go there (they read the columns they
    need from the files themselves); the simple ones (lift equations, kinematic) are fitted
    here on the flights already in memory while the executor works: a least-squares fit of
    a few columns costs less than a worker's reading of every training flight in full.
    """
    tasks = []
    for i, (model, _, _, notes) in enumerate(jobs):
        tasks += [(i, key, spec) for key, spec in baseline_specs(model, notes, studies)]
    remote = [n for n, t in enumerate(tasks) if executor is not None and _identified(t[2])]
    args = [(jobs[i][0].regime_, key, spec, *_training_files(jobs[i]))
            for i, key, spec in (tasks[n] for n in remote)]
    # submitted at once, the results come back in submission order, i.e. task order
    pending = iter(executor.map(fit_baseline, *zip(*args, strict=True)) if args else ())
    fits = {n: fit_baseline(jobs[i][0].regime_, key, spec, jobs[i][1], jobs[i][2])
            for n, (i, key, spec) in enumerate(tasks) if n not in remote}
    out: list[dict[str, AoAEstimator]] = [{} for _ in jobs]
    for n, (i, key, _) in enumerate(tasks):
        fitted, msgs = fits[n] if n in fits else next(pending)
        jobs[i][3].extend(msgs)
        if fitted is not None:
            out[i][key] = fitted
    return out


def _identified(spec: Any) -> bool:
    """Is the baseline an identification (a fit configuration) rather than a simple one?"""
    from ..ident import FitConfig

    return isinstance(spec, FitConfig)


def _training_files(job: tuple[Any, Sequence[Flight], Sequence[Flight], list[str]]
                    ) -> tuple[list[Any], list[Any]]:
    """A job's (structure, estimation) flights for a worker: their files when every flight
    has one (files travel better than frames: a worker reads what it needs), else the
    flights."""
    s, e = list(job[1]), list(job[2])
    if all(f.path is not None for f in (*s, *e)):
        return [f.path for f in s], [f.path for f in e]
    return s, e


def compute(inputs: Inputs, *, baselines: bool = True, noise_study: bool = True,
            studies: bool = False, progress: Callable[[], None] | None = None,
            executor: Any = None) -> Assessment:
    """Run every model (and its baselines) on its regime's checked flights.

    ``studies``: also fit the exact-weight and Table-1 study rows (``make paper`` does).
    ``progress`` is called once per assessed flight. ``executor`` (any object with a
    ``concurrent.futures``-style ``map``: a process pool, ``distributed.Client
    .get_executor()``) fits the baselines and runs the flights there; the result is the
    same as without it.
    """
    notes = list(inputs.notes)
    root = inputs.data[inputs.main_label]
    fitted: dict[str, dict[str, Any]] = {}
    envelopes: dict[str, Envelope | None] = {}
    per_regime: list[list[str]] = []  # notes in the order a regime-by-regime run gives them
    jobs = []
    for regime, m in inputs.models.items():
        rn: list[str] = []
        per_regime.append(rn)
        train = inputs.training[regime]
        if train is None or not train[1]:
            rn.append(f"{regime}: training envelope not computed (model's training "
                      f"flights not in {root}); envelope columns left empty")
        envelopes[regime] = _training_envelope(m, train, rn)
        fitted[regime] = {}
        if not baselines:
            continue
        if train is None:
            rn.append(f"{regime}: baselines skipped (model's training flights not in {root})")
            continue
        jobs.append((regime, (m, *train, rn)))
    for (regime, _), preds in zip(jobs, _fit_all([j for _, j in jobs], studies, executor),
                                  strict=True):
        fitted[regime] = preds
    for rn in per_regime:
        notes += rn

    results = _assess_all(inputs, fitted, envelopes, noise_study, notes, progress, executor)
    add_calibrated(results, inputs.models, executor)

    model_info = {r: _model_info(m) for r, m in inputs.models.items()}
    for regime, preds in fitted.items():
        model_info[regime]["baselines"] = {
            k: {
                "label": ESTIMATOR_LABELS[k],
                "n_parameters": int(p.n_parameters_),
                "training_flights": sorted(p.training_flights_),
            }
            for k, p in preds.items()
        }
    return Assessment(
        against=inputs.against,
        target_column=inputs.target_column,
        results=results,
        models=model_info,
        data={k: str(v) for k, v in inputs.data.items()},
        main_label=inputs.main_label,
        notes=notes,
        predictors=dict(inputs.models),
        envelopes=envelopes,
    )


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
    progress: Callable[[], None] | None = None,
    executor: Any = None,
) -> Assessment:
    """Gather and check the inputs (:func:`.inputs.gather`), then :func:`compute` (on
    ``executor`` if given); nothing is written."""
    inputs = gather(models, data_root, against=against, extra_data=extra_data, splits=splits,
                    main_label=main_label)
    return compute(inputs, baselines=baselines, noise_study=noise_study, studies=studies,
                   progress=progress, executor=executor)


def _training_envelope(model, train: tuple[list[Flight], list[Flight]] | None,
                       notes: list[str]) -> Envelope | None:
    """The envelope of the model's estimation flights (None, with a note, if unavailable).

    The estimation flights, not the structure flights: phase (b) fits the coefficients there
    (eq. 20), so they are the range over which the model's numbers were identified.
    """
    if train is None or not train[1]:
        return None
    try:
        return envelope_of(model, train[1])
    except AoaVsError as exc:
        notes.append(f"{model.regime_}: training envelope not computed ({exc})")
        return None


#: Flights per task when an executor runs them (a task carries its flights and models).
CHUNK_FLIGHTS = 8


def _assess_all(inputs: Inputs, fitted: Mapping[str, Mapping[str, Any]],
                envelopes: Mapping[str, Envelope | None], noise_study: bool,
                notes: list[str], progress: Callable[[], None] | None,
                executor: Any) -> list[FlightResult]:
    """:func:`_assess_flight` of every checked flight, here or on ``executor`` in chunks of
    consecutive flights of one model; results and notes in flight order either way."""
    target = inputs.target_column
    tick = progress or (lambda: None)
    items = inputs.flights
    if executor is None:
        out = []
        for label, m, f in items:
            out.append(_assess_flight(label, m, f, fitted[m.regime_], target, noise_study,
                                      notes, envelopes[m.regime_]))
            tick()
        return out
    chunks: list[tuple[Any, list[int]]] = []
    for i, (_, m, _) in enumerate(items):
        if chunks and chunks[-1][0] is m and len(chunks[-1][1]) < CHUNK_FLIGHTS:
            chunks[-1][1].append(i)
        else:
            chunks.append((m, [i]))
    runs = executor.map(estimate_flights, [m for m, _ in chunks],
                        [fitted[m.regime_] for m, _ in chunks],
                        [[items[i][2] for i in idx] for _, idx in chunks],
                        [target] * len(chunks), [noise_study] * len(chunks),
                        [envelopes[m.regime_] for m, _ in chunks])
    results: list[FlightResult] = []
    for (_, idx), outs in zip(chunks, runs, strict=True):
        for i, est in zip(idx, outs, strict=True):
            label, _, f = items[i]
            results.append(_result(label, f, est))
            notes.extend(est.notes)
            tick()
    return results


@dataclass
class Estimated:
    """One flight's estimates and their metrics, computed where the flight is (here or in a
    worker of :func:`compute`'s executor) so that only arrays and numbers travel back."""

    start: int
    target: np.ndarray
    estimates: dict[str, np.ndarray]
    metrics: dict[str, FlightMetrics]
    notes: list[str]
    #: d(estimate)/d(weight scale) over the flight (:func:`aoa_vs.calibration
    #: .weight_sensitivity`), for the calibration; None when the model has none.
    sensitivity: np.ndarray | None = None
    #: The flight against its model's training envelope (None: no envelope).
    envelope: FlightEnvelope | None = None


def estimate_flights(model, preds: Mapping[str, Any], flights: Sequence[Flight], target: str,
                     noise_study: bool, envelope: Envelope | None = None) -> list[Estimated]:
    """:func:`estimate_flight` of each flight (a task of :func:`compute`'s executor)."""
    with blas_threads(requested_threads()):
        return [estimate_flight(model, f, preds, target, noise_study, envelope)
                for f in flights]


def estimate_flight(model, f: Flight, preds: Mapping[str, Any], target: str,
                    noise_study: bool, envelope: Envelope | None = None) -> Estimated:
    """Every estimator's output on one flight from the common start sample, each scored
    against the target; the weight sensitivity the model's calibration will need; the
    flight against ``envelope``, the model's training envelope."""
    start, estimates, notes = _estimates(model, f, preds, target, noise_study)
    y = f.data[target].to_numpy(dtype=float)[start:]
    cal = model_calibration(model)
    sens = None if cal is None else weight_sensitivity(model, f, cal.design.weight_column)
    return Estimated(start=start, target=y, estimates=estimates,
                     metrics={k: flight_metrics(y, v) for k, v in estimates.items()},
                     notes=notes, sensitivity=sens,
                     envelope=None if envelope is None else flight_envelope(envelope, f))


def _estimates(model, f: Flight, preds: Mapping[str, Any], target: str, noise_study: bool
               ) -> tuple[int, dict[str, np.ndarray], list[str]]:
    """Every estimator's output on one flight from the common start sample, and notes."""
    start = max([model.max_lag_, *[p.max_lag_ for p in preds.values()]])
    notes: list[str] = []
    estimates = {VS: _aligned(model, f, start)}
    if noise_study:
        clean = noise_free_view(f, model.required_columns_, model)
        if clean is not None:
            estimates[VS_NOISE_FREE] = _aligned(model, clean, start)
    if target != "alpha_vane_deg":
        estimates[VANE] = f.data["alpha_vane_deg"].to_numpy(dtype=float)[start:]
    for key, p in preds.items():
        try:
            estimates[key] = _aligned(p, f, start)
        except AoaVsError as exc:
            notes.append(f"{f.flight_id}: baseline {key} failed ({exc})")
    return start, estimates, notes


def _result(label: str, f: Flight, est: Estimated) -> FlightResult:
    return FlightResult(flight=f, dataset=label, start=est.start, target=est.target,
                        estimates=est.estimates, metrics=est.metrics,
                        sensitivity=est.sensitivity, envelope=est.envelope)


def _assess_flight(label: str, model, f: Flight, preds: Mapping[str, Any], target: str,
                   noise_study: bool, notes: list[str], envelope: Envelope | None = None
                   ) -> FlightResult:
    """Run the model, its noise-free-input variant, the vane and the baselines on one flight.

    All outputs start at the same sample (the largest lag among them) so they are compared on
    the same instants.
    """
    est = estimate_flight(model, f, preds, target, noise_study, envelope)
    notes.extend(est.notes)
    return _result(label, f, est)


def model_calibration(model: Any) -> Any:
    """The model's :class:`~aoa_vs.calibration.CalibrationSpec`, None without one."""
    from ..calibration import calibration_of

    return calibration_of(model) if getattr(model, "calibration_", None) else None


def add_calibrated(results: Sequence[FlightResult], models: Mapping[str, Any],
                   executor: Any = None) -> None:
    """The calibrated sensor of every flight whose model has a calibration entry.

    The calibration runs from the sensor's start (the flight's first sample) on the model's
    own estimate; :data:`VS_CAL` (calibrated) and :data:`VS_AFTER` (uncalibrated) are scored
    on the same samples, those after the freeze; a refused flight gets neither (its
    :data:`VS_CAL` estimate is NaN throughout). As on board, each airframe
    (:attr:`~aoa_vs.dataset.FlightMeta.airframe`) carries its record over its flights
    (:class:`~aoa_vs.calibration.AirframeRecord`), in the order the flights are listed, per
    dataset and regime (a dataset's report does not depend on the others'). The airframes
    are independent: ``executor`` (``concurrent.futures``-style) runs them side by side.
    """
    specs = {regime: model_calibration(m) for regime, m in models.items()}
    chains: dict[tuple[str, str, str], list[FlightResult]] = {}
    for r in results:
        if specs.get(r.regime) is not None:
            chains.setdefault((r.dataset, r.regime, r.flight.meta.airframe), []).append(r)
    cals = [specs[regime] for _, regime, _ in chains]
    inputs = [[_calibration_inputs(r, models[r.regime], specs[r.regime]) for r in chain]
              for chain in chains.values()]
    mapper = executor.map if executor is not None else map
    for chain, runs in zip(chains.values(), mapper(calibrate_airframe, cals, inputs),
                           strict=True):
        for r, run in zip(chain, runs, strict=True):
            _score_calibrated(r, run)


def _calibration_inputs(r: FlightResult, model: Any, cal: Any) -> CalibrationInputs:
    """The calibration's inputs of an assessed flight, from the sensor's start."""
    full = np.concatenate([np.full(r.start, np.nan), r.estimates[VS]])
    return calibration_inputs(model, r.flight, cal, full, sensitivity=r.sensitivity)


def _score_calibrated(r: FlightResult, run: CalibratedRun) -> None:
    """Attach a flight's calibration and score it on the samples after the window."""
    r.calibration = run
    r.weight_truth = weight_truth(r.flight)
    est = run.estimate_deg[r.start:]
    r.estimates[VS_CAL] = est
    after = np.isfinite(est)
    if after.any():
        r.metrics[VS_CAL] = flight_metrics(r.target[after], est[after])
        r.metrics[VS_AFTER] = flight_metrics(r.target[after], r.estimates[VS][after])


def _model_info(m: VirtualSensor) -> dict[str, Any]:
    return {
        "target": m.target_,
        "max_lag": int(m.max_lag_),
        "n_terms": len(m.terms_),
        "n_parameters": int(m.n_parameters_),
        "required_columns": list(m.required_columns_),
        "n_training_flights": len(m.training_flights_),
        "sample_rate_hz": m.sample_rate_hz_,
    }


def typical_and_worst(results: Sequence[FlightResult], estimator: str = VS):
    """(typical, worst) flights: the median mean-|e| flight and the largest-peak-|e| flight."""
    ranked = sorted(results, key=lambda r: (r.metrics[estimator].mean_abs_error_deg, r.flight_id))
    typical = ranked[(len(ranked) - 1) // 2]
    worst = max(results, key=lambda r: (r.metrics[estimator].peak_abs_error_deg, r.flight_id))
    return typical, worst


