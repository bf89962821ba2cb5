"""Synthetic residuals with known statistics, shared by the monitor tests."""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

RATE = 50.0


def ar1(n: int, phi: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary Gaussian AR(1) with marginal standard deviation ``sigma``."""
    e = rng.normal(0.0, sigma * np.sqrt(1.0 - phi**2), n)
    x0 = rng.normal(0.0, sigma)
    return lfilter([1.0], [1.0, -phi], e, zi=[phi * x0])[0]


def flight(seed: int, n: int = 5000, phi: float = 0.9, sigma_vs: float = 0.15,
           vane_noise: float = 0.1):
    """(time_s, alpha, vane, vs): a manoeuvring AoA, a noisy vane, a virtual sensor whose
    error is AR(1)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    alpha = 5.0 + 2.0 * np.sin(0.3 * t) + 0.5 * np.sin(1.1 * t + seed)
    vane = alpha + rng.normal(0.0, vane_noise, n)
    vs = alpha + ar1(n, phi, sigma_vs, rng)
    return t, alpha, vane, vs
