"""Extreme-value calibration of the monitor's inflation to the design false-alarm rate.

Each fault-free calibration flight k has a *silencing factor* f_k: the smallest inflation of the
innovation deviation under which the tests that scale with it (mean and variance) stay silent
over the whole flight (found by bisection; f_k < 1 when the flight is quieter than designed).
f_k is the maximum over the flight of a threshold-normalised statistic, so its distribution
over flights is of extreme-value type; a Gumbel law (GEV with shape 0, the stable choice for 40
flights) is fitted to the f_k by maximum likelihood (moments if that fails), and the inflation
is its quantile at the per-flight exceedance probability p = far_per_hour x flight duration:
under that inflation a fault-free flight alarms with probability p, the design rate. The
40-flight "all silent" rule only reaches p ~ 1/40.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

EULER_GAMMA = 0.5772156649015329
#: Bisection bracket of the silencing factor and its relative tolerance.
F_LO, F_HI, F_RTOL = 0.25, 8.0, 0.005


@dataclass(frozen=True)
class GumbelFit:
    """Gumbel law F(f) = exp(-exp(-(f - loc) / scale)) fitted to silencing factors."""

    loc: float
    scale: float
    method: str  # "mle" or "moments"
    n: int

    def quantile(self, p_exceed: float) -> float:
        """The factor exceeded with probability ``p_exceed``."""
        if not 0.0 < p_exceed < 1.0:
            raise ValueError(f"exceedance probability must be in (0, 1), got {p_exceed!r}")
        return self.loc - self.scale * math.log(-math.log1p(-p_exceed))

    def quantile_se(self, p_exceed: float) -> float:
        """Asymptotic standard error of the ML quantile at ``p_exceed``: with y the reduced
        variate, Var = scale^2 / n (1.1087 + 0.5140 y + 0.6079 y^2), from the Gumbel MLE's
        inverse Fisher information (Var loc 1 + 6 (1 - gamma)^2 / pi^2, Var scale 6 / pi^2,
        Cov 6 (1 - gamma) / pi^2, each times scale^2 / n)."""
        y = -math.log(-math.log1p(-p_exceed))
        c = 6.0 / math.pi**2
        v = (1.0 + c * (1.0 - EULER_GAMMA) ** 2) + 2.0 * c * (1.0 - EULER_GAMMA) * y + c * y * y
        return self.scale * math.sqrt(v / self.n)

    def upper_quantile(self, p_exceed: float, confidence: float) -> float:
        """One-sided upper confidence bound of the quantile (normal approximation)."""
        if not 0.0 <= confidence < 1.0:
            raise ValueError(f"confidence must be in [0, 1), got {confidence!r}")
        z = statistics.NormalDist().inv_cdf(confidence) if confidence > 0 else 0.0
        return self.quantile(p_exceed) + max(z, 0.0) * self.quantile_se(p_exceed)

    def to_dict(self) -> dict[str, float | str | int]:
        return asdict(self)


def gumbel_moments(x: Sequence[float]) -> GumbelFit:
    """Method of moments: scale = s sqrt(6) / pi, loc = mean - gamma scale."""
    x = np.asarray(x, dtype=float)
    scale = float(x.std(ddof=1)) * math.sqrt(6.0) / math.pi
    return GumbelFit(float(x.mean()) - EULER_GAMMA * scale, scale, "moments", int(x.size))


def fit_gumbel(x: Sequence[float]) -> GumbelFit:
    """Maximum-likelihood Gumbel fit (moments start, moments fallback if the MLE fails)."""
    from scipy.stats import gumbel_r

    x = np.asarray(x, dtype=float)
    if x.size < 3 or not np.all(np.isfinite(x)):
        raise ValueError("a Gumbel fit needs at least 3 finite values")
    mom = gumbel_moments(x)
    if mom.scale <= 0:
        return GumbelFit(float(x.mean()), 0.0, "moments", int(x.size))
    try:
        loc, scale = gumbel_r.fit(x, loc=mom.loc, scale=mom.scale)
    except (RuntimeError, ValueError):
        return mom
    if not (math.isfinite(loc) and math.isfinite(scale) and scale > 0):
        return mom
    return GumbelFit(float(loc), float(scale), "mle", int(x.size))


def silencing_factor(silent: Callable[[float], bool], lo: float = F_LO, hi: float = F_HI,
                     rtol: float = F_RTOL) -> float:
    """Smallest factor in [lo, hi] with ``silent(factor)`` (assumed monotone), by bisection
    on log(factor); ``lo`` if silent there already, ``inf`` if not silent even at ``hi``."""
    if silent(lo):
        return lo
    if not silent(hi):
        return math.inf
    while hi / lo > 1.0 + rtol:
        mid = math.sqrt(lo * hi)
        if silent(mid):
            hi = mid
        else:
            lo = mid
    return hi


def extreme_value_inflation(
    factors: Sequence[float], p_exceed: float, confidence: float = 0.0
) -> tuple[float, GumbelFit]:
    """(inflation, fit): the Gumbel quantile of ``factors`` at ``p_exceed`` (its upper
    ``confidence`` bound when > 0), never below 1."""
    fit = fit_gumbel(factors)
    return max(1.0, fit.upper_quantile(p_exceed, confidence)), fit
