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

from ..dataset import Flight
from ..errors import AoaVsError, ModelError
from ..estimator import AoAEstimator, VirtualSensor
from ..flightgen.sensors import true_name
from . import baselines as bl
from .calibrated import VS_AFTER, VS_CAL, CalibratedRun, calibrated_run, weight_truth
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



def fit_baselines(
    model: VirtualSensor, structure: Sequence[Flight], estimation: Sequence[Flight],
    notes: list[str], studies: bool = False,
) -> dict[str, AoAEstimator]:
    """Fit every baseline on the flights the model was trained on; notes say what was skipped.

    ``studies`` adds the study rows of :func:`aoa_vs.assess.baselines.study_configs` (the
    exact-weight variant of the model and the paper's Table-1 configuration).
    """
    out: dict[str, AoAEstimator] = {}
    cfg = model.config_
    if cfg is None:
        notes.append(f"{model.regime_}: identified baselines skipped (the model carries no "
                     "fit configuration)")
    else:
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
    target = model.target_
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



def compute(inputs: Inputs, *, baselines: bool = True, noise_study: bool = True,
            studies: bool = False, progress: Callable[[], None] | None = None) -> Assessment:
    """Run every model (and its baselines) on its regime's checked flights.

    ``studies``: also fit the exact-weight and Table-1 study rows (``make paper`` does).
    ``progress`` is called once per assessed flight.
    """
    notes = list(inputs.notes)
    root = inputs.data[inputs.main_label]
    fitted: dict[str, dict[str, Any]] = {}
    envelopes: dict[str, Envelope | None] = {}
    for regime, m in inputs.models.items():
        train = inputs.training[regime]
        if train is None or not train[1]:
            notes.append(f"{regime}: training envelope not computed (model's training "
                         f"flights not in {root}); envelope columns left empty")
        envelopes[regime] = _training_envelope(m, train, notes)
        fitted[regime] = {}
        if not baselines:
            continue
        if train is None:
            notes.append(f"{regime}: baselines skipped (model's training flights not in {root})")
            continue
        fitted[regime] = fit_baselines(m, *train, notes, studies=studies)

    results = []
    for label, m, f in inputs.flights:
        results.append(_assess_flight(label, m, f, fitted[m.regime_], inputs.target_column,
                                      noise_study, notes))
        if progress is not None:
            progress()
    for r in results:
        env = envelopes[r.regime]
        if env is not None:
            r.envelope = flight_envelope(env, r.flight)
    add_calibrated(results, inputs.models)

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
) -> Assessment:
    """Gather and check the inputs (:func:`.inputs.gather`), then :func:`compute`; nothing is
    written."""
    inputs = gather(models, data_root, against=against, extra_data=extra_data, splits=splits,
                    main_label=main_label)
    return compute(inputs, baselines=baselines, noise_study=noise_study, studies=studies,
                   progress=progress)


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


def model_calibration(model: Any) -> Any:
    """The model's :class:`~aoa_vs.runtime.calibration.CalibrationSpec`, None without one."""
    from ..runtime.calibration import calibration_of

    return calibration_of(model) if getattr(model, "calibration_", None) else None


def add_calibrated(results: Sequence[FlightResult], models: Mapping[str, Any]) -> None:
    """The calibrated sensor of every flight whose model has a calibration entry.

    The calibration runs from the sensor's start (the flight's first sample) on the model's
    own estimate; :data:`VS_CAL` (calibrated) and :data:`VS_AFTER` (uncalibrated) are scored
    on the same samples, those after the freeze; a refused flight gets neither (its
    :data:`VS_CAL` estimate is NaN throughout).
    """
    specs = {regime: model_calibration(m) for regime, m in models.items()}
    for r in results:
        cal = specs.get(r.regime)
        if cal is None:
            continue
        model = models[r.regime]
        full = np.concatenate([np.full(r.start, np.nan), r.estimates[VS]])
        run = calibrated_run(model, r.flight, cal, full)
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


