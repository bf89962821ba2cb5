"""Data-bus timing: word refresh rate, latency, and the recorder's sample-and-hold at 50 Hz.

A source (air-data computer, inertial unit, flight-control computer) samples its signal at the
word instants ``s_k = phase + k / refresh_hz`` and the word reaches the recorder ``latency_s``
later. The recorder's sample at ``t_n = n / rate_hz`` holds the newest word received by then.
Everything is on the log's sample grid: the word sampled at ``s_k`` carries the signal's log
sample at or before ``s_k`` (the signals exist at the log rate), so the result is exact to the
sample and testable as such. Before the first word of the record arrives the recorder holds
the first sample (the flight starts trimmed after the settling time).

Defaults (class figures, see ``docs/simulation.md``): ARINC 429 practice for air-data words
(AoA label 221, CAS 206, Mach 205, TAS 210, altitude 203) is a refresh of about 16 Hz
(62.5 ms) and a latency of about 60 ms from the pressure sample to the recorder (ADC frame,
filtering, transmission); inertial words (body rates and accelerations, attitude; ARINC 704
and 738 inertial systems) are refreshed faster, here 50 Hz with 20 ms latency; surface
positions from the flight-control computers likewise. These are representative figures, not
one installation's interface control document. The phase of each bus against the recorder is
drawn per flight: avionics buses are asynchronous.
"""

from __future__ import annotations

import math

import numpy as np

#: Float tolerance on the sample grid (s): word instants that land on a sample count as on it.
_EPS_S = 1e-9


def hold_indices(n: int, rate_hz: float, refresh_hz: float, latency_s: float,
                 phase_s: float = 0.0) -> np.ndarray:
    """Index of the source sample each of ``n`` recorder samples shows (module docstring).

    ``refresh_hz <= 0`` means a word at every log sample (a pure delay of ``latency_s``).
    """
    if n <= 0:
        return np.zeros(0, dtype=np.int64)
    dt = 1.0 / rate_hz
    t = np.arange(n) * dt
    if refresh_hz <= 0.0:
        period, phase_s = dt, 0.0
    else:
        period = 1.0 / refresh_hz
        phase_s = math.fmod(phase_s, period)
    # newest word k with s_k + latency <= t_n
    k = np.floor((t - latency_s - phase_s) / period + _EPS_S / period)
    s = phase_s + k * period
    idx = np.floor(s / dt + _EPS_S).astype(np.int64)
    return np.clip(idx, 0, n - 1)


def sample_and_hold(x: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """The recorded signal: ``x`` at the source samples ``idx`` (see :func:`hold_indices`)."""
    return np.asarray(x, dtype=float)[idx]


def draw_phase(rng: np.random.Generator, refresh_hz: float) -> float:
    """A bus's phase against the recorder, uniform over one word period (one draw always)."""
    u = float(rng.random())
    return u / refresh_hz if refresh_hz > 0.0 else 0.0
