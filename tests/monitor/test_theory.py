"""CUSUM theory: Siegmund's approximation against simulation, the vectorised CUSUM."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aoa_vs.monitor.theory import (
    chi2_llr_arl,
    chi2_llr_threshold,
    cusum_path,
    lorden_threshold,
    run_lengths,
    siegmund_arl,
    siegmund_threshold,
    two_sided_arl,
)


def test_threshold_inverts_arl():
    for k in (0.1, 0.5, 1.3):
        for arl0 in (500.0, 1e5, 5e8):
            h = siegmund_threshold(arl0, k)
            assert math.isclose(two_sided_arl(h, k), arl0, rel_tol=1e-8)
            h1 = siegmund_threshold(arl0, k, two_sided=False)
            assert math.isclose(siegmund_arl(h1, k), arl0, rel_tol=1e-8)
            assert h1 < h  # one side alone alarms half as often at the same h
    with pytest.raises(ValueError, match="arl0 must exceed 1 sample, got 0.5"):
        siegmund_threshold(0.5, 0.5)
    with pytest.raises(ValueError, match="reference value k must be > 0, got 0.0"):
        siegmund_threshold(100.0, 0.0)


def test_zero_drift_limit_is_b_squared():
    assert math.isclose(siegmund_arl(4.0, 0.5, 0.5), (4.0 + 1.166) ** 2)


def test_cusum_path_equals_recursion():
    rng = np.random.default_rng(0)
    z = rng.normal(-0.2, 1.0, 2000)
    for s0 in (0.0, 3.0):
        s, ref = s0, []
        for v in z:
            s = max(0.0, s + v)
            ref.append(s)
        np.testing.assert_allclose(cusum_path(z, s0), ref, atol=1e-9)


@pytest.mark.parametrize("k, arl0", [(0.5, 2000.0), (0.25, 4000.0), (1.0, 3000.0)])
def test_in_control_arl_matches_siegmund(k, arl0):
    rng = np.random.default_rng(int(k * 100))
    h = siegmund_threshold(arl0, k, two_sided=False)
    x = rng.normal(size=1_000_000)
    alarms = run_lengths(x - k, h)
    rl = np.diff(np.r_[-1, alarms])
    # run lengths are ~ geometric: the standard error of the mean is arl0 / sqrt(n)
    se = arl0 / math.sqrt(len(rl))
    assert abs(rl.mean() - arl0) < 4 * se + 0.03 * arl0


@pytest.mark.parametrize("mu", [1.0, 2.0])
def test_out_of_control_arl_matches_siegmund(mu):
    rng = np.random.default_rng(7)
    k = 0.5
    h = siegmund_threshold(1e5, k, two_sided=False)
    x = rng.normal(mu, 1.0, int(40_000 * mu * mu))
    rl = np.diff(np.r_[-1, run_lengths(x - k, h)])
    assert abs(rl.mean() - siegmund_arl(h, k, mu)) < 0.05 * siegmund_arl(h, k, mu) + 0.2


@pytest.mark.parametrize("ratio, arl0", [(2.0, 1000.0), (0.2, 1500.0)])
def test_variance_cusum_arl_matches_markov_chain(ratio, arl0):
    c0, c1 = -math.log(ratio), 0.5 * (1 - 1 / ratio**2)
    h = chi2_llr_threshold(arl0, c0, c1)
    assert h < lorden_threshold(arl0)
    rng = np.random.default_rng(11)
    x = rng.normal(size=600_000)
    rl = np.diff(np.r_[-1, run_lengths(c0 + c1 * x * x, h)])
    se = arl0 / math.sqrt(len(rl))
    assert abs(rl.mean() - arl0) < 4 * se + 0.05 * arl0
    # out of control: a variance ratio^2 times larger
    y = ratio * rng.normal(size=50_000)
    rl1 = np.diff(np.r_[-1, run_lengths(c0 + c1 * y * y, h)])
    # the chain for x ~ N(0, ratio^2) is the chain for c0 + (c1 ratio^2) x'^2, x' ~ N(0, 1)
    pred = chi2_llr_arl(h, c0, c1 * ratio**2)
    assert abs(rl1.mean() - pred) < 0.1 * pred + 0.5


def test_clipped_variance_cusum_arl_matches_markov_chain():
    c0, c1, clip = -math.log(3.0), 0.5 * (1 - 1 / 9.0), 4.0
    h = chi2_llr_threshold(1000.0, c0, c1, clip)
    assert h < chi2_llr_threshold(1000.0, c0, c1)  # smaller steps need a lower threshold
    x = np.random.default_rng(12).normal(size=600_000)
    rl = np.diff(np.r_[-1, run_lengths(c0 + c1 * np.minimum(x * x, clip), h)])
    assert abs(rl.mean() - 1000.0) < 4 * 1000.0 / math.sqrt(len(rl)) + 50.0


def test_run_lengths_restart():
    z = np.array([1.0, 1.0, 1.0, -5.0, 1.0, 1.0, 1.0, 1.0])
    assert run_lengths(z, 1.5).tolist() == [1, 5, 7]
    assert run_lengths(z, 1.5, chunk=3).tolist() == [1, 5, 7]
    assert run_lengths(-np.ones(10), 1.0).size == 0
