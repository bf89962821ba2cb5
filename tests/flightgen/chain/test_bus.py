"""Bus refresh, latency and the recorder's hold, exact to the sample."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from aoa_vs.flightgen.chain import bus


def _brute_force(n: int, rate: int, refresh: Fraction, latency: Fraction, phase: Fraction):
    """Newest word k with s_k + latency <= t_n; its value: the sample at or before s_k."""
    out = []
    for i in range(n):
        t = Fraction(i, rate)
        k = 0
        while phase + (k + 1) / refresh + latency <= t:
            k += 1
        s = phase + k / refresh
        if s + latency > t:  # no word of the record yet: the first sample
            out.append(0)
            continue
        out.append(int(s * rate))  # floor: the log sample at or before the word instant
    return np.array(out)


@pytest.mark.parametrize("refresh, latency, phase", [
    (Fraction(16), Fraction(6, 100), Fraction(1, 100)),
    (Fraction(16), Fraction(0), Fraction(0)),
    (Fraction(16), Fraction(6, 100), Fraction(3, 50)),
    (Fraction(50), Fraction(2, 100), Fraction(7, 1000)),
    (Fraction(20), Fraction(1, 100), Fraction(1, 20 * 3)),
])
def test_hold_indices_exact_to_the_sample(refresh, latency, phase):
    n = 300
    got = bus.hold_indices(n, 50.0, float(refresh), float(latency), float(phase))
    assert np.array_equal(got, _brute_force(n, 50, refresh, latency, phase))


def test_synchronous_and_pure_delay():
    assert np.array_equal(bus.hold_indices(100, 50.0, 50.0, 0.0, 0.0), np.arange(100))
    assert np.array_equal(bus.hold_indices(100, 50.0, 0.0, 0.0), np.arange(100))
    delayed = bus.hold_indices(100, 50.0, 0.0, 0.06)
    assert np.array_equal(delayed, np.maximum(np.arange(100) - 3, 0))


def test_16hz_hold_repeats_words_and_60ms_latency_shows():
    x = np.arange(500, dtype=float)
    y = bus.sample_and_hold(x, bus.hold_indices(500, 50.0, 16.0, 0.06, 0.0))
    # A word every 62.5 ms: 3 or 4 recorder samples show the same value.
    runs = np.diff(np.flatnonzero(np.diff(y)))
    assert set(runs) <= {3, 4}
    # The newest value shown is 60-122.5 ms old (latency plus up to one period, plus the
    # sample grid).
    age = (x - y)[50:] / 50.0
    assert age.min() >= 0.06 - 1e-9 and age.max() <= 0.06 + 0.0625 + 0.02 + 1e-9


def test_phase_draw_is_one_period_and_one_draw():
    rng = np.random.default_rng(1)
    ph = [bus.draw_phase(rng, 16.0) for _ in range(1000)]
    assert 0.0 <= min(ph) and max(ph) < 1 / 16
    a, b = np.random.default_rng(2), np.random.default_rng(2)
    bus.draw_phase(a, 0.0)
    bus.draw_phase(b, 16.0)
    assert a.random() == b.random()  # the stream advances the same for every figure
