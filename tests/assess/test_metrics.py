import numpy as np
import pytest

from aoa_vs.assess import metrics as mt


def test_eq21_eq22_on_known_errors():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    flights = [
        (y, y - np.array([0.1, -0.1, 0.1, -0.1])),  # mean |e| 0.1, peak 0.1
        (y, y - np.array([0.0, 0.0, 0.0, 0.8])),  # mean |e| 0.2, peak 0.8
        (y, y - np.array([0.3, 0.3, 0.3, 0.3])),  # mean |e| 0.3, peak 0.3
    ]
    errors = [mt.simulation_error(a, b) for a, b in flights]
    assert mt.max_mean_abs_error(errors) == pytest.approx(0.3)
    assert mt.max_peak_abs_error(errors) == pytest.approx(0.8)
    agg = mt.aggregate_metrics([mt.flight_metrics(a, b) for a, b in flights])
    assert agg["max_mean_abs_error_deg"] == pytest.approx(0.3)
    assert agg["max_peak_abs_error_deg"] == pytest.approx(0.8)
    assert agg["n_flights"] == 3
    # Pooled over all 12 samples.
    e = np.concatenate(errors)
    assert agg["bias_deg"] == pytest.approx(e.mean())
    assert agg["rms_error_deg"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert agg["alpha_range_deg"] == pytest.approx(3.0)


def test_mse_is_mean_absolute_not_squared():
    y = np.zeros(4) + 10.0
    m = mt.flight_metrics(y, y - np.array([2.0, -2.0, 2.0, -2.0]))
    assert m.mean_abs_error_deg == pytest.approx(2.0)  # a squared error would give 4
    assert m.bias_deg == pytest.approx(0.0)
    assert m.rms_error_deg == pytest.approx(2.0)


def test_nmse_eq5():
    y = np.array([3.0, 4.0])
    e = np.array([0.3, 0.4])
    assert mt.nmse_pct(y, e) == pytest.approx(100 * 0.25 / 25)


def test_aggregate_weights_rms_by_length():
    a = mt.flight_metrics(np.zeros(100), -np.ones(100))  # e = +1 over 100 samples
    b = mt.flight_metrics(np.zeros(300), np.zeros(300))  # e = 0 over 300 samples
    agg = mt.aggregate_metrics([a, b])
    assert agg["rms_error_deg"] == pytest.approx(0.5)
    assert agg["bias_deg"] == pytest.approx(0.25)


def test_shape_mismatch_and_empty():
    with pytest.raises(ValueError, match=r"shape mismatch: actual \(3,\), simulated \(4,\)"):
        mt.simulation_error(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError, match="no samples to assess"):
        mt.flight_metrics(np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="no flights to aggregate"):
        mt.aggregate_metrics([])


def test_binned_abs_error():
    x = np.repeat(np.arange(4.0), 50)
    e = np.repeat([0.1, -0.2, 0.3, -0.4], 50)
    b = mt.binned_abs_error(x, e, n_bins=4, min_count=10)
    np.testing.assert_allclose(b["mean_abs"], [0.1, 0.2, 0.3, 0.4])
    np.testing.assert_array_equal(b["count"], [50, 50, 50, 50])
    b = mt.binned_abs_error(x, e, n_bins=4, min_count=60)
    assert np.isnan(b["mean_abs"]).all()


def test_band_rms_separates_bias_from_high_frequency():
    rate = 50.0
    t = np.arange(5000) / rate
    e = 0.2 + 0.1 * np.sqrt(2) * np.sin(2 * np.pi * 5.0 * t)
    low, high = mt.band_rms(e, rate, [(0.0, 0.5), (0.5, 25.0)])
    assert low == pytest.approx(0.2, rel=1e-6)
    assert high == pytest.approx(0.1, rel=1e-6)
    assert low**2 + high**2 == pytest.approx(np.mean(e**2))
