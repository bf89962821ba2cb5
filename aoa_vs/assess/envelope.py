"""Training envelope of a virtual sensor: which samples of a flight lie outside it, and where.

A data-driven model is only identified inside the range of the signals it was fitted on; the
polynomial terms and the scheduling basis (eqs. 1, 7, 10) extrapolate outside it without any
warning. :func:`envelope_of` takes the signals the model really reads (the raw input signals
of its terms, its scheduling signals, derived signals computed as the model computes them)
and records their range over the training flights; :func:`outside` marks the samples of
another flight beyond it, per signal; :func:`flight_envelope` condenses that into the line a
flight-test engineer reads: share of the flight outside, the signal most often outside, how
far at worst.

The bounds are the 0.1 and 99.9 percentiles of the pooled training samples, not min/max: a
measured channel's extremes are often a single spike or noise, and one such sample would
widen the envelope to values the model never really saw. At 25 to 50 Hz a 0.1 % tail is a few
samples per minute of flight, so a real manoeuvre edge still counts. A sample is outside when
it is beyond a bound by more than ``margin`` times the span (default 5 %), so that the noise
of a repeated manoeuvre does not flag it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..dataset import Flight
from ..errors import DataError
from ..estimator import VirtualSensor
from ..ident.candidates import signal_arrays

#: Percentiles (%) of the pooled training samples taken as the envelope's bounds.
BOUND_PERCENTILES = (0.1, 99.9)
#: Default tolerance beyond each bound, as a fraction of the span ``high - low``.
DEFAULT_MARGIN = 0.05
#: A flight is reported as outside the envelope when more than this share of it is.
REPORT_FRACTION = 0.05


@dataclass(frozen=True)
class Envelope:
    """Per-signal bounds (physical units) over a model's training flights.

    ``signals``, ``low`` and ``high`` are parallel tuples; ``derived`` holds the expression of
    every derived signal among ``signals`` (as in :class:`aoa_vs.ident.FitConfig`), so a flight
    is checked on the same signal values the model computes from it.
    """

    signals: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    margin: float = DEFAULT_MARGIN
    derived: Mapping[str, str] = field(default_factory=dict)
    flights: tuple[str, ...] = ()
    n_samples: int = 0

    def __post_init__(self) -> None:
        if not len(self.signals) == len(self.low) == len(self.high):
            raise DataError("envelope: signals, low and high differ in length")
        if not self.margin >= 0:
            raise DataError(f"envelope: margin must be >= 0, got {self.margin!r}")
        object.__setattr__(self, "derived", dict(self.derived))

    @property
    def span(self) -> np.ndarray:
        """``high - low`` per signal."""
        return np.asarray(self.high, float) - np.asarray(self.low, float)

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) limits per signal: the bounds widened by ``margin`` spans."""
        pad = self.margin * self.span
        return np.asarray(self.low, float) - pad, np.asarray(self.high, float) + pad

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (bounds per signal, margin, percentiles, training flights)."""
        return {
            "signals": {s: {"low": float(lo), "high": float(hi)}
                        for s, lo, hi in zip(self.signals, self.low, self.high, strict=True)},
            "bound_percentiles": list(BOUND_PERCENTILES),
            "margin_of_span": self.margin,
            "derived": dict(self.derived),
            "training_flights": list(self.flights),
            "n_samples": self.n_samples,
        }


@dataclass(frozen=True)
class FlightEnvelope:
    """How much of one flight lies outside an :class:`Envelope`.

    ``outside_frac``: share of samples with at least one signal outside; ``fractions``: share
    per signal; ``signal``: the signal most often outside (None if none is); ``excess_span``:
    the largest distance beyond a bound (not the widened limit) over the samples outside, in
    spans of that signal (0 when nothing is outside, inf for a signal constant in training).
    """

    flight_id: str
    outside_frac: float
    fractions: Mapping[str, float]
    signal: str | None
    excess_span: float

    def to_dict(self) -> dict[str, Any]:
        return {"flight_id": self.flight_id, "outside_frac": self.outside_frac,
                "signal": self.signal, "excess_span": self.excess_span,
                "fractions": dict(self.fractions)}


def model_signals(model: VirtualSensor) -> tuple[tuple[str, ...], dict[str, str]]:
    """(signals, derived expressions) a fitted sensor reads from a flight, target excluded.

    ``required_signals_``: the inputs of its selected terms and its scheduling signals, derived
    ones by name. The target is left out: it is what the sensor replaces, so an operational
    flight has none.
    """
    names = model.required_signals_
    derived = dict(model.config_.derived) if model.config_ is not None else {}
    sig = tuple(s for s in names if s != model.target_)
    if not sig:
        raise DataError("envelope: the model reads no input signal")
    return sig, {s: derived[s] for s in sig if s in derived}


def _signals(flight: Flight, signals: Sequence[str], derived: Mapping[str, str]
             ) -> dict[str, np.ndarray]:
    return signal_arrays(flight.data, signals, flight.source, DataError, derived)


def envelope_of(model: VirtualSensor, flights: Sequence[Flight], margin: float = DEFAULT_MARGIN
                ) -> Envelope:
    """The envelope of ``model``'s signals over ``flights`` (its training flights).

    Missing columns or NaN values raise :class:`DataError` naming the flight and column.
    """
    signals, derived = model_signals(model)
    return envelope_of_signals(signals, flights, margin=margin, derived=derived)


def envelope_of_signals(signals: Sequence[str], flights: Sequence[Flight],
                        margin: float = DEFAULT_MARGIN,
                        derived: Mapping[str, str] | None = None) -> Envelope:
    """The envelope of the named signals (columns or ``derived`` ones) over ``flights``."""
    if not flights:
        raise DataError("envelope: no training flights given")
    derived = dict(derived or {})
    arrays = [_signals(f, signals, derived) for f in flights]
    pooled = {s: np.concatenate([a[s] for a in arrays]) for s in signals}
    n = len(next(iter(pooled.values())))
    if n == 0:
        raise DataError("envelope: the training flights have no samples")
    lo, hi = BOUND_PERCENTILES
    low = tuple(float(np.percentile(pooled[s], lo)) for s in signals)
    high = tuple(float(np.percentile(pooled[s], hi)) for s in signals)
    return Envelope(tuple(signals), low, high, margin=margin, derived=derived,
                    flights=tuple(f.flight_id for f in flights), n_samples=int(n))


def _excess(envelope: Envelope, flight: Flight) -> tuple[np.ndarray, np.ndarray]:
    """(outside, excess): per signal and sample, beyond the limits?, distance beyond bounds."""
    arr = _signals(flight, envelope.signals, envelope.derived)
    x = np.vstack([arr[s] for s in envelope.signals])  # (n_signals, n_samples)
    lower, upper = envelope.limits()
    out = (x < lower[:, None]) | (x > upper[:, None])
    below = np.asarray(envelope.low, float)[:, None] - x
    above = x - np.asarray(envelope.high, float)[:, None]
    return out, np.maximum(np.maximum(below, above), 0.0)


def outside(envelope: Envelope, flight: Flight) -> tuple[np.ndarray, dict[str, float]]:
    """(mask, fractions): samples with any signal outside, and the share outside per signal."""
    out, _ = _excess(envelope, flight)
    n = out.shape[1]
    fractions = {s: float(out[i].sum()) / n if n else 0.0
                 for i, s in enumerate(envelope.signals)}
    return out.any(axis=0), fractions


def flight_envelope(envelope: Envelope, flight: Flight) -> FlightEnvelope:
    """The per-flight summary of :func:`outside` (see :class:`FlightEnvelope`)."""
    out, excess = _excess(envelope, flight)
    n = out.shape[1]
    counts = out.sum(axis=1)
    fractions = {s: float(counts[i]) / n if n else 0.0 for i, s in enumerate(envelope.signals)}
    if not counts.any():
        return FlightEnvelope(flight.flight_id, 0.0, fractions, None, 0.0)
    # most often outside; ties go to the signal listed first (the model's own order)
    signal = envelope.signals[int(np.argmax(counts))]
    worst = 0.0
    for i, span in enumerate(envelope.span):
        if counts[i]:
            e = float(excess[i][out[i]].max())
            worst = max(worst, e / span if span > 0 else math.inf)
    return FlightEnvelope(flight.flight_id, float(out.any(axis=0).sum()) / n, fractions,
                          signal, worst)


__all__ = [
    "BOUND_PERCENTILES",
    "DEFAULT_MARGIN",
    "REPORT_FRACTION",
    "Envelope",
    "FlightEnvelope",
    "envelope_of",
    "envelope_of_signals",
    "flight_envelope",
    "model_signals",
    "outside",
]
