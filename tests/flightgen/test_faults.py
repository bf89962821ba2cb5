"""Fault injection: each kind's signal against its definition, the [faults] table, the draw."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.faults import (
    FAULT_KINDS,
    FaultSpec,
    apply_vane_fault,
    draw_fault,
    fault_active,
    parse_fault_config,
)

RATE = 50.0
T = np.arange(0, 20.0, 1 / RATE)
X = 4.0 + np.sin(0.7 * T)  # a smooth "vane" signal


def test_no_fault_returns_copy():
    y = apply_vane_fault(T, X, None)
    assert np.array_equal(y, X) and y is not X


def test_stuck_at_current_value_and_at_given_value():
    y = apply_vane_fault(T, X, FaultSpec("stuck", onset_s=5.0))
    k = int(5.0 * RATE)
    assert np.array_equal(y[:k], X[:k])
    assert np.all(y[k:] == X[k])
    y = apply_vane_fault(T, X, FaultSpec("stuck", onset_s=5.0, size=-2.5))
    assert np.all(y[k:] == X[k] - 2.5)
    y = apply_vane_fault(T, X, FaultSpec("stuck", onset_s=5.0, value_deg=12.0))
    assert np.all(y[k:] == 12.0)


def test_bias_drift_with_duration():
    k0, k1 = int(5 * RATE), int(8 * RATE)
    y = apply_vane_fault(T, X, FaultSpec("bias", onset_s=5.0, size=1.5, duration_s=3.0))
    np.testing.assert_allclose(y[k0:k1] - X[k0:k1], 1.5)
    assert np.array_equal(y[k1:], X[k1:]) and np.array_equal(y[:k0], X[:k0])
    y = apply_vane_fault(T, X, FaultSpec("drift", onset_s=5.0, size=-1.0))
    np.testing.assert_allclose(y[k0:] - X[k0:], -(T[k0:] - 5.0), atol=1e-12)


def test_noise_burst_is_seeded_and_has_its_std():
    spec = FaultSpec("noise", onset_s=2.0, size=0.8, duration_s=15.0, seed=7)
    a, b = apply_vane_fault(T, X, spec), apply_vane_fault(T, X, spec)
    assert np.array_equal(a, b)
    d = (a - X)[fault_active(T, spec)]
    assert d.size == 750
    assert abs(d.std() - 0.8) < 0.06 and abs(d.mean()) < 0.1
    c = apply_vane_fault(T, X, FaultSpec("noise", onset_s=2.0, size=0.8, duration_s=15.0, seed=8))
    assert not np.array_equal(a, c)


def test_oscillation_amplitude_and_frequency():
    y = apply_vane_fault(T, X, FaultSpec("oscillation", onset_s=4.0, size=2.0, frequency_hz=1.5))
    d = y - X
    k = int(4 * RATE)
    assert np.all(d[:k] == 0)
    assert math.isclose(np.abs(d[k:]).max(), 2.0, rel_tol=1e-3)
    spec = np.abs(np.fft.rfft(d[k:]))
    f = np.fft.rfftfreq(d[k:].size, 1 / RATE)
    assert abs(f[np.argmax(spec)] - 1.5) < 0.1


def test_lag_matches_first_order_step_response():
    step = np.where(T >= 3.0, 1.0, 0.0)
    y = apply_vane_fault(T, step, FaultSpec("lag", onset_s=1.0, size=0.5))
    k = int(3.0 * RATE)
    # sample-held first-order lag: 1 - exp(-n dt / tau) n samples after the step (+1 delay)
    n = np.arange(1, 100)
    np.testing.assert_allclose(y[k + n], 1 - np.exp(-n / RATE / 0.5), atol=1e-12)
    assert np.all(y[: k + 1] == 0.0)
    # no jump at onset on a non-zero signal
    y = apply_vane_fault(T, X, FaultSpec("lag", onset_s=5.0, size=0.3))
    assert abs(y[250] - X[250]) < 1e-12


@pytest.mark.parametrize(
    "kw, key",
    [
        ({"kind": "icing", "onset_s": 1.0}, "kind"),
        ({"kind": "bias", "onset_s": -1.0}, "onset_s"),
        ({"kind": "oscillation", "onset_s": 1.0, "size": 1.0}, "frequency_hz"),
        ({"kind": "noise", "onset_s": 1.0, "size": -1.0}, "std_deg"),
        ({"kind": "bias", "onset_s": 1.0, "duration_s": 0.0}, "duration_s"),
    ],
)
def test_bad_spec(kw, key):
    with pytest.raises(ConfigError, match=key):
        FaultSpec(**kw)


def test_spec_dict_round_trip():
    s = FaultSpec("oscillation", onset_s=3.0, size=1.0, frequency_hz=2.0, duration_s=4.0)
    d = s.to_dict()
    assert d["size_unit"] == "deg"
    assert FaultSpec.from_dict(d) == s


GOOD = {
    "probability": 0.6,
    "onset_s": [10.0, 50.0],
    "splits": ["validation"],
    "stuck": {"offset_deg": [2.0, 5.0], "weight": 2},
    "bias": {"size_deg": [0.5, 3.0]},
    "drift": {"rate_dps": [0.2, 2.0]},
    "noise": {"std_deg": [0.5, 2.0], "duration_s": [2.0, 8.0]},
    "oscillation": {"amplitude_deg": [0.5, 2.0], "frequency_hz": [0.5, 3.0]},
    "lag": {"tau_s": [0.2, 1.0]},
}


def test_parse_and_draw_statistics():
    camp = parse_fault_config(GOOD, "s.toml")
    assert camp.applies_to("validation") and not camp.applies_to("estimation")
    rng = np.random.default_rng(3)
    specs = [draw_fault(camp, rng) for _ in range(4000)]
    faulty = [s for s in specs if s is not None]
    assert abs(len(faulty) / 4000 - 0.6) < 0.03
    kinds = {k: sum(s.kind == k for s in faulty) for k in FAULT_KINDS}
    assert abs(kinds["stuck"] / len(faulty) - 2 / 7) < 0.03  # weight 2 of 7
    for s in faulty:
        assert 10.0 <= s.onset_s <= 50.0
        if s.kind == "stuck":
            assert 2.0 <= abs(s.size) <= 5.0
        if s.kind == "noise":
            assert 2.0 <= s.duration_s <= 8.0 and s.seed is not None
        if s.kind == "oscillation":
            assert 0.5 <= s.frequency_hz <= 3.0
    signs = [np.sign(s.size) for s in faulty if s.kind == "bias"]
    assert 0.35 < np.mean(np.array(signs) > 0) < 0.65


def test_draw_is_reproducible_and_consumes_fixed_randoms():
    camp = parse_fault_config(GOOD, "s.toml")
    a = [draw_fault(camp, np.random.default_rng(i)) for i in range(50)]
    b = [draw_fault(camp, np.random.default_rng(i)) for i in range(50)]
    assert a == b
    # whatever the outcome, the generator advances by the same amount
    never = parse_fault_config({**GOOD, "probability": 0.0}, "s.toml")
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    draw_fault(camp, r1), draw_fault(never, r2)
    assert r1.random() == r2.random()
    assert draw_fault(None, r1) is None


def test_stuck_at_absolute_value_range():
    camp = parse_fault_config(
        {"onset_s": 5.0, "stuck": {"value_deg": [10.0, 12.0]}}, "s.toml"
    )
    s = draw_fault(camp, np.random.default_rng(0))
    assert s.kind == "stuck" and 10.0 <= s.value_deg <= 12.0 and s.onset_s == 5.0


@pytest.mark.parametrize(
    "change, key",
    [
        ({"probability": 1.5}, "probability"),
        ({"probability": "high"}, "probability"),
        ({"onset_s": [50.0, 10.0]}, "onset_s"),
        ({"onset_s": "soon"}, "onset_s"),
        ({"splits": ["training"]}, "splits"),
        ({"icing": {}}, "icing"),
        ({"kinds": ["icing"]}, "kinds"),
        ({"stuck": {"offset": [1, 2]}}, "offset"),
        ({"drift": {}}, "rate_dps"),
        ({"oscillation": {"amplitude_deg": [1, 2]}}, "frequency_hz"),
        ({"noise": {"std_deg": [-1, 2]}}, "std_deg"),
        ({"lag": {"tau_s": [0.1, 0.2], "weight": -1}}, "weight"),
        ({"bias": 3}, "bias"),
    ],
)
def test_bad_config_names_key(change, key):
    table = {**GOOD, **change}
    with pytest.raises(ConfigError, match=key) as exc:
        parse_fault_config(table, "faults-x.toml")
    assert "faults-x.toml" in str(exc.value)


def test_missing_onset_and_no_kinds():
    with pytest.raises(ConfigError, match="onset_s"):
        parse_fault_config({"bias": {"size_deg": 1.0}}, "s")
    with pytest.raises(ConfigError, match="no fault kind"):
        parse_fault_config({"onset_s": 1.0}, "s")
    with pytest.raises(ConfigError, match="drift"):
        parse_fault_config({"onset_s": 1.0, "kinds": ["drift"]}, "s")


def test_manifest_columns():
    from aoa_vs.flightgen.faults import manifest_columns

    assert manifest_columns({}) == {}  # scenario without [faults]: manifest unchanged
    none = manifest_columns({"faults": None})
    assert set(none) >= {"fault_kind", "fault_onset_s", "fault_size"}
    assert all(v is None for v in none.values())
    rec = FaultSpec("drift", onset_s=3.0, size=0.5).to_dict()
    cols = manifest_columns({"faults": rec})
    assert cols["fault_kind"] == "drift" and cols["fault_size_unit"] == "deg/s"
