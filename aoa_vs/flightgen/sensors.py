"""Sensor models: what the air data computer, AHRS, AoA vanes and surface sensors report.

Each measured column is its true value passed, in this order, through a first-order lag
(transducer and anti-alias filtering), plus a per-flight bias (constant within a flight,
drawn N(0, bias_std)), plus white noise N(0, noise_std) per 50 Hz sample, then quantised to
the word resolution. Pure functions on arrays; every column draws from its own generator
keyed by (sensor seed, column name), so adding a column never changes another one.

Default levels (one standard deviation; resolution = quantisation step; lag = time constant).
The white-noise figures are at least the issue's floor (accelerations 0.003 g, dynamic
pressure 0.2 psf, TAS 0.5 kt, surfaces 0.05 deg, pitch 0.05 deg, vane 0.1 deg); resolutions
are those of the ARINC 429 BNR words that carry each signal (e.g. label 210 TAS and 206 CAS
0.0625 kt, 203 altitude 1 ft, 205 Mach 6.25e-5, 221 AoA ~0.044 deg, 324/325 pitch/roll
~0.01 deg, 331/333 body accelerations ~0.001 g); biases and lags are typical of
transport-category ADC/AHRS specifications after calibration (bias in the order of the
specified static accuracy; lags from pneumatic lines and output filtering). They are class
figures, not one part's datasheet.

=========  ==========================  =========  =========  ==========  =======
channel    columns                     bias_std   noise_std  resolution  lag_s
=========  ==========================  =========  =========  ==========  =======
accel      az_g, ax_g, ay_g  [g]        0.002      0.003      0.001       0.02
rate       q/p/r_dps  [deg/s]           0.05       0.05       0.015       0.02
attitude   theta_deg, phi_deg           0.10       0.05       0.01        0.02
heading    psi_deg                      0.50       0.10       0.01        0.02
qbar       qbar_psf                     0.30       0.20       0.01        0.05
airspeed   tas_kt, cas_kt               0.50       0.50       0.0625      0.05
mach       mach_mach                    0.001      0.001      6.25e-5     0.05
altitude   altitude_ft                  10.0       2.0        1.0         0.05
vane       alpha_vane_deg               0.10       0.10       0.044       0.05
surface    elevator/stabilizer/aileron/ 0.05       0.05       0.02        0.01
           rudder/flap/slat_deg
weight     gross_weight_fms_lbs         0.01 (x W) 0          0           0
static     static pressure [psf]        0.20       0.15       0           0.05
pitot      total pressure [psf]         0.20       0.15       0           0.05
tat        total air temperature [K]    0.50       0.10       0           1.0
=========  ==========================  =========  =========  ==========  =======

The ``static``, ``pitot`` and ``tat`` channels feed the air-data computer of the realistic
chain (:mod:`aoa_vs.flightgen.chain.airdata`): there qbar, airspeed, Mach and altitude are
derived from them and keep only their word resolution from the table (their bias, noise and
lag figures belong to the independent-channel air data of the ideal chain). What the chain
adds in front of these models (sensor stations, vane dynamics, buses) is described in
:mod:`aoa_vs.flightgen.chain`.

The weight channel is the FMS gross weight, the only weight an on-board virtual sensor has: the
zero-fuel weight from the load sheet plus the fuel quantity, then decremented by the fuel-flow
integral. Its error is multiplicative and fixed for the flight, ``W_fms = W (1 + eps)`` with
``eps ~ N(0, bias_std)`` (``bias_std`` and ``noise_std`` of this channel are FRACTIONS of the
weight, ``resolution`` is in lbs): standard passenger and baggage masses (EASA/FAA standard-mass
tables: +-5-10 % on the payload of a 90-seat aircraft, i.e. +-1-2 % of gross weight) and the
fuel gauging tolerance (about +-1-2 % of the fuel on board) give about 1 % of gross weight.
``gross_weight_lbs`` stays the truth (JSBSim's mass).

The vane channel's figures act on the local flow angle at the vane station that the chain
forms (:mod:`aoa_vs.flightgen.chain.vane`); ``alpha_vane_true_deg`` is that angle without
sensor errors.

Mode ``noise-free`` sets every figure to zero: measured equals true, up to what the chain
adds without any random error (bus hold and latency, vane dynamics).
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from scipy import signal

from ..errors import ConfigError
from ..fields import Fields, Invalid, as_number

SENSOR_CHANNELS = ("accel", "rate", "attitude", "heading", "qbar", "airspeed", "mach",
                   "altitude", "vane", "surface", "weight", "static", "pitot", "tat")
#: The channels the realistic air-data computer derives from pressures and temperature.
AIRDATA_CHANNELS = ("qbar", "airspeed", "mach", "altitude")
SENSOR_MODES = ("default", "noise-free")


@dataclass(frozen=True)
class ChannelSpec:
    """One sensor channel, in the channel's unit: per-flight bias (std), white noise (std),
    quantisation step and first-order lag time constant."""

    bias_std: float
    noise_std: float
    resolution: float
    lag_s: float

    def __post_init__(self) -> None:
        f = Fields(self)
        for name in CHANNEL_FIGURES:
            f.number(name, *FIGURE_BOUNDS)


#: The figures of a channel, and the bounds every one of them lies in.
CHANNEL_FIGURES = ("bias_std", "noise_std", "resolution", "lag_s")
FIGURE_BOUNDS = (0.0, 1e3)


@dataclass(frozen=True)
class SensorSpec:
    """The scenario's ``[sensors]`` table: a mode and per-channel overrides
    (channel -> figure -> value, in the channel's unit)."""

    mode: str = "default"
    overrides: Mapping[str, Mapping[str, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = Fields(self)
        f.string("mode", SENSOR_MODES)
        overrides = f.mapping("overrides")
        f.keys("overrides", SENSOR_CHANNELS, "sensor channel")
        for channel, figures in overrides.items():
            key = f"overrides.{channel}"
            f.that(isinstance(figures, Mapping), key, f"expected a table, got {figures!r}")
            out = {}
            for name, value in figures.items():
                f.that(name in CHANNEL_FIGURES, f"{key}.{name}",
                       f"unknown key (one of {', '.join(CHANNEL_FIGURES)})")
                try:
                    out[name] = as_number(value, *FIGURE_BOUNDS)
                except Invalid as exc:
                    raise f.error(f"{key}.{name}", str(exc)) from None
            overrides[channel] = out


DEFAULTS: dict[str, ChannelSpec] = {
    "accel": ChannelSpec(bias_std=0.002, noise_std=0.003, resolution=0.001, lag_s=0.02),
    "rate": ChannelSpec(bias_std=0.05, noise_std=0.05, resolution=0.015, lag_s=0.02),
    "attitude": ChannelSpec(bias_std=0.10, noise_std=0.05, resolution=0.01, lag_s=0.02),
    "heading": ChannelSpec(bias_std=0.50, noise_std=0.10, resolution=0.01, lag_s=0.02),
    "qbar": ChannelSpec(bias_std=0.30, noise_std=0.20, resolution=0.01, lag_s=0.05),
    "airspeed": ChannelSpec(bias_std=0.50, noise_std=0.50, resolution=0.0625, lag_s=0.05),
    "mach": ChannelSpec(bias_std=0.001, noise_std=0.001, resolution=6.25e-5, lag_s=0.05),
    "altitude": ChannelSpec(bias_std=10.0, noise_std=2.0, resolution=1.0, lag_s=0.05),
    "vane": ChannelSpec(bias_std=0.10, noise_std=0.10, resolution=0.044, lag_s=0.05),
    "surface": ChannelSpec(bias_std=0.05, noise_std=0.05, resolution=0.02, lag_s=0.01),
    "weight": ChannelSpec(bias_std=0.01, noise_std=0.0, resolution=0.0, lag_s=0.0),
    "static": ChannelSpec(bias_std=0.20, noise_std=0.15, resolution=0.0, lag_s=0.05),
    "pitot": ChannelSpec(bias_std=0.20, noise_std=0.15, resolution=0.0, lag_s=0.05),
    "tat": ChannelSpec(bias_std=0.50, noise_std=0.10, resolution=0.0, lag_s=1.0),
}
assert set(DEFAULTS) == set(SENSOR_CHANNELS)

#: Measured column -> sensor channel. The true value is logged as the ``_true`` infix form.
CHANNEL_OF: dict[str, str] = {
    "az_g": "accel", "ax_g": "accel", "ay_g": "accel",
    "q_dps": "rate", "p_dps": "rate", "r_dps": "rate",
    "theta_deg": "attitude", "phi_deg": "attitude", "psi_deg": "heading",
    "qbar_psf": "qbar", "tas_kt": "airspeed", "cas_kt": "airspeed", "mach_mach": "mach",
    "altitude_ft": "altitude", "alpha_vane_deg": "vane",
    "elevator_deg": "surface", "stabilizer_deg": "surface", "aileron_deg": "surface",
    "rudder_deg": "surface", "flap_deg": "surface", "slat_deg": "surface",
}

#: The FMS gross weight (channel ``weight``, relative errors) and the true weight it measures.
FMS_WEIGHT_COLUMN = "gross_weight_fms_lbs"
TRUE_WEIGHT_COLUMN = "gross_weight_lbs"

NOISE_FREE = ChannelSpec(bias_std=0.0, noise_std=0.0, resolution=0.0, lag_s=0.0)


def true_name(column: str) -> str:
    """``az_g`` -> ``az_true_g``: the column holding the error-free value."""
    if column == FMS_WEIGHT_COLUMN:
        return TRUE_WEIGHT_COLUMN
    stem, unit = column.rsplit("_", 1)
    if unit == "mach":
        return f"{stem}_true_mach"
    return f"{stem}_true_{unit}"


def resolve(spec: SensorSpec, source: str = "scenario") -> dict[str, ChannelSpec]:
    """The figures of every channel: the defaults (or zeros), then the scenario's overrides."""
    base = dict(DEFAULTS) if spec.mode == "default" else dict.fromkeys(DEFAULTS, NOISE_FREE)
    for channel, values in spec.overrides.items():
        if channel not in base:
            raise ConfigError(f"{source}: key 'sensors.{channel}': unknown sensor channel")
        base[channel] = replace(base[channel], **values)
    return base


def settings_record(channels: Mapping[str, ChannelSpec]) -> dict[str, dict[str, float]]:
    """JSON-ready copy of the figures (stored in every flight's metadata)."""
    return {k: asdict(v) for k, v in channels.items()}


def first_order_lag(
    x: np.ndarray, tau_s: float, rate_hz: float, *, sample_delay: bool = False
) -> np.ndarray:
    """Discrete first-order lag (exact for piecewise-constant input), at rest at ``x[0]``.

    ``y[k] = a y[k-1] + (1-a) x[k]``; with ``sample_delay`` the zero-order-hold form
    ``y[k] = a y[k-1] + (1-a) x[k-1]`` (one more sample of transport delay).
    """
    if tau_s <= 0.0:
        return np.array(x, dtype=float, copy=True)
    a = math.exp(-1.0 / (rate_hz * tau_s))
    if sample_delay:
        b_coef, a_coef = [0.0, 1.0 - a], [1.0, -a]
        zi = signal.lfiltic(b_coef, a_coef, y=[x[0]], x=[x[0]])
        y, _ = signal.lfilter(b_coef, a_coef, x, zi=zi)
        return y
    y, _ = signal.lfilter([1.0 - a], [1.0, -a], x, zi=[a * x[0]])
    return y


def quantise(x: np.ndarray, resolution: float) -> np.ndarray:
    if resolution <= 0.0:
        return x
    return np.round(x / resolution) * resolution


def column_rng(seed: int, column: str) -> np.random.Generator:
    """The generator of one column's errors, keyed by (seed, column name)."""
    return np.random.default_rng([seed, zlib.crc32(column.encode("utf-8"))])


def measure(x: np.ndarray, channel: ChannelSpec, rng: np.random.Generator,
            rate_hz: float) -> np.ndarray:
    """One sensor: lag, per-flight bias, white noise, quantisation (module docstring)."""
    # Bias first, noise second, always both: the number of draws never depends on the figures.
    bias = rng.standard_normal() * channel.bias_std
    noise = rng.standard_normal(len(x)) * channel.noise_std
    return quantise(first_order_lag(x, channel.lag_s, rate_hz) + bias + noise, channel.resolution)


def measure_weight(weight_lbs: np.ndarray, channel: ChannelSpec, seed: int,
                   rate_hz: float) -> np.ndarray:
    """FMS gross weight: ``W (1 + eps + noise)``, eps drawn once per flight (module docstring).

    The channel's ``bias_std`` and ``noise_std`` are fractions of the weight; the lag and the
    quantisation (lbs) act as in :func:`measure`.
    """
    w = np.asarray(weight_lbs, dtype=float)
    rel = measure(np.zeros(len(w)), replace(channel, resolution=0.0, lag_s=0.0),
                  column_rng(seed, FMS_WEIGHT_COLUMN), rate_hz)
    return quantise(first_order_lag(w, channel.lag_s, rate_hz) * (1.0 + rel),
                    channel.resolution)


def measure_all(true: Mapping[str, np.ndarray], channels: Mapping[str, ChannelSpec],
                seed: int, rate_hz: float) -> dict[str, np.ndarray]:
    """Measured columns for every true signal in ``true`` that has a sensor.

    ``true`` is keyed by the measured column name (e.g. ``az_g``) and holds the true values.
    """
    out: dict[str, np.ndarray] = {}
    for col, x in true.items():
        ch = CHANNEL_OF.get(col)
        if ch is None:
            raise KeyError(f"no sensor channel for column {col!r}")
        out[col] = measure(np.asarray(x, dtype=float), channels[ch], column_rng(seed, col),
                           rate_hz)
    return out
