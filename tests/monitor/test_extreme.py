"""Extreme-value calibration of the inflation: Gumbel fits with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import gumbel_r

from aoa_vs.monitor.extreme import (
    GumbelFit,
    extreme_value_inflation,
    fit_gumbel,
    gumbel_moments,
    silencing_factor,
)


@pytest.mark.parametrize(("method", "name"), [(fit_gumbel, "mle"), (gumbel_moments, "moments")])
def test_gumbel_fit_recovers_known_quantile(method, name):
    loc, scale, p = 0.9, 0.05, 2.8e-5
    true_q = gumbel_r.isf(p, loc, scale)
    x = gumbel_r.rvs(loc, scale, size=4000, random_state=np.random.default_rng(3))
    fit = method(x)
    assert fit.loc == pytest.approx(loc, abs=0.005)
    assert fit.scale == pytest.approx(scale, rel=0.05)
    assert fit.quantile(p) == pytest.approx(true_q, rel=0.02)
    assert fit.method == name and fit.n == x.size


def test_forty_flights_quantile_spread_and_floor():
    loc, scale, p = 1.0, 0.1, 2.8e-5
    true_q = gumbel_r.isf(p, loc, scale)
    rng = np.random.default_rng(7)
    qs = [fit_gumbel(gumbel_r.rvs(loc, scale, size=40, random_state=rng)).quantile(p)
          for _ in range(200)]
    # 40 flights: unbiased to a few per cent, spread ~10 % at this far a quantile
    assert np.median(qs) == pytest.approx(true_q, rel=0.05)
    assert 0.03 < np.std(qs) / true_q < 0.2
    # quiet flights: the quantile is below 1 and the inflation never removes margin
    infl, fit = extreme_value_inflation(gumbel_r.rvs(0.5, 0.02, size=40, random_state=rng), p)
    assert fit.quantile(p) < 1.0 and infl == 1.0


def test_quantile_domain():
    fit = fit_gumbel([1.0, 1.1, 0.9, 1.05])
    for p in (0.0, 1.0):
        with pytest.raises(ValueError, match=r"exceedance probability must be in \(0, 1\)"):
            fit.quantile(p)
    # a NaN among enough values, and too few values, are refused
    with pytest.raises(ValueError, match="at least 3 finite values"):
        fit_gumbel([1.0, math.nan, 2.0, 3.0, 1.5])
    with pytest.raises(ValueError, match="at least 3 finite values"):
        fit_gumbel([1.0, 2.0])


def test_silencing_factor_bisection():
    assert silencing_factor(lambda f: f >= 1.37) == pytest.approx(1.37, rel=0.006)
    assert silencing_factor(lambda f: f >= 1.37) >= 1.37
    assert silencing_factor(lambda f: True) == 0.25
    assert silencing_factor(lambda f: False) == math.inf


def test_quantile_standard_error_matches_the_spread_of_ml_fits():
    """The closed-form asymptotic standard error of the ML quantile (inverse Fisher
    information) against the spread of the quantile over 400 fits of 40 Gumbel draws, at
    the monitor's per-flight exceedance probability; the upper bound adds z(confidence) of it."""
    rng = np.random.default_rng(7)
    p, n = 1e-5, 40
    loc, scale = 0.8, 0.1
    q = [fit_gumbel(loc - scale * np.log(-np.log(rng.uniform(size=n)))).quantile(p)
         for _ in range(400)]
    fit = fit_gumbel(loc - scale * np.log(-np.log(rng.uniform(size=n))))
    true = GumbelFit(loc, scale, "mle", n)
    assert np.std(q) == pytest.approx(true.quantile_se(p), rel=0.15)
    # the mean of the fits sits near the true quantile (the MLE is consistent)
    assert np.mean(q) == pytest.approx(true.quantile(p), rel=0.03)
    assert fit.upper_quantile(p, 0.0) == fit.quantile(p)
    assert fit.upper_quantile(p, 0.9) == pytest.approx(
        fit.quantile(p) + 1.2815516 * fit.quantile_se(p), rel=1e-6)
    # the bound holds in ~90 % of the fits (normal approximation)
    cover = np.mean([fit_gumbel(loc - scale * np.log(-np.log(rng.uniform(size=n))))
                     .upper_quantile(p, 0.9) >= true.quantile(p) for _ in range(200)])
    assert 0.8 < cover < 0.97
    with pytest.raises(ValueError, match="confidence"):
        fit.upper_quantile(p, 1.0)
