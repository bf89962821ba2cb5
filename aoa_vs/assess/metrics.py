"""Figures of merit of a virtual sensor (paper section 5, eqs. 4-5 and 21-22).

All functions are pure and work on arrays in degrees. The simulation error is
``e[t] = y[t] - y_sim[t]`` (eq. 4): positive when the sensor reads low.

Note on names: the paper's "MSE" is the *Mean (absolute) Simulation Error* (eq. 21), not a mean
squared error, so it is called ``max_mean_abs_error_deg`` here; its "PSE" (eq. 22) is
``max_peak_abs_error_deg``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

#: Keys of :func:`aggregate_metrics`, in the order the report shows them.
SUMMARY_KEYS = (
    "n_flights",
    "max_mean_abs_error_deg",
    "max_peak_abs_error_deg",
    "mean_nmse_pct",
    "rms_error_deg",
    "bias_deg",
    "alpha_min_deg",
    "alpha_max_deg",
    "alpha_range_deg",
)


@dataclass(frozen=True)
class FlightMetrics:
    """Error statistics of one flight (degrees unless the name says otherwise)."""

    n_samples: int
    mean_abs_error_deg: float
    peak_abs_error_deg: float
    nmse_pct: float
    rms_error_deg: float
    bias_deg: float
    error_std_deg: float
    alpha_min_deg: float
    alpha_max_deg: float

    def as_dict(self) -> dict[str, float | int]:
        # the fields are plain numbers: no need for asdict's recursive deep copy, which cost
        # a second of a paper run (thousands of flights x estimators, summary and table)
        return {name: getattr(self, name) for name in _METRIC_FIELDS}


_METRIC_FIELDS = tuple(f.name for f in fields(FlightMetrics))


def simulation_error(y: np.ndarray, y_sim: np.ndarray) -> np.ndarray:
    """Simulation error e[t] = y[t] - y_sim[t] (eq. 4)."""
    y = np.asarray(y, dtype=float)
    y_sim = np.asarray(y_sim, dtype=float)
    if y.shape != y_sim.shape:
        raise ValueError(f"shape mismatch: actual {y.shape}, simulated {y_sim.shape}")
    return y - y_sim


def mean_abs_error(e: np.ndarray) -> float:
    """Mean absolute simulation error of one flight (the inner term of eq. 21)."""
    return float(np.mean(np.abs(e)))


def peak_abs_error(e: np.ndarray) -> float:
    """Peak absolute simulation error of one flight (the inner term of eq. 22)."""
    return float(np.max(np.abs(e)))


def nmse_pct(y: np.ndarray, e: np.ndarray) -> float:
    """Normalised mean square simulation error ||e||^2 / ||y||^2 x 100 % (eq. 5)."""
    den = float(np.dot(y, y))
    return float(100.0 * np.dot(e, e) / den) if den > 0.0 else float("inf")


def flight_metrics(y: np.ndarray, y_sim: np.ndarray) -> FlightMetrics:
    """All per-flight statistics of the virtual sensor output ``y_sim`` against ``y``."""
    y = np.asarray(y, dtype=float)
    e = simulation_error(y, y_sim)
    if e.size == 0:
        raise ValueError("no samples to assess")
    return FlightMetrics(
        n_samples=int(e.size),
        mean_abs_error_deg=mean_abs_error(e),
        peak_abs_error_deg=peak_abs_error(e),
        nmse_pct=nmse_pct(y, e),
        rms_error_deg=float(np.sqrt(np.mean(e * e))),
        bias_deg=float(np.mean(e)),
        error_std_deg=float(np.std(e)),
        alpha_min_deg=float(np.min(y)),
        alpha_max_deg=float(np.max(y)),
    )


def max_mean_abs_error(errors: Sequence[np.ndarray]) -> float:
    """The paper's MSE (eq. 21): max over flights k of mean_t |e_k[t]|, in degrees."""
    return max(mean_abs_error(e) for e in errors)


