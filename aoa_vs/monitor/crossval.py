"""Out-of-fold virtual-sensor residuals for the monitor's calibration.

A model fits its own training flights better than flights it has not seen, so a noise model
(AR(1) phi, innovation deviation, auto inflation) estimated on its in-sample residuals is too
optimistic for the flights it will monitor. Cross-validation removes that bias: the training
flights are split into K folds, the model is refitted on the other K - 1 folds with the same
configuration and the *same selected regressors* (a fixed structure, so phase (a) is skipped and
only the pooling of phase (b), eqs. 12-20, is redone), and each held-out flight is simulated by
the model that did not see it. Term selection is not cross-validated: its optimism is small next
to that of the coefficients on 40 flights, and redoing it would change the model being
calibrated.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from ..dataset import Flight
from ..errors import ConfigError, DataError
from .evaluate import VirtualSensor, model_virtual_sensor

#: Where the calibration residuals come from: out-of-fold ("cv") or the fitted model ("in-sample").
CALIBRATION_RESIDUALS = ("cv", "in-sample")
DEFAULT_FOLDS = 5


def assign_folds(model: Any, folds: int) -> dict[str, int]:
    """Training flight id -> fold, round-robin over the sorted ids of each role (structure,
    then estimation), so every fold loses its share of both."""
    out: dict[str, int] = {}
    for ids in (model.structure_flights_, model.estimation_flights_):
        for j, fid in enumerate(sorted(set(ids) - set(out))):
            out[fid] = j % folds
    return out


def refit_config(model: Any) -> Any:
    """The model's configuration with its selected regressors (and chosen scheduling orders)
    fixed: a refit redoes the pooling only."""
    cfg = model.config_
    changes: dict[str, Any] = {"terms": tuple(model.terms_)}
    if cfg.scheduling_orders != "fixed":
        changes["scheduling"] = {k: int(model.scheduling_.get(k, 0)) for k in cfg.scheduling}
        changes["scheduling_orders"] = "fixed"
    return cfg.replace(**changes)


def refit(model: Any, flights: dict[str, Flight], exclude: frozenset[str] = frozenset()) -> Any:
    """``model`` refitted (fixed structure) on its training flights except ``exclude``."""
    from ..ident import FPNARX

    struct = [flights[f] for f in model.structure_flights_ if f not in exclude]
    est = [flights[f] for f in model.estimation_flights_ if f not in exclude]
    return FPNARX(refit_config(model)).fit(struct, est)


def cross_validated_sensor(
    model: Any,
    flights: Sequence[Flight],
    folds: int = DEFAULT_FOLDS,
    *,
    source: str,
    progress: Callable[[str], None] | None = None,
) -> VirtualSensor:
    """A virtual sensor that simulates each training flight with the model refitted without
    its fold (other flights: ``model`` itself); :func:`cross_validated_models` checks."""
    model_for = cross_validated_models(model, flights, folds, source=source, progress=progress)
    return lambda flight: model_virtual_sensor(model_for(flight))(flight)


def cross_validated_models(
    model: Any,
    flights: Sequence[Flight],
    folds: int = DEFAULT_FOLDS,
    *,
    source: str,
    progress: Callable[[str], None] | None = None,
) -> Callable[[Flight], Any]:
    """``flight -> the model that did not see it``: each training flight's fold's refit, any
    other flight ``model`` itself.

    Raises :class:`DataError` if a training flight is missing from ``flights`` or the flights
    are not the data the model was fitted on (its data fingerprint).
    """
    say = progress or (lambda _m: None)
    ids = list(model.training_flights_)
    if not 2 <= folds <= len(ids):
        raise ConfigError(f"folds must be between 2 and the model's {len(ids)} training "
                          f"flights, got {folds}")
    by_id = {f.flight_id: f for f in flights}
    missing = [f for f in ids if f not in by_id]
    if missing:
        raise DataError(
            f"{source}: the model's training flight {missing[0]} is not among the calibration "
            f"flights ({len(missing)} of {len(ids)} missing); cross-validated calibration "
            "refits on them: give their dataset (--calibration DIR, --calibration-split) or "
            "use --calibration-residuals in-sample")
    full = refit(model, by_id)
    if full.fingerprint_ != model.fingerprint_:
        raise DataError(f"{source}: the calibration flights named like the model's training "
                        "flights are not the data it was fitted on (data fingerprint differs)")
    fold = assign_folds(model, folds)
    say(f"cross-validated calibration: refitting on {folds} folds of {len(ids)} training flights")
    refits = [refit(model, by_id, frozenset(f for f, k in fold.items() if k == i))
              for i in range(folds)]

    def model_for(flight: Flight) -> Any:
        k = fold.get(flight.flight_id)
        return model if k is None else refits[k]

    return model_for
