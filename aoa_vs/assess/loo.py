"""Leave-one-manoeuvre-out assessment of a fit configuration on imported flight-test data.

With a handful of real manoeuvres there is no separate validation campaign: each manoeuvre in
turn is held out, the virtual sensor is fitted on the others (both phases) and simulated free
on the held-out one. The errors are those of eqs. (21)-(22) per held-out flight, against the
measured AoA; ``outside_envelope_frac`` says how much of the held-out manoeuvre lies outside the
training envelope of the others (:mod:`aoa_vs.assess.envelope`), i.e. where the error is
extrapolation rather than noise.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dataset import Flight
from ..errors import DataError, SimulationDivergedError
from ..ident import FPNARX, FitConfig
from .envelope import envelope_of, flight_envelope
from .metrics import flight_metrics


@dataclass(frozen=True)
class HeldOut:
    """The virtual sensor fitted without ``flight_id``, run on it."""

    flight_id: str
    mean_abs_error_deg: float  # eq. (21) for this flight (inf if the simulation diverged)
    peak_abs_error_deg: float  # eq. (22) for this flight
    bias_deg: float
    n_terms: int
    diverged: bool = False
    #: share of the flight's samples with a model input outside the envelope of the flights
    #: the model was fitted on (NaN when not evaluated)
    outside_envelope_frac: float = math.nan

    def cell(self) -> str:
        """``MSE / PSE`` for a table (``diverged`` where the simulation left its bound)."""
        if self.diverged:
            return "diverged"
        return f"{self.mean_abs_error_deg:.3f} / {self.peak_abs_error_deg:.2f}"


def leave_one_out(flights: Sequence[Flight], config: FitConfig) -> list[HeldOut]:
    """Hold out each flight in turn, fit ``config`` on the rest, simulate the held-out one."""
    if len(flights) < 2:
        raise DataError(f"leave-one-out needs at least 2 flights, got {len(flights)}")
    out = []
    for i, held in enumerate(flights):
        train = [f for j, f in enumerate(flights) if j != i]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # rank warnings: the table is the result here
            model = FPNARX(config).fit(train, train)
        frac = flight_envelope(envelope_of(model, train), held).outside_frac
        y = held.data[config.target].to_numpy()[model.max_lag_:]
        try:
            m = flight_metrics(y, model.simulate(held))
        except SimulationDivergedError:
            out.append(HeldOut(held.flight_id, math.inf, math.inf, math.nan,
                               len(model.terms_), diverged=True, outside_envelope_frac=frac))
            continue
        out.append(HeldOut(held.flight_id, m.mean_abs_error_deg, m.peak_abs_error_deg,
                           m.bias_deg, len(model.terms_), outside_envelope_frac=frac))
    return out


def in_sample(flights: Sequence[Flight], config: FitConfig) -> list[HeldOut]:
    """Fit ``config`` on all flights and simulate each of them: the floor of :func:`leave_one_out`
    (what the model structure cannot represent even on data it has seen)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = FPNARX(config).fit(list(flights), list(flights))
    env = envelope_of(model, list(flights))
    out = []
    for f in flights:
        m = flight_metrics(f.data[config.target].to_numpy()[model.max_lag_:], model.simulate(f))
        out.append(HeldOut(f.flight_id, m.mean_abs_error_deg, m.peak_abs_error_deg, m.bias_deg,
                           len(model.terms_),
                           outside_envelope_frac=flight_envelope(env, f).outside_frac))
    return out


def worst(results: Sequence[HeldOut]) -> tuple[float, float]:
    """(max MSE, max PSE) over the held-out flights: eqs. (21)-(22) over the set."""
    return (max(r.mean_abs_error_deg for r in results),
            max(r.peak_abs_error_deg for r in results))


def markdown_table(rows: dict[str, list[HeldOut]]) -> str:
    """One line per configuration, one ``MSE / PSE`` column per held-out flight."""
    ids = [r.flight_id for r in next(iter(rows.values()))]
    head = "| configuration | terms | " + " | ".join(ids) + " |"
    lines = [head, "|" + "---|" * (len(ids) + 2)]
    for label, res in rows.items():
        terms = sorted({r.n_terms for r in res})
        cells = " | ".join(r.cell() for r in res)
        lines.append(f"| {label} | {'/'.join(map(str, terms))} | {cells} |")
    return "\n".join(lines)


def finite_or_none(x: float) -> float | None:
    """JSON-friendly: inf/NaN become None."""
    return float(x) if np.isfinite(x) else None
