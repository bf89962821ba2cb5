"""Everything ``validate`` reads, checked before any computing starts.

:func:`gather` loads the models and every flight to assess (and the models' training flights,
which the baselines and the training envelope need) and checks each one against its model:
columns, sample rate, length. Bad input therefore fails before any simulation, naming the file.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..dataset import Flight, list_flight_files, load_flights, read_flights, regimes_present
from ..errors import ConfigError, ModelError
from ..estimator import VirtualSensor

#: ``against`` choice -> (column, description).
TARGETS = {
    "true": ("alpha_true_deg", "true aerodynamic AoA (simulation truth, aero/alpha-deg)"),
    "vane": ("alpha_vane_deg", "measured AoA vane signal"),
}
DEFAULT_SPLITS = ("estimation", "validation")


@dataclass
class Inputs:
    """The checked inputs of an assessment: models by regime, flights, training flights."""

    against: str
    target_column: str
    models: dict[str, Any]
    data: dict[str, Path]
    main_label: str
    flights: list[tuple[str, Any, Flight]]
    #: Per regime, the model's (structure, estimation) flights, or None if not in the data.
    training: dict[str, tuple[list[Flight], list[Flight]] | None]
    notes: list[str]


def gather(
    models: Sequence,
    data_root: str | Path,
    *,
    against: str = "true",
    extra_data: Mapping[str, str | Path] | None = None,
    splits: Sequence[str] = DEFAULT_SPLITS,
    main_label: str = "main",
) -> Inputs:
    """Load and check every model and flight an assessment needs (module docstring)."""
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
    training = {regime: _training_flights(m, root, loaded) for regime, m in by_regime.items()}
    return Inputs(against=against, target_column=target, models=by_regime, data=data,
                  main_label=main_label, flights=flights, training=training, notes=notes)


def _as_model(m):
    if isinstance(m, str | Path):
        from ..ident import load_model

        return load_model(m)
    return m



def check_flight(model: VirtualSensor, flight: Flight, target: str) -> None:
    """Refuse a flight the model cannot be run on: one line naming the flight and the problem."""
    needed = [*model.required_columns_, target, "alpha_true_deg", "alpha_vane_deg"]
    missing = [c for c in dict.fromkeys(needed) if c not in flight.data.columns]
    if missing:
        raise ModelError(
            f"{flight.source}: missing column(s) {', '.join(missing)} needed by the "
            f"{model.regime_} model"
        )
    rate = model.sample_rate_hz_
    if not math.isclose(float(rate), flight.meta.sample_rate_hz):
        raise ModelError(
            f"{flight.source}: sampled at {flight.meta.sample_rate_hz:g} Hz, the "
            f"{model.regime_} model was fitted at {float(rate):g} Hz"
        )
    if len(flight) <= model.max_lag_:
        raise ModelError(
            f"{flight.source}: {len(flight)} sample(s), shorter than the model's "
            f"{model.max_lag_} lag(s)"
        )



def _training_flights(
    model: VirtualSensor, root: Path,
    loaded: Mapping[tuple[str, str], list[Flight]] | None = None,
) -> tuple[list[Flight], list[Flight]] | None:
    """The model's (structure, estimation) flights from ``root``; None if absent.

    ``loaded`` holds the (regime, split) flight lists already read for the assessment, so the
    estimation flights are not read twice.
    """
    loaded = loaded or {}

    def read(split: str) -> list[Flight]:
        hit = loaded.get((model.regime_, split))
        return hit if hit is not None else load_flights(root, model.regime_, split)

    s_ids, e_ids = model.structure_flights_, model.estimation_flights_
    if not e_ids:
        return None
    pool = {f.flight_id: f for s in ("structure", "estimation") for f in read(s)}
    if not set(s_ids) | set(e_ids) <= set(pool):
        return None
    return [pool[i] for i in s_ids], [pool[i] for i in e_ids]



def _load_checked(data: Mapping[str, Path], by_regime: Mapping[str, Any],
                  splits: Sequence[str], target: str, notes: list[str]):
    """Every (label, model, flight) to assess, each checked before any output exists, in
    the listed order (the first bad flight is the one named)."""
    plan: list[tuple[str, Any, Path]] = []
    for label, droot in data.items():
        here = regimes_present(droot)
        for regime, m in by_regime.items():
            if regime not in here:
                notes.append(f"{label}: no {regime} flights")
                continue
            for split in splits:
                plan += [(label, m, p) for p in list_flight_files(droot, regime, split)]
    out: list[tuple[str, Any, Flight]] = []
    for (label, m, _), f in zip(plan, read_flights([p for *_, p in plan]), strict=True):
        check_flight(m, f, target)
        out.append((label, m, f))
    return out
