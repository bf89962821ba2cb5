from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen import sensors as s
from aoa_vs.flightgen.scenario import ChannelSpec, SensorSpec

RATE = 50.0
ISSUE_FLOOR = {"accel": 0.003, "qbar": 0.2, "airspeed": 0.5, "surface": 0.05,
               "attitude": 0.05, "vane": 0.1}


def test_defaults_no_kinder_than_the_issue():
    ch = s.resolve(SensorSpec())
    for name, floor in ISSUE_FLOOR.items():
        assert ch[name].noise_std >= floor


def test_noise_free_mode_is_identity():
    ch = s.resolve(SensorSpec(mode="noise-free"))
    x = np.linspace(0, 5, 500)
    out = s.measure_all({"az_g": x, "theta_deg": x}, ch, seed=1, rate_hz=RATE)
    assert np.array_equal(out["az_g"], x) and np.array_equal(out["theta_deg"], x)


def test_overrides_and_unknown_channel():
    ch = s.resolve(SensorSpec(overrides={"vane": {"noise_std": 0.3}}))
    assert ch["vane"].noise_std == 0.3 and ch["vane"].lag_s == s.DEFAULTS["vane"].lag_s
    with pytest.raises(ConfigError, match="'overrides.radar': unknown sensor channel"):
        SensorSpec(overrides={"radar": {}})  # refused on construction


def test_noise_bias_and_quantisation_statistics():
    spec = ChannelSpec(bias_std=0.0, noise_std=0.2, resolution=0.0, lag_s=0.0)
    y = s.measure(np.zeros(200_000), spec, np.random.default_rng(0), RATE)
    assert np.isclose(y.std(), 0.2, rtol=0.01)
    biases = [s.measure(np.zeros(10), ChannelSpec(0.5, 0.0, 0.0, 0.0),
                        np.random.default_rng(i), RATE) for i in range(2000)]
    b = np.array([v[0] for v in biases])
    assert np.isclose(b.std(), 0.5, rtol=0.06)
    assert all(np.ptp(v) == 0 for v in biases)  # constant within a flight
    q = s.measure(np.array([0.01, 0.03, 0.049, -0.07]), ChannelSpec(0, 0, 0.05, 0),
                  np.random.default_rng(0), RATE)
    assert np.allclose(q, [0.0, 0.05, 0.05, -0.05])


def test_first_order_lag_step_response():
    x = np.r_[0.0, np.ones(99)]
    y = s.first_order_lag(x, 0.1, RATE)
    k = np.arange(100)
    expected = np.where(k >= 1, 1 - np.exp(-(k) / (RATE * 0.1)), 0.0)
    assert np.allclose(y, expected, atol=1e-12)


def test_columns_draw_independent_reproducible_errors():
    ch = s.resolve(SensorSpec())
    x = np.zeros(1000)
    a = s.measure_all({"az_g": x, "ax_g": x}, ch, seed=5, rate_hz=RATE)
    b = s.measure_all({"ax_g": x}, ch, seed=5, rate_hz=RATE)
    assert np.array_equal(a["ax_g"], b["ax_g"])
    assert not np.array_equal(a["az_g"], a["ax_g"])
    assert s.true_name("az_g") == "az_true_g" and s.true_name("mach_mach") == "mach_true_mach"


def test_fms_weight_relative_error_drawn_once_per_flight():
    w = np.linspace(70_000.0, 69_800.0, 500)  # fuel burn within the flight
    ch = s.resolve(SensorSpec())["weight"]
    assert ch.bias_std == 0.01
    eps = [s.measure_weight(w, ch, seed=i, rate_hz=RATE) / w - 1.0 for i in range(2000)]
    assert all(np.ptp(e) < 1e-12 for e in eps)  # one factor per flight, follows the burn
    e0 = np.array([e[0] for e in eps])
    assert np.isclose(e0.std(), 0.01, rtol=0.06) and abs(e0.mean()) < 0.001
    # Reproducible, independent of the other columns' draws, zero in noise-free mode.
    assert np.array_equal(s.measure_weight(w, ch, 3, RATE), s.measure_weight(w, ch, 3, RATE))
    free = s.resolve(SensorSpec(mode="noise-free"))["weight"]
    assert np.array_equal(s.measure_weight(w, free, 3, RATE), w)
    two = s.resolve(SensorSpec(overrides={"weight": {"bias_std": 0.02}}))["weight"]
    assert two.bias_std == 0.02
    assert s.true_name("gross_weight_fms_lbs") == "gross_weight_lbs"
