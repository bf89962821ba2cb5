"""Fault injection: each kind's signal against its definition, the [faults] table, the draw."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError
from aoa_vs.flightgen.faults import (
    FAULT_KINDS,
    FaultCampaign,
    FaultSpec,
    KindDraw,
    apply_vane_fault,
    draw_fault,
    fault_active,
    parse_fault_config,
)
from aoa_vs.tomlfile import Table


def parse(table, source="s.toml"):
    """The [faults] table of a scenario file ``source``, as the scenario reader gives it."""
    return parse_fault_config(Table({"faults": table}, source).table("faults"))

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
    "kw, message",
    [
        ({"kind": "icing", "onset_s": 1.0}, r"key 'kind': 'icing' is not one of stuck"),
        ({"kind": "bias", "onset_s": -1.0}, r"key 'onset_s': -1 is out of range \(must be >= 0"),
        ({"kind": "oscillation", "onset_s": 1.0, "size": 1.0},
         r"key 'frequency_hz': an oscillation fault needs a frequency"),
        ({"kind": "noise", "onset_s": 1.0, "size": -1.0},
         r"key 'size': a noise fault's size \(std_deg\) must be >= 0, got -1"),
        ({"kind": "bias", "onset_s": 1.0, "duration_s": 0.0},
         r"key 'duration_s': 0 is out of range \(must be > 0\)"),
        ({"kind": "bias", "onset_s": 1.0, "value_deg": 3.0},
         r"key 'value_deg': applies to stuck faults only"),
    ],
)
def test_bad_spec(kw, message):
    with pytest.raises(FieldError, match=r"^FaultSpec: " + message):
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


#: The kinds that fail in either direction (a random sign); the others have a magnitude only.
SIGNED = {"stuck", "bias", "drift"}
#: Each kind's draw range in GOOD (the size's magnitude for the signed kinds).
SIZE_RANGES = {"stuck": (2.0, 5.0), "bias": (0.5, 3.0), "drift": (0.2, 2.0), "noise": (0.5, 2.0),
               "oscillation": (0.5, 2.0), "lag": (0.2, 1.0)}


def test_parse_and_draw_statistics():
    camp = parse(GOOD)
    assert camp.applies_to("validation") and not camp.applies_to("estimation")
    assert [k.kind for k in camp.kinds] == list(FAULT_KINDS)  # GOOD lists every kind
    rng = np.random.default_rng(3)
    specs = [draw_fault(camp, rng) for _ in range(4000)]
    faulty = [s for s in specs if s is not None]
    assert abs(len(faulty) / 4000 - 0.6) < 0.03
    by_kind = {k: [s for s in faulty if s.kind == k] for k in FAULT_KINDS}
    for kind, drawn in by_kind.items():
        share = (2 if kind == "stuck" else 1) / 7  # stuck has weight 2, the others 1
        assert abs(len(drawn) / len(faulty) - share) < 0.03, kind
        lo, hi = SIZE_RANGES[kind]
        assert all(lo <= abs(s.size) <= hi for s in drawn), kind
        positive = np.mean([s.size > 0 for s in drawn])
        assert (0.4 < positive < 0.6) if kind in SIGNED else positive == 1.0, kind
        assert all(10.0 <= s.onset_s <= 50.0 for s in drawn)
        # only the noise kind has a duration range; the others last to the end of the flight
        assert all((2.0 <= s.duration_s <= 8.0) if kind == "noise" else s.duration_s is None
                   for s in drawn), kind
        assert all((s.seed is not None) == (kind == "noise") for s in drawn), kind
        assert all((0.5 <= s.frequency_hz <= 3.0) if kind == "oscillation"
                   else s.frequency_hz is None for s in drawn), kind


def test_draw_is_reproducible_and_consumes_fixed_randoms():
    camp = parse(GOOD)
    a = [draw_fault(camp, np.random.default_rng(i)) for i in range(50)]
    b = [draw_fault(camp, np.random.default_rng(i)) for i in range(50)]
    assert a == b
    # whatever the outcome, the generator advances by the same amount
    never = parse({**GOOD, "probability": 0.0})
    r1, r2 = np.random.default_rng(9), np.random.default_rng(9)
    draw_fault(camp, r1), draw_fault(never, r2)
    assert r1.random() == r2.random()
    assert draw_fault(None, r1) is None


def test_stuck_at_absolute_value_range():
    camp = parse({"onset_s": 5.0, "stuck": {"value_deg": [10.0, 12.0]}})
    s = draw_fault(camp, np.random.default_rng(0))
    assert s.kind == "stuck" and 10.0 <= s.value_deg <= 12.0 and s.onset_s == 5.0


@pytest.mark.parametrize(
    "change, key, problem",
    [
        ({"probability": 1.5}, "faults.probability", r"1.5 is out of range \(must be <= 1\)"),
        ({"probability": "high"}, "faults.probability", "expected a finite number, got 'high'"),
        ({"onset_s": [50.0, 10.0]}, "faults.onset_s", "min 50 is larger than max 10"),
        ({"onset_s": [-5.0, 10.0]}, "faults.onset_s", r"-5 is out of range \(must be >= 0\)"),
        ({"onset_s": "soon"}, "faults.onset_s", r"expected a number or \[min, max\]"),
        ({"splits": ["training"]}, "faults.splits", "'training' is not one of structure"),
        ({"splits": []}, "faults.splits", "expected at least one name"),
        ({"icing": {}}, "faults.icing", r"in \[faults\] \(known: .*stuck"),
        ({"kinds": ["icing"]}, "faults.kinds", "'icing' is not one of stuck"),
        ({"stuck": {"offset": [1, 2]}}, "faults.stuck.offset_deg", None),  # missing
        ({"stuck": {"offset_deg": [1, 2], "wieght": 2}}, "faults.stuck.wieght",
         r"in \[faults.stuck\] \(known: duration_s, offset_deg, value_deg, weight\)"),
        ({"bias": {"size_deg": [1, 2], "frequency_hz": 1.0}}, "faults.bias.frequency_hz",
         r"in \[faults.bias\]"),
        ({"drift": {}}, "faults.drift.rate_dps", None),
        ({"oscillation": {"amplitude_deg": [1, 2]}}, "faults.oscillation.frequency_hz",
         "an oscillation fault needs a"),
        ({"oscillation": {"amplitude_deg": [1, 2], "frequency_hz": [0, 1]}},
         "faults.oscillation.frequency_hz", r"0 is out of range \(must be > 0\)"),
        ({"noise": {"std_deg": [-1, 2]}}, "faults.noise.std_deg",
         r"-1 is out of range \(must be >= 0\)"),
        ({"noise": {"std_deg": [1, 2], "duration_s": [0, 2]}}, "faults.noise.duration_s",
         r"must be > 0"),
        ({"lag": {"tau_s": [0.1, 0.2], "weight": -1}}, "faults.lag.weight",
         r"-1 is out of range \(must be >= 0\)"),
        ({"bias": 3}, "faults.bias", "expected a table, got 3"),
    ],
)
def test_bad_config_names_key(change, key, problem):
    with pytest.raises(ConfigError) as exc:
        parse({**GOOD, **change}, "faults-x.toml")
    msg = str(exc.value)
    k = key.replace(".", r"\.")
    assert re.match(rf"^faults-x\.toml: (key '{k}': |unknown key '{k}' |missing key '{k}'$)",
                    msg), msg
    assert problem is None or re.search(problem, msg), msg


def test_missing_onset_and_no_kinds():
    with pytest.raises(ConfigError, match=r"^s: missing key 'faults.onset_s'$"):
        parse({"bias": {"size_deg": 1.0}}, "s")
    with pytest.raises(ConfigError, match=r"^s: key 'faults.kinds': names no fault kind"):
        parse({"onset_s": 1.0}, "s")
    with pytest.raises(ConfigError, match=r"^s: missing table \[faults.drift\]$"):
        parse({"onset_s": 1.0, "kinds": ["drift"]}, "s")
    with pytest.raises(ConfigError, match=r"^s: key 'faults.kinds': the kinds' weights sum to 0"):
        parse({"onset_s": 1.0, "bias": {"size_deg": 1.0, "weight": 0}}, "s")


def test_campaign_dataclasses_validate_on_construction():
    bias = KindDraw("bias", 1.0, (0.5, 2.0))
    assert FaultCampaign(0.5, [10, 20], [bias]) == FaultCampaign(0.5, (10.0, 20.0), (bias,))
    with pytest.raises(FieldError, match=r"^KindDraw: key 'size_range': min 2 is larger"):
        KindDraw("bias", 1.0, (2.0, 0.5))
    with pytest.raises(FieldError, match=r"^KindDraw: key 'size_range': -1 is out of range"):
        KindDraw("lag", 1.0, (-1.0, 0.5))  # a negative time constant
    with pytest.raises(FieldError, match=r"^KindDraw: key 'frequency_range_hz': an oscillation"):
        KindDraw("oscillation", 1.0, (0.5, 1.0))
    with pytest.raises(FieldError, match=r"^FaultCampaign: key 'onset_range_s': min 20 is"):
        FaultCampaign(0.5, (20.0, 10.0), (bias,))
    with pytest.raises(FieldError, match=r"^FaultCampaign: key 'probability': 2 is out of"):
        FaultCampaign(2.0, (10.0, 20.0), (bias,))
    with pytest.raises(FieldError, match=r"^FaultCampaign: key 'kinds': lists a kind twice"):
        FaultCampaign(0.5, (10.0, 20.0), (bias, bias))
    with pytest.raises(FieldError, match=r"^FaultCampaign: key 'splits': 'training' is not"):
        FaultCampaign(0.5, (10.0, 20.0), (bias,), ("training",))


def test_manifest_columns():
    from aoa_vs.flightgen.faults import manifest_columns

    assert manifest_columns({}) == {}  # scenario without [faults]: manifest unchanged
    none = manifest_columns({"faults": None})
    assert set(none) >= {"fault_kind", "fault_onset_s", "fault_size"}
    assert all(v is None for v in none.values())
    rec = FaultSpec("drift", onset_s=3.0, size=0.5).to_dict()
    cols = manifest_columns({"faults": rec})
    assert cols["fault_kind"] == "drift" and cols["fault_size_unit"] == "deg/s"
