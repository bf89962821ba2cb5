"""Calibration: AR(1) fit on several records, per-flight extremes, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.errors import DataError
from aoa_vs.monitor.calibration import NoiseModel, calibrate, fit_ar1, whiten

from ._synth import RATE, ar1


def test_ar1_fit_recovers_phi_and_ignores_flight_boundaries():
    rng = np.random.default_rng(0)
    recs = [ar1(5000, 0.85, 0.2, rng) for _ in range(3)]
    mu, phi = fit_ar1(recs)
    assert abs(phi - 0.85) < 0.015 and abs(mu) < 0.05
    recs = [ar1(5000, 0.5, 0.2, rng) for _ in range(4)]
    _, phi = fit_ar1(recs)
    assert abs(phi - 0.5) < 0.03
    # one record ends at +3, the next starts at -3: a lag pair across the boundary would pull
    # phi down. The estimate is the pooled mean and the within-record pairs only.
    a, b = ar1(200, 0.5, 0.2, rng), ar1(200, 0.5, 0.2, rng)
    a[-1], b[0] = 3.0, -3.0
    mu, phi = fit_ar1([a, b])
    m = np.concatenate([a, b]).mean()
    xa, xb = a - m, b - m
    ref = (xa[1:] @ xa[:-1] + xb[1:] @ xb[:-1]) / (xa[:-1] @ xa[:-1] + xb[:-1] @ xb[:-1])
    assert mu == pytest.approx(m, rel=1e-12) and phi == pytest.approx(ref, rel=1e-12)
    assert fit_ar1([np.concatenate([a, b])])[1] < phi - 0.05  # the boundary pair matters


def test_whiten_gives_the_innovations():
    rng = np.random.default_rng(1)
    e = rng.normal(size=3000)
    x = np.zeros_like(e)
    for i in range(1, e.size):
        x[i] = 0.7 * x[i - 1] + e[i]
    np.testing.assert_allclose(whiten(x, 0.0, 0.7)[1:], e[1:], atol=1e-12)


def test_calibrate_uses_worst_flights():
    rng = np.random.default_rng(2)
    res = {f"f{i}": ar1(4000, 0.8, s, rng) for i, s in enumerate((0.1, 0.2, 0.3))}
    vanes = {f"f{i}": rng.normal(0, s, 4000) for i, s in enumerate((0.1, 0.05, 0.2))}
    nm = calibrate(res, vanes, RATE)
    assert abs(nm.phi - 0.8) < 0.02
    # noisiest flight sets sigma_e (0.3 * sqrt(1 - 0.64) = 0.18), quietest vane sets sigma_dvane
    assert abs(nm.sigma_e_deg - 0.18) < 0.01
    assert abs(nm.sigma_dvane_deg - 0.05 * np.sqrt(2)) < 0.005
    assert nm.n_flights == 3 and set(nm.per_flight) == {"f0", "f1", "f2"}
    nm2 = calibrate(res, vanes, RATE, inflation=1.5)
    assert np.isclose(nm2.sigma_e_deg, 1.5 * nm.sigma_e_deg)
    assert NoiseModel.from_dict(nm.to_dict()) == nm


def test_calibrate_bad_input():
    with pytest.raises(DataError, match="no fault-free"):
        calibrate({}, {}, RATE)
    with pytest.raises(DataError, match="constant"):
        calibrate({"a": np.ones(100)}, {"a": np.arange(100.0)}, RATE)
    with pytest.raises(DataError, match="never changes"):
        calibrate({"a": np.random.default_rng(0).normal(size=100)}, {"a": np.ones(100)}, RATE)
    with pytest.raises(DataError, match="fewer than 10"):
        calibrate({"a": np.arange(5.0)}, {"a": np.arange(5.0)}, RATE)


def _held(x: np.ndarray, hold: int) -> np.ndarray:
    """``x`` read through a sample-and-hold bus refreshed every ``hold`` samples."""
    return np.repeat(x[::hold], hold)[: len(x)]


def test_held_vane_sets_the_stuck_test_step():
    rng = np.random.default_rng(3)
    walk = [np.cumsum(rng.normal(0, 0.05, 4000)) for _ in range(3)]
    res = {f"f{i}": ar1(4000, 0.8, 0.1, rng) for i in range(3)}
    fresh = calibrate(res, {f"f{i}": w for i, w in enumerate(walk)}, RATE)
    assert fresh.dvane_step == 1
    for hold in (2, 3):
        nm = calibrate(res, {f"f{i}": _held(w, hold) for i, w in enumerate(walk)}, RATE)
        # a change every `hold` samples: one in `hold` one-sample changes is not zero
        assert nm.dvane_step == hold
        # the change over `hold` samples of a random walk of step 0.05 deg
        assert nm.sigma_dvane_deg == pytest.approx(0.05 * np.sqrt(hold), rel=0.06)
    # a monitor file written before the step existed reads as a one-sample test
    d = fresh.to_dict()
    del d["dvane_step"]
    assert NoiseModel.from_dict(d).dvane_step == 1
