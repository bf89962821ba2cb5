"""Resampling of a log onto a uniform time grid, and the low-pass filters the mapping can ask for.

Lags of an identified model are counted in samples of the rate it was fitted at, so a log of
another rate must be brought to that rate explicitly (``--resample-hz``), never silently.
Down-sampling low-passes first (zero-phase Butterworth, cut-off 0.8 x the new Nyquist frequency)
so that content above the new Nyquist frequency does not alias; then every channel is
interpolated linearly onto ``t0 + k / rate_hz``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..errors import ConfigError, DataError

#: Cut-off of the anti-alias filter as a fraction of the new Nyquist frequency.
ANTI_ALIAS_FRACTION = 0.8
_FILTER_ORDER = 4


def uniform_grid(t0: float, t1: float, rate_hz: float) -> np.ndarray:
    """``t0 + k / rate_hz`` for every k with the time not beyond ``t1`` (plus round-off)."""
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    return t0 + np.arange(n) / rate_hz


def resample_columns(t: np.ndarray, columns: Mapping[str, np.ndarray], rate_hz: float,
                     source: str) -> tuple[np.ndarray, dict[str, np.ndarray], dict]:
    """Resample every column to ``rate_hz``; return the new time, columns and a record of what
    was done (for the flight metadata)."""
    if not np.isfinite(rate_hz) or rate_hz <= 0:
        raise ConfigError(f"resample rate must be a positive number of Hz, not {rate_hz!r}")
    step = float(np.median(np.diff(t)))
    source_rate = 1.0 / step
    grid = uniform_grid(float(t[0]), float(t[-1]), rate_hz)
    if len(grid) < 2:
        raise DataError(f"{source}: too short to resample at {rate_hz:g} Hz")
    filtered = rate_hz < source_rate * 0.999
    out = {}
    if filtered:
        from scipy.signal import butter, sosfiltfilt

        cutoff = ANTI_ALIAS_FRACTION * 0.5 * rate_hz
        sos = butter(_FILTER_ORDER, cutoff, fs=source_rate, output="sos")
        padlen = min(3 * (2 * len(sos) + 1), len(t) - 1)
        for col, x in columns.items():
            out[col] = np.interp(grid, t, sosfiltfilt(sos, x, padlen=padlen))
    else:
        for col, x in columns.items():
            out[col] = np.interp(grid, t, x)
    record = {"source_rate_hz": float(f"{source_rate:.9g}"), "rate_hz": rate_hz,
              "method": "linear interpolation",
              "anti_alias": (f"butterworth order {_FILTER_ORDER}, zero-phase, "
                             f"{ANTI_ALIAS_FRACTION * 0.5 * rate_hz:g} Hz") if filtered else None}
    return grid, out, record


def lowpass(x: np.ndarray, cutoff_hz: float, rate_hz: float, *, order: int = 2,
            zero_phase: bool = False, source: str = "", column: str = "") -> np.ndarray:
    """Butterworth low-pass of ``x`` sampled at ``rate_hz``.

    Causal by default (started in steady state at the first sample, so there is no start-up
    transient): what a sensor on board can compute. ``zero_phase`` filters forward and backward
    (no delay, order doubled), for post-flight reconstruction only.
    """
    from scipy.signal import butter, sosfilt, sosfilt_zi, sosfiltfilt

    if not 0 < cutoff_hz < 0.5 * rate_hz:
        raise DataError(f"{source}: column {column!r}: lowpass_hz {cutoff_hz:g} must lie below "
                        f"the Nyquist frequency {0.5 * rate_hz:g} Hz")
    sos = butter(order, cutoff_hz, fs=rate_hz, output="sos")
    if zero_phase:
        return sosfiltfilt(sos, x, padlen=min(3 * (2 * len(sos) + 1), len(x) - 1))
    y, _ = sosfilt(sos, x, zi=sosfilt_zi(sos) * x[0])
    return y
