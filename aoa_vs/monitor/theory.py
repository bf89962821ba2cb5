"""CUSUM run-length theory and the vectorised CUSUM used to check it.

Notation (Basseville & Nikiforov 1993, ch. 2 and 5): a one-sided CUSUM of standardised
observations x_t ~ N(mu, 1) with reference value k,

    S_t = max(0, S_{t-1} + x_t - k),   alarm when S_t > h,

has average run length (ARL) given by Siegmund's (1985) corrected Brownian approximation

    ARL(mu) ~= (exp(-2 D b) + 2 D b - 1) / (2 D^2),   D = mu - k,  b = h + 1.166,

which is within a few per cent of the exact value for h >= 2. For a two-sided CUSUM
1/ARL = 1/ARL+ + 1/ARL-. For a CUSUM of log-likelihood ratios (any distribution) Lorden's bound
ARL0 >= exp(h) gives a threshold that cannot fall short of the target false-alarm rate.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy.optimize import brentq

#: Siegmund's overshoot correction for Gaussian increments: 2 * 0.583 (zeta(1/2)/sqrt(2 pi)).
SIEGMUND_RHO = 1.166


def siegmund_arl(h: float, k: float, mu: float = 0.0) -> float:
    """ARL of the one-sided Gaussian CUSUM with reference ``k`` and threshold ``h`` at mean ``mu``.

    ``h``, ``k`` and ``mu`` are in units of the observations' standard deviation.
    """
    d = mu - k
    b = h + SIEGMUND_RHO
    if abs(d) < 1e-9:
        return b * b
    x = 2.0 * d * b
    if x < -700:  # exp overflow: the ARL is astronomically long
        return math.inf
    return (math.exp(-x) + x - 1.0) / (2.0 * d * d)


def two_sided_arl(h: float, k: float, mu: float = 0.0) -> float:
    """ARL of two one-sided CUSUMs (upwards and downwards) run together."""
    up, down = siegmund_arl(h, k, mu), siegmund_arl(h, k, -mu)
    return 1.0 / (1.0 / up + 1.0 / down)


def siegmund_threshold(arl0: float, k: float, two_sided: bool = True) -> float:
    """Threshold ``h`` giving an in-control ARL of ``arl0`` samples (Siegmund's approximation)."""
    if arl0 <= 1.0:
        raise ValueError(f"arl0 must exceed 1 sample, got {arl0!r}")
    if k <= 0:
        raise ValueError(f"reference value k must be > 0, got {k!r}")

    def f(h: float) -> float:
        arl = two_sided_arl(h, k) if two_sided else siegmund_arl(h, k)
        return math.log(arl) - math.log(arl0)

    hi = 1.0
    while f(hi) < 0:
        hi *= 2.0
    if f(0.0) >= 0:
        return 0.0
    return float(brentq(f, 0.0, hi, xtol=1e-10))


def lorden_threshold(arl0: float) -> float:
    """Threshold of a log-likelihood-ratio CUSUM with ARL0 >= ``arl0`` (Lorden 1971)."""
    if arl0 <= 1.0:
        raise ValueError(f"arl0 must exceed 1 sample, got {arl0!r}")
    return math.log(arl0)


def cusum_path(z: np.ndarray, s0: float = 0.0) -> np.ndarray:
    """S_t = max(0, S_{t-1} + z_t), S_{-1} = ``s0``, for all t at once.

    With W_t = s0 + cumsum(z)_t, S_t = W_t - min(0, min_{s<=t} W_s): Page's statistic is the
    distance of the random walk from its running minimum (or from 0 while it stays above).
    """
    w = s0 + np.cumsum(np.asarray(z, dtype=float))
    return w - np.minimum(np.minimum.accumulate(w), 0.0)


def run_lengths(z: np.ndarray, h: float, chunk: int = 4096) -> np.ndarray:
    """Alarm indices of a CUSUM on increments ``z``, restarted at 0 after each alarm."""
    z = np.asarray(z, dtype=float)
    alarms: list[int] = []
    start, s0 = 0, 0.0
    while start < z.size:
        stop = min(start + chunk, z.size)
        s = cusum_path(z[start:stop], s0)
        hit = np.flatnonzero(s > h)
        if hit.size:
            alarms.append(start + int(hit[0]))
            start, s0 = start + int(hit[0]) + 1, 0.0
        else:
            start, s0 = stop, float(s[-1])
    return np.asarray(alarms, dtype=int)


def chi2_llr_arl(
    h: float, c0: float, c1: float, mean_shift: float = 0.0, m: int = 200,
    clip: float | None = None,
) -> float:
    """ARL of the CUSUM with increments z = c0 + c1 min(x^2, clip), x ~ N(mean_shift, 1).

    The variance-change log-likelihood ratios have this form (x the standardised observation);
    ``clip`` bounds what one sample can add (a robust, Huber-like variant: one outlier of a
    heavy-tailed residual cannot raise an alarm by itself).
    Computed with the Markov-chain approximation of Brook & Evans (1972): the statistic on
    [0, h] is discretised into ``m`` states (plus the absorbing alarm), and ARL = (I - P)^-1 1
    from the zero state.
    """
    from scipy.stats import ncx2

    if h <= 0:
        return 1.0
    w = h / m
    # State i >= 1 sits at (i + 1/2) w, state 0 at exactly 0 (where the chain restarts); state
    # j covers [j w, (j + 1) w), and state 0 also takes every step to <= 0. On the uniform grid
    # the transition probabilities depend on j - i only: evaluate the CDF once per offset.

    def cdf_z(v: np.ndarray) -> np.ndarray:
        # P(c0 + c1 min(x^2, clip) <= v)
        q = (v - c0) / c1
        if mean_shift == 0.0:
            from scipy.stats import chi2

            p = chi2.cdf(np.maximum(q, 0.0), 1)
        else:
            p = ncx2.cdf(np.maximum(q, 0.0), 1, mean_shift**2)
        if clip is not None:  # min(x^2, clip) <= q holds surely once q >= clip
            p = np.where(q >= clip, 1.0, p)
        return p if c1 > 0 else 1.0 - p

    offsets = np.arange(-m, m + 1)  # d = j - i
    f_half = cdf_z((offsets + 0.5) * w)  # F((d + 1/2) w)
    i = np.arange(m)[:, None]
    j = np.arange(m)[None, :]
    d = j - i + m  # index into offsets
    up = f_half[d]
    lo = np.where(j >= 1, f_half[np.maximum(d - 1, 0)], 0.0)
    row0 = cdf_z(np.arange(m + 1) * w)  # from exactly 0: F(j w)
    up[0] = row0[1:]
    lo[0] = np.r_[0.0, row0[1:-1]]
    p = np.clip(up - lo, 0.0, 1.0)  # from state i into state j, j = 0 includes "to zero"
    arl = np.linalg.solve(np.eye(m) - p, np.ones(m))
    return float(arl[0])


@functools.lru_cache(maxsize=64)
def chi2_llr_threshold(arl0: float, c0: float, c1: float, clip: float | None = None) -> float:
    """Threshold of the variance-change CUSUM for an in-control ARL of ``arl0`` samples.

    Never above Lorden's bound ``log(arl0)``, which guarantees ARL0 >= ``arl0`` for any
    log-likelihood-ratio CUSUM but is loose by an order of magnitude here.
    """
    hi = lorden_threshold(arl0)
    f = lambda h: math.log(chi2_llr_arl(h, c0, c1, clip=clip)) - math.log(arl0)  # noqa: E731
    if f(hi) <= 0:
        return hi
    return float(brentq(f, 1e-6, hi, xtol=1e-4))