def max_peak_abs_error(errors: Sequence[np.ndarray]) -> float:
    """The paper's PSE (eq. 22): max over flights k and time t of |e_k[t]|, in degrees."""
    return max(peak_abs_error(e) for e in errors)


def aggregate_metrics(per_flight: Sequence[FlightMetrics | Mapping[str, float]]) -> dict:
    """Combine per-flight statistics into one row of the summary (one regime and split).

    The RMS error and bias are pooled over all samples of all flights (flights weighted by
    their length), the NMSE is the mean over flights, MSE/PSE are the maxima of eqs. 21-22, and
    the AoA working range spans every flight.
    """
    rows = [m.as_dict() if isinstance(m, FlightMetrics) else dict(m) for m in per_flight]
    if not rows:
        raise ValueError("no flights to aggregate")
    n = np.array([r["n_samples"] for r in rows], dtype=float)
    rms = np.array([r["rms_error_deg"] for r in rows])
    bias = np.array([r["bias_deg"] for r in rows])
    lo = min(r["alpha_min_deg"] for r in rows)
    hi = max(r["alpha_max_deg"] for r in rows)
    return {
        "n_flights": len(rows),
        "max_mean_abs_error_deg": max(r["mean_abs_error_deg"] for r in rows),
        "max_peak_abs_error_deg": max(r["peak_abs_error_deg"] for r in rows),
        "mean_nmse_pct": float(np.mean([r["nmse_pct"] for r in rows])),
        "rms_error_deg": float(np.sqrt(np.sum(n * rms**2) / np.sum(n))),
        "bias_deg": float(np.sum(n * bias) / np.sum(n)),
        "alpha_min_deg": float(lo),
        "alpha_max_deg": float(hi),
        "alpha_range_deg": float(hi - lo),
    }


def binned_abs_error(
    x: np.ndarray, e: np.ndarray, n_bins: int = 12, min_count: int = 20
) -> dict[str, np.ndarray]:
    """Statistics of |e| in equal-width bins of ``x`` (for error-vs-AoA/airspeed plots).

    Returns bin centres, sample counts, mean |e|, 95th percentile and max |e| per bin; bins with
    fewer than ``min_count`` samples get NaN statistics (too few to mean anything).
    """
    x = np.asarray(x, dtype=float)
    a = np.abs(np.asarray(e, dtype=float))
    edges = np.linspace(np.min(x), np.max(x), n_bins + 1)
    if edges[0] == edges[-1]:
        edges = np.array([edges[0] - 0.5, edges[0] + 0.5])
    idx = np.clip(np.digitize(x, edges[1:-1]), 0, len(edges) - 2)
    k = len(edges) - 1
    count = np.bincount(idx, minlength=k)
    mean = np.full(k, np.nan)
    p95 = np.full(k, np.nan)
    peak = np.full(k, np.nan)
    for b in range(k):
        if count[b] >= min_count:
            sel = a[idx == b]
            mean[b] = sel.mean()
            p95[b] = np.percentile(sel, 95)
            peak[b] = sel.max()
    return {
        "centre": 0.5 * (edges[:-1] + edges[1:]),
        "count": count,
        "mean_abs": mean,
        "p95_abs": p95,
        "max_abs": peak,
    }


def band_rms(e: np.ndarray, sample_rate_hz: float, bands_hz: Sequence[tuple[float, float]]):
    """RMS of ``e`` in frequency bands (periodogram), to tell bias from broadband noise.

    Returns one RMS value (deg) per ``(f_lo, f_hi)`` band; the bands' squares sum to the mean
    square of ``e`` when they tile [0, Nyquist].
    """
    e = np.asarray(e, dtype=float)
    n = e.size
    spec = np.abs(np.fft.rfft(e)) ** 2 / n**2
    spec[1:] *= 2.0
    if n % 2 == 0:
        spec[-1] /= 2.0
    f = np.fft.rfftfreq(n, d=1.0 / sample_rate_hz)
    out = []
    for lo, hi in bands_hz:
        sel = (f >= lo) & (f < hi) if hi < f[-1] else (f >= lo)
        out.append(float(np.sqrt(spec[sel].sum())))
    return out
