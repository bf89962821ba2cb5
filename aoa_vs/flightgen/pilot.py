"""The pilot: a drawn manoeuvre programme on stick, wheel and pedal, plus a stabilising loop.

The programme (:func:`draw_programme`) is a pure function of the scenario's pilot table, the
flight's length and a seed. Each axis gets its own sequence of manoeuvres separated by random
gaps, so the three axes overlap and the excitation is rich:

* ``doublet``: +A for T, -A for T (T drawn from ``pulse_s``);
* ``3211``: +A, -A, +A, -A for 3, 2, 1, 1 units of T/2 (the classic 3-2-1-1 of flight test);
* ``multisine``: five Schroeder-phased sines log-spaced over ``multisine_band_hz``;
* ``random``: white noise through a 2nd-order low-pass at a cutoff drawn from
  ``random_cutoff_hz``.

The square inputs pass through a 0.08 s first-order lag (a hand, not a step function) and the
smooth ones get 1 s raised-cosine tapers. Every manoeuvre is scaled to its drawn peak amplitude
A (normalised control, random sign).

:class:`PilotLoop` is the stabilising pilot the manoeuvres are added to: pitch-attitude hold with
pitch-rate damping on the stick, a wing leveller on the wheel and a PI speed hold on the
throttle acting on CAS low-passed over ``speed_filter_s`` (with throttle fixed at trim the speed
wanders 20-40 kt within a flight; chasing every gust would make the throttle noise). Its gains are
deliberately low so that the manoeuvres, not the loop, dominate above ~0.2 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import signal

from .scenario import LoopGains, PilotSpec

AXES = ("stick", "wheel", "pedal")
_HAND_TAU_S = 0.08
_TAPER_S = 1.0


@dataclass(frozen=True)
class Manoeuvre:
    axis: str
    kind: str
    start_s: float
    duration_s: float
    amplitude_norm: float

    def to_dict(self) -> dict[str, Any]:
        return {"axis": self.axis, "kind": self.kind, "start_s": round(self.start_s, 4),
                "duration_s": round(self.duration_s, 4),
                "amplitude_norm": round(self.amplitude_norm, 6)}


@dataclass(frozen=True)
class Programme:
    """Manoeuvre inputs sampled at ``rate_hz`` (added to the loop's commands)."""

    rate_hz: float
    stick: np.ndarray
    wheel: np.ndarray
    pedal: np.ndarray
    manoeuvres: tuple[Manoeuvre, ...]


def square_wave(pattern: tuple[float, ...], unit_s: float, rate_hz: float) -> np.ndarray:
    """Concatenated +-1 pulses of ``pattern`` units (e.g. (3, -2, 1, -1) for a 3-2-1-1)."""
    parts = [np.full(max(1, round(abs(p) * unit_s * rate_hz)), math.copysign(1.0, p))
             for p in pattern]
    return np.concatenate(parts)


def multisine(duration_s: float, band_hz: tuple[float, float], rate_hz: float,
              n_tones: int = 5) -> np.ndarray:
    """Equal-amplitude tones with Schroeder phases (low crest factor), peak 1."""
    t = np.arange(max(2, round(duration_s * rate_hz))) / rate_hz
    freqs = np.geomspace(band_hz[0], band_hz[1], n_tones)
    k = np.arange(1, n_tones + 1)
    phases = -np.pi * k * (k - 1) / n_tones
    x = np.sin(2 * np.pi * freqs[:, None] * t[None, :] + phases[:, None]).sum(axis=0)
    return x / np.max(np.abs(x))


def smoothed_random(duration_s: float, cutoff_hz: float, rate_hz: float,
                    rng: np.random.Generator) -> np.ndarray:
    """Low-passed white noise (2nd-order Butterworth), peak 1."""
    n = max(2, round(duration_s * rate_hz))
    b, a = signal.butter(2, min(cutoff_hz / (rate_hz / 2), 0.99))
    x = signal.lfilter(b, a, rng.standard_normal(n + int(rate_hz * 5)))[-n:]
    return x / np.max(np.abs(x))


def taper(x: np.ndarray, rate_hz: float, taper_s: float = _TAPER_S) -> np.ndarray:
    """Raised-cosine fade in and out, so smooth inputs start and end at zero."""
    m = min(len(x) // 2, round(taper_s * rate_hz))
    if m == 0:
        return x
    w = np.ones(len(x))
    ramp = 0.5 - 0.5 * np.cos(np.pi * np.arange(m) / m)
    w[:m] = ramp
    w[len(x) - m:] = ramp[::-1]
    return x * w


def hand_lag(x: np.ndarray, rate_hz: float, tau_s: float = _HAND_TAU_S) -> np.ndarray:
    """First-order lag starting from rest (the pilot's hand on a square input)."""
    a = 1.0 - math.exp(-1.0 / (rate_hz * tau_s))
    return signal.lfilter([a], [1.0, a - 1.0], x)


def _shape(kind: str, spec: PilotSpec, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    if kind == "doublet":
        x = hand_lag(np.concatenate([square_wave((1, -1), rng.uniform(*spec.pulse_s), rate_hz),
                                     np.zeros(round(0.5 * rate_hz))]), rate_hz)
    elif kind == "3211":
        unit = rng.uniform(*spec.pulse_s) / 2
        x = hand_lag(np.concatenate([square_wave((3, -2, 1, -1), unit, rate_hz),
                                     np.zeros(round(0.5 * rate_hz))]), rate_hz)
    elif kind == "multisine":
        lo, hi = spec.multisine_band_hz
        x = taper(multisine(rng.uniform(*spec.multisine_s), (lo, max(hi, lo * 1.01)), rate_hz),
                  rate_hz)
    elif kind == "random":
        x = taper(smoothed_random(rng.uniform(*spec.random_s),
                                  rng.uniform(*spec.random_cutoff_hz), rate_hz, rng), rate_hz)
    else:  # pragma: no cover - the scenario parser rejects unknown kinds
        raise ValueError(kind)
    return x / max(np.max(np.abs(x)), 1e-12)


def draw_programme(spec: PilotSpec, n_samples: int, rate_hz: float, start_s: float,
                   seed: int) -> Programme:
    """Draw the manoeuvres of one flight; inputs are zero before ``start_s``."""
    rng = np.random.default_rng(seed)
    arrays: dict[str, np.ndarray] = {}
    events: list[Manoeuvre] = []
    for axis in AXES:
        out = np.zeros(n_samples)
        amp_range = getattr(spec, f"{axis}_norm")
        t = start_s + rng.uniform(0.0, spec.gap_s[1])
        while True:
            kind = spec.manoeuvres[int(rng.integers(len(spec.manoeuvres)))]
            amp = rng.uniform(*amp_range) * (1.0 if rng.random() < 0.5 else -1.0)
            shape = amp * _shape(kind, spec, rate_hz, rng)
            i0 = round(t * rate_hz)
            if i0 >= n_samples:
                break
            seg = shape[: n_samples - i0]
            out[i0:i0 + len(seg)] += seg
            events.append(Manoeuvre(axis, kind, i0 / rate_hz, len(shape) / rate_hz, amp))
            t = (i0 + len(shape)) / rate_hz + rng.uniform(*spec.gap_s)
        arrays[axis] = out
    return Programme(rate_hz=rate_hz, manoeuvres=tuple(events), **arrays)


@dataclass
class PilotLoop:
    """Stabilising pilot: attitude hold, wing leveller, PI speed hold (module docstring).

    Sign conventions are JSBSim's: positive elevator command pitches nose down, positive
    aileron command rolls right. Commands are clipped to [-1, 1] (throttle to [0, 1]).
    """

    gains: LoopGains
    elevator_trim: float
    aileron_trim: float
    rudder_trim: float
    throttle_trim: float
    theta_ref_deg: float
    kcas_ref: float
    dt_s: float
    speed_integral_kt_s: float = 0.0
    kcas_filtered: float | None = None
    #: The speed filter's gain per step (0: no filter), fixed by ``gains`` and ``dt_s``.
    _k_speed: float = field(init=False, repr=False, default=0.0)

    def __post_init__(self) -> None:
        tau = self.gains.speed_filter_s
        self._k_speed = 1.0 - math.exp(-self.dt_s / tau) if tau > 0.0 else 0.0

    def commands(self, theta_deg: float, q_dps: float, phi_deg: float, p_dps: float,
                 kcas: float, stick: float = 0.0, wheel: float = 0.0,
                 pedal: float = 0.0) -> tuple[float, float, float, float]:
        """(elevator, aileron, rudder, throttle) commands for the current state."""
        # Called at every sample of every flight: plain float arithmetic on locals.
        g = self.gains
        elev = (self.elevator_trim + stick
                - g.theta_norm_per_deg * (self.theta_ref_deg - theta_deg)
                + g.q_norm_per_dps * q_dps)
        ail = self.aileron_trim + wheel - g.phi_norm_per_deg * phi_deg - g.p_norm_per_dps * p_dps
        kf = self.kcas_filtered
        if kf is None or g.speed_filter_s <= 0.0:
            kf = kcas
        else:
            kf += self._k_speed * (kcas - kf)
        self.kcas_filtered = kf
        err = self.kcas_ref - kf
        integral = self.speed_integral_kt_s
        thr = self.throttle_trim + g.speed_norm_per_kt * err \
            + g.speed_int_norm_per_kt_s * integral
        # Anti-windup: integrate only while the throttle is not saturated in that direction.
        if (thr < 1.0 or err < 0.0) and (thr > 0.0 or err > 0.0):
            self.speed_integral_kt_s = integral + err * self.dt_s
        rud = self.rudder_trim + pedal
        return (-1.0 if elev < -1.0 else 1.0 if elev > 1.0 else elev,
                -1.0 if ail < -1.0 else 1.0 if ail > 1.0 else ail,
                -1.0 if rud < -1.0 else 1.0 if rud > 1.0 else rud,
                0.0 if thr < 0.0 else 1.0 if thr > 1.0 else thr)
