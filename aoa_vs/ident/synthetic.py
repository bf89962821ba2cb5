"""Synthetic flights with known structure and coefficients (tests, benchmarks, examples).

The input signals are smooth random processes (low-pass filtered noise around per-flight
operating points) under the contract's column names; the target is whatever function of them
the caller supplies, so the true terms and coefficients are known exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
import scipy.signal

from ..dataset import PAPER_INPUTS, Flight, FlightMeta

#: Per input: (typical mean, spread of the per-flight operating point, within-flight std).
SIGNAL_LEVELS: dict[str, tuple[float, float, float]] = {
    "az_g": (-1.0, 0.05, 0.15),
    "ax_g": (0.05, 0.02, 0.03),
    "qbar_psf": (60.0, 10.0, 6.0),
    "tas_kt": (130.0, 10.0, 5.0),
    "elevator_deg": (-3.0, 1.0, 2.0),
    "stabilizer_deg": (-2.0, 1.0, 0.3),
    "theta_deg": (3.0, 1.0, 3.0),
    "gross_weight_lbs": (80000.0, 8000.0, 0.0),
}

System = Callable[[Mapping[str, np.ndarray], np.random.Generator], np.ndarray]


def smooth_noise(n: int, rng: np.random.Generator, pole: float = 0.97) -> np.ndarray:
    """Unit-variance first-order low-pass filtered white noise (stationary start)."""
    e = rng.standard_normal(n) * np.sqrt(1.0 - pole**2)
    e[0] = rng.standard_normal()  # stationary start
    return scipy.signal.lfilter([1.0], [1.0, -pole], e)


def make_signals(n: int, rng: np.random.Generator, names: Sequence[str] = PAPER_INPUTS,
                 pole: float = 0.97,
                 levels: Mapping[str, tuple[float, float, float]] | None = None
                 ) -> dict[str, np.ndarray]:
    """Input signals: per-flight level ``mean + spread * N(0,1)`` plus smooth noise of ``std``."""
    out = {}
    table = {**SIGNAL_LEVELS, **(levels or {})}
    for name in names:
        mean, spread, std = table.get(name, (0.0, 0.5, 1.0))
        level = mean + spread * rng.standard_normal()
        out[name] = level + std * smooth_noise(n, rng, pole)
    return out


def make_flights(
    system: System,
    n_flights: int,
    n_samples: int,
    *,
    seed: int = 0,
    rate_hz: float = 50.0,
    regime: str = "landing",
    split: str = "estimation",
    inputs: Sequence[str] = PAPER_INPUTS,
    pole: float = 0.97,
    levels: Mapping[str, tuple[float, float, float]] | None = None,
    prefix: str = "syn",
) -> list[Flight]:
    """``n_flights`` in-memory flights whose ``alpha_vane_deg`` (= ``alpha_true_deg``) is
    ``system(signals, rng)``."""
    rng = np.random.default_rng(seed)
    flights = []
    for k in range(n_flights):
        sig = make_signals(n_samples, rng, inputs, pole, levels)
        y = np.asarray(system(sig, rng), dtype=np.float64)
        data = {"time_s": np.arange(n_samples) / rate_hz, "alpha_true_deg": y,
                "alpha_vane_deg": y.copy()}
        data.update(sig)
        meta = FlightMeta(flight_id=f"{prefix}{k:04d}", regime=regime, split=split,
                          sample_rate_hz=rate_hz, aircraft="synthetic", seed=seed,
                          conditions={})
        flights.append(Flight(data=pd.DataFrame(data), meta=meta))
    return flights


# --------------------------------------------------------------------------- known FP system
#: The known functionally pooled system of issue 15: six terms among the Table-1 candidates
#: (paper inputs, lags 0..1, degree 2) whose parameters are linear in ``ax_g`` and quadratic
#: in ``tas_kt`` (eq. 7): ``theta_i = a_i0 + a_i1 u + a_i2 v + a_i3 v^2`` with
#: ``u = (ax_g - 0.05) / 0.03`` and ``v = (tas_kt - 130) / 10``, raw units (deg per unit of
#: the monomial). The vane reads it with 0.02 deg of white noise.
FP_SYSTEM: dict[str, tuple[float, float, float, float]] = {
    "1": (4.0, 0.5, 1.0, 0.3),
    "az_g[t-1]": (-3.0, -0.5, 0.6, -0.2),
    "qbar_psf[t]": (-0.05, 0.01, 0.01, 0.004),
    "elevator_deg[t]": (0.3, 0.05, -0.05, 0.02),
    "theta_deg[t-1]": (0.2, -0.03, 0.04, -0.01),
    "az_g[t]*qbar_psf[t]": (-0.05, 0.01, -0.008, 0.003),
}
FP_NOISE_DEG = 0.02


def fp_system(s: Mapping[str, np.ndarray]) -> np.ndarray:
    """Noise-free output of :data:`FP_SYSTEM` (the first sample, lacking a lag, repeats the
    second)."""
    from .candidates import parse_term

    n = len(s["tas_kt"])
    u = (s["ax_g"][1:] - 0.05) / 0.03
    v = (s["tas_kt"][1:] - 130.0) / 10.0
    y = np.zeros(n - 1)
    for term, (a0, a1, a2, a3) in FP_SYSTEM.items():
        p = np.ones(n - 1)
        for name, lag in parse_term(term):
            p = p * s[name][1 - lag: n - lag]
        y += (a0 + a1 * u + a2 * v + a3 * v**2) * p
    return np.concatenate([y[:1], y])


def fp_flights(n_flights: int, n_samples: int, *, seed: int, split: str = "estimation",
               prefix: str = "fp", rate_hz: float = 50.0) -> list[Flight]:
    """Flights of :data:`FP_SYSTEM`: ``alpha_true_deg`` the noise-free output, ``alpha_vane_deg``
    the same plus :data:`FP_NOISE_DEG` of white noise; inputs as :func:`make_signals`."""
    rng = np.random.default_rng(seed)
    flights = []
    for k in range(n_flights):
        sig = make_signals(n_samples, rng, PAPER_INPUTS)
        truth = fp_system(sig)
        data = {"time_s": np.arange(n_samples) / rate_hz, "alpha_true_deg": truth,
                "alpha_vane_deg": truth + FP_NOISE_DEG * rng.standard_normal(n_samples)}
        data.update(sig)
        meta = FlightMeta(flight_id=f"{prefix}{k:04d}", regime="landing", split=split,
                          sample_rate_hz=rate_hz, aircraft="synthetic", seed=seed,
                          conditions={})
        flights.append(Flight(data=pd.DataFrame(data), meta=meta))
    return flights
