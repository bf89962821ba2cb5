import numpy as np
import pytest

from aoa_vs.errors import ConfigError, DataError
from aoa_vs.ingest.resample import lowpass, resample_columns, uniform_grid

RATE = 100.0
T = np.arange(4000) / RATE


def amplitude(y, f):
    """Amplitude of the f-Hz component over the second half (after any transient)."""
    t, y = T[2000:], y[2000:]
    c = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)])
    return float(np.hypot(*np.linalg.lstsq(c, y, rcond=None)[0]))


@pytest.mark.parametrize("order", [1, 2, 4])
def test_butterworth_gain_is_minus_3_db_at_the_cut_off(order):
    y = lowpass(np.sin(2 * np.pi * 5.0 * T), 5.0, RATE, order=order)
    assert amplitude(y, 5.0) == pytest.approx(2**-0.5, rel=2e-3)


def test_zero_phase_squares_the_gain_and_has_no_delay():
    x = np.sin(2 * np.pi * 5.0 * T)
    y = lowpass(x, 5.0, RATE, order=2, zero_phase=True)
    assert amplitude(y, 5.0) == pytest.approx(0.5, rel=2e-3)
    slow = np.sin(2 * np.pi * 0.2 * T)
    np.testing.assert_allclose(lowpass(slow, 5.0, RATE, zero_phase=True)[100:-100], slow[100:-100],
                               atol=1e-3)


def test_causal_filter_starts_in_steady_state():
    y = lowpass(np.full(50, 3.0), 2.0, RATE)
    np.testing.assert_allclose(y, 3.0, rtol=1e-12)


def test_cut_off_must_be_below_nyquist():
    with pytest.raises(DataError, match="f.csv: column 'x_deg': lowpass_hz 60 must lie below"):
        lowpass(np.zeros(10), 60.0, RATE, source="f.csv", column="x_deg")


def test_uniform_grid_and_downsampling():
    np.testing.assert_allclose(uniform_grid(1.0, 2.0, 4.0), [1.0, 1.25, 1.5, 1.75, 2.0])
    x = np.sin(2 * np.pi * 0.5 * T) + np.sin(2 * np.pi * 30.0 * T)  # 30 Hz aliases at 20 Hz
    grid, out, rec = resample_columns(T, {"x": x}, 20.0, "f")
    assert rec["source_rate_hz"] == 100.0 and rec["anti_alias"].startswith("butterworth")
    np.testing.assert_allclose(np.diff(grid), 0.05)
    ref = np.sin(2 * np.pi * 0.5 * grid)
    assert np.abs(out["x"] - ref)[20:-20].max() < 0.01  # the 30 Hz part is gone, not aliased
    with pytest.raises(ConfigError, match="positive number of Hz"):
        resample_columns(T, {"x": x}, -1.0, "f")
