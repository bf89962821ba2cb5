"""A small, explicit table of physical units and the conversions between them.

Each unit is a linear map to an SI base value, ``si = scale * value + offset`` (the offset is
only non-zero for temperatures). Two units convert only within one dimension, so reading an
acceleration in ``kt`` is an error, not a number. Spellings found in flight-test files
(``M/S**2``, ``DEG/S``, ``Kg/m3``, ``°K``, ``PROZENT``, ``--``) are accepted as aliases,
case-insensitively.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

#: Standard gravity (m/s^2), the definition of 1 g.
G0_MPS2 = 9.80665
FT_M = 0.3048
KT_MPS = 1852.0 / 3600.0
LBF_N = 4.4482216152605
SLUG_KG = LBF_N / FT_M  # 1 lbf accelerates 1 slug at 1 ft/s^2


@dataclass(frozen=True)
class Unit:
    """One unit: its dimension and the linear map ``si = scale * value + offset``."""

    name: str
    dimension: str
    scale: float
    offset: float = 0.0


_UNITS: tuple[Unit, ...] = (
    # time
    Unit("s", "time", 1.0),
    Unit("ms", "time", 1e-3),
    Unit("min", "time", 60.0),
    Unit("h", "time", 3600.0),
    # length
    Unit("m", "length", 1.0),
    Unit("km", "length", 1e3),
    Unit("ft", "length", FT_M),
    Unit("in", "length", 0.0254),
    Unit("nmi", "length", 1852.0),
    # speed
    Unit("m/s", "speed", 1.0),
    Unit("km/h", "speed", 1.0 / 3.6),
    Unit("kt", "speed", KT_MPS),
    Unit("ft/s", "speed", FT_M),
    Unit("ft/min", "speed", FT_M / 60.0),
    # acceleration (specific force)
    Unit("m/s^2", "acceleration", 1.0),
    Unit("g", "acceleration", G0_MPS2),
    Unit("ft/s^2", "acceleration", FT_M),
    # pressure
    Unit("Pa", "pressure", 1.0),
    Unit("hPa", "pressure", 100.0),
    Unit("kPa", "pressure", 1000.0),
    Unit("mbar", "pressure", 100.0),
    Unit("bar", "pressure", 1e5),
    Unit("lbf/ft^2", "pressure", LBF_N / FT_M**2),
    Unit("lbf/in^2", "pressure", LBF_N / 0.0254**2),
    Unit("inHg", "pressure", 3386.389),
    # angle and angular rates
    Unit("rad", "angle", 1.0),
    Unit("deg", "angle", math.pi / 180.0),
    Unit("rad/s", "angular rate", 1.0),
    Unit("deg/s", "angular rate", math.pi / 180.0),
    Unit("rad/s^2", "angular acceleration", 1.0),
    Unit("deg/s^2", "angular acceleration", math.pi / 180.0),
    # temperature
    Unit("K", "temperature", 1.0),
    Unit("degC", "temperature", 1.0, 273.15),
    Unit("degF", "temperature", 5.0 / 9.0, 273.15 - 32.0 * 5.0 / 9.0),
    # force, mass, density
    Unit("N", "force", 1.0),
    Unit("kN", "force", 1e3),
    Unit("lbf", "force", LBF_N),
    Unit("kg", "mass", 1.0),
    Unit("lb", "mass", 0.45359237),
    Unit("slug", "mass", SLUG_KG),
    Unit("kg/m^3", "density", 1.0),
    Unit("slug/ft^3", "density", SLUG_KG / FT_M**3),
    Unit("slug*ft^2", "moment of inertia", SLUG_KG * FT_M**2),
    Unit("kg*m^2", "moment of inertia", 1.0),
    # dimensionless
    Unit("1", "dimensionless", 1.0),
    Unit("%", "dimensionless", 0.01),
)

UNITS: dict[str, Unit] = {u.name: u for u in _UNITS}

#: Other spellings (compared after lower-casing and removing spaces).
_ALIASES: dict[str, str] = {
    "sec": "s", "second": "s", "seconds": "s",
    "meter": "m", "metre": "m", "feet": "ft", "foot": "ft",
    "mps": "m/s", "kts": "kt", "knot": "kt", "knots": "kt", "kn": "kt", "kmh": "km/h",
    "fps": "ft/s", "fpm": "ft/min",
    "m/s**2": "m/s^2", "m/s2": "m/s^2", "m/sec^2": "m/s^2", "mps2": "m/s^2",
    "ft/s**2": "ft/s^2", "ft/s2": "ft/s^2", "fps2": "ft/s^2",
    "pa": "Pa", "hpa": "hPa", "kpa": "kPa", "mb": "mbar",
    "psf": "lbf/ft^2", "lbf/ft2": "lbf/ft^2", "lb/ft^2": "lbf/ft^2", "lb/ft2": "lbf/ft^2",
    "psi": "lbf/in^2", "inhg": "inHg",
    "radian": "rad", "radians": "rad", "degree": "deg", "degrees": "deg", "°": "deg",
    "dps": "deg/s", "deg/sec": "deg/s", "rad/sec": "rad/s",
    "deg/s2": "deg/s^2", "deg/s**2": "deg/s^2", "rad/s2": "rad/s^2", "rad/s**2": "rad/s^2",
    "kelvin": "K", "°k": "K", "degk": "K",
    "°c": "degC", "celsius": "degC", "degc": "degC", "°f": "degF", "degf": "degF",
    "lbs": "lbf",
    "kg/m3": "kg/m^3", "kg/m**3": "kg/m^3", "slug/ft3": "slug/ft^3",
    "-": "1", "--": "1", "": "1", "none": "1", "mach": "1", "norm": "1", "bool": "1",
    "percent": "%", "prozent": "%", "pct": "%",
}
_LOOKUP: dict[str, str] = {name.lower().replace(" ", ""): name for name in UNITS}
_LOOKUP.update({k: v for k, v in _ALIASES.items() if v in UNITS})


def get_unit(name: str) -> Unit:
    """Look a unit up by its name or an alias; :class:`ConfigError` for an unknown unit."""
    key = str(name).strip().lower().replace(" ", "")
    canonical = _LOOKUP.get(key)
    if canonical is None:
        raise ConfigError(f"unknown unit {name!r} (known: {', '.join(UNITS)})")
    return UNITS[canonical]


def conversion(from_unit: str, to_unit: str) -> tuple[float, float]:
    """Return ``(factor, offset)`` with ``to = factor * from + offset``.

    Raises :class:`ConfigError` if the units are unknown or of different dimensions.
    """
    a, b = get_unit(from_unit), get_unit(to_unit)
    if a.dimension != b.dimension:
        raise ConfigError(
            f"cannot convert {a.name} ({a.dimension}) to {b.name} ({b.dimension})"
        )
    factor = a.scale / b.scale
    offset = (a.offset - b.offset) / b.scale
    return factor, offset


def convert(values: np.ndarray | float, from_unit: str, to_unit: str) -> np.ndarray:
    """Convert ``values`` from ``from_unit`` to ``to_unit`` (see :func:`conversion`)."""
    factor, offset = conversion(from_unit, to_unit)
    out = np.asarray(values, dtype=float) * factor
    return out + offset if offset else out


def dimension_of(unit: str) -> str:
    """The dimension (``"speed"``, ``"pressure"``, ...) of a unit name or alias."""
    return get_unit(unit).dimension
