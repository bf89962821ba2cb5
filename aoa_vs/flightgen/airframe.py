"""Per-aircraft descriptions: which JSBSim properties are which controls, and what a regime means.

An aircraft description is a TOML file ``<name>.toml`` in an aircraft folder: the shipped
``aircraft/`` (see ``aircraft/README.md``) or a user's own (:func:`aoa_vs.resources.aircraft_dirs`).
It maps the project's vocabulary (elevator, stabilizer, flap, slat, ...) onto one JSBSim model's
properties and defines the ``landing``, ``takeoff`` and ``clean`` regimes for that aircraft, so a
scenario that only changes the aircraft name flies the same regime on another aircraft.

:func:`load_airframe` returns a frozen :class:`Airframe`; every problem in the file raises
:class:`~aoa_vs.errors.ConfigError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..dataset import REGIMES
from ..errors import ConfigError
from ..resources import aircraft_dirs

SOURCES = ("project", "jsbsim")


@dataclass(frozen=True)
class Range:
    """A closed interval ``[lo, hi]`` in the unit its owner's name declares."""

    lo: float
    hi: float

    def contains(self, value: float) -> bool:
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class Point:
    """A location in the JSBSim structural frame (x aft, y right, z up), inches."""

    x_in: float
    y_in: float
    z_in: float


@dataclass(frozen=True)
class Properties:
    """JSBSim property names of the controls and surface positions.

    Throttle names get ``[i]`` appended per engine. Empty strings mean "not present".
    """

    elevator_cmd: str
    aileron_cmd: str
    rudder_cmd: str
    throttle_cmd: str
    pitch_trim_cmd: str
    flap_cmd: str
    gear_cmd: str
    elevator_pos_deg: str
    aileron_pos_deg: str
    rudder_pos_deg: str
    flap_pos: str
    gear_pos_norm: str
    slat_cmd: str = ""
    slat_pos_deg: str = ""
    stabilizer_pos_deg: str = ""


@dataclass(frozen=True)
class Scaling:
    """Command scaling: surface degrees <-> the normalised command the model expects."""

    flap_cmd_per_deg: float
    flap_pos_per_deg: float = 1.0
    slat_cmd_per_deg: float = 0.0
    #: Aircraft without a stabilizer log the pitch trim as ``stabilizer_deg``: degrees of
    #: equivalent surface deflection per unit of ``pitch_trim_cmd``.
    pitch_trim_deg_per_norm: float = 0.0


@dataclass(frozen=True)
class Mass:
    """How gross weight and CG are set: fuel in the listed tanks, payload in one point mass."""

    payload_pointmass: int
    payload_x_range_in: Range
    fuel_lbs: float
    fuel_tanks: tuple[int, ...]


@dataclass(frozen=True)
class Derive:
    """Changes made to a stock model in a private temporary copy before loading it."""

    strip_io: bool = False
    #: Add a payload point mass at this location (for models without one).
    payload_pointmass_at: Point | None = None


@dataclass(frozen=True)
class Limits:
    """Envelope limits used to reject a flight (trim result or flown state)."""

    max_alpha_deg: float
    max_kcas: float
    max_bank_deg: float
    min_alpha_deg: float = -10.0


@dataclass(frozen=True)
class CruiseBand:
    """A cruise band of a level-flight regime: altitude and Mach ranges, and the highest lift
    coefficient a draw may need (the buffet margin crews keep; it caps altitude and slow Mach
    at high weight)."""

    altitude_ft: Range
    mach: Range
    max_cl: float


@dataclass(frozen=True)
class Regime:
    """One configuration of the aircraft and the envelope it is flown in.

    ``cl_max`` (trimmed 1-g maximum lift coefficient, ``aircraft/characterise.py`` measures
    it) gives the stall speed the crew speed programme scales from; ``cruise`` an optional
    cruise band (Mach-scheduled draws at altitude).
    """

    name: str
    flap_deg: float
    slat_deg: float
    gear_down: bool
    gamma_deg: float
    kcas: Range
    gross_weight_lbs: Range
    cg_pct_mac: Range
    altitude_ft: Range
    limits: Limits
    cl_max: float | None = None
    cruise: CruiseBand | None = None
    #: The aircraft's reference wing area (top-level ``wing_area_ft2``), copied here so that a
    #: regime alone defines its speed programme.
    wing_area_ft2: float | None = None


@dataclass(frozen=True)
class Airframe:
    """A validated aircraft description (see the module docstring)."""

    name: str
    model: str
    source: str
    path: Path
    description: str
    n_engines: int
    has_slats: bool
    has_stabilizer: bool
    mac_in: float
    lemac_in: float
    vane: Point
    properties: Properties
    scaling: Scaling
    mass: Mass
    presets: tuple[tuple[str, float], ...]
    derive: Derive
    regimes: tuple[Regime, ...]
    #: Reference wing area (the model's ``metrics/Sw-sqft``), for stall speeds and lift
    #: coefficients of the speed programmes.
    wing_area_ft2: float | None = None

    def regime(self, name: str) -> Regime:
        """Return the named regime; unknown names raise :class:`ConfigError`."""
        for reg in self.regimes:
            if reg.name == name:
                return reg
        raise ConfigError(
            f"{self.path}: unknown regime {name!r} (known: {', '.join(REGIMES)})"
        )

    def cg_pct_mac(self, cg_x_in: float) -> float:
        """CG station (structural x, in) -> percent of the mean aerodynamic chord."""
        return 100.0 * (cg_x_in - self.lemac_in) / self.mac_in

    def cg_x_in(self, cg_pct_mac: float) -> float:
        """Percent MAC -> CG station (structural x, in)."""
        return self.lemac_in + cg_pct_mac / 100.0 * self.mac_in

    @property
    def stabilizer_property(self) -> tuple[str, float]:
        """(property, degrees per unit) whose product is logged as ``stabilizer_deg``."""
        if self.has_stabilizer:
            return self.properties.stabilizer_pos_deg, 1.0
        return self.properties.pitch_trim_cmd, self.scaling.pitch_trim_deg_per_norm


def known_airframes(directories: Sequence[Path] | None = None) -> list[str]:
    """Names of the aircraft descriptions in ``directories`` (default: the search path)."""
    dirs = aircraft_dirs() if directories is None else directories
    return sorted({p.stem for d in dirs for p in Path(d).glob("*.toml")})


def find_airframe(name: str, directories: Sequence[Path] | None = None) -> Path:
    """The description file of aircraft ``name``: the first folder of the search path has it."""
    dirs = aircraft_dirs() if directories is None else directories
    for d in dirs:
        path = Path(d) / f"{name}.toml"
        if path.is_file():
            return path
    raise ConfigError(f"unknown aircraft {name!r} (known: {', '.join(known_airframes(dirs))})")


def load_airframe(name: str | Path, directories: Sequence[Path] | None = None) -> Airframe:
    """Load and validate an aircraft description by name (searched in ``directories``, default
    :func:`aoa_vs.resources.aircraft_dirs`) or by path to its ``.toml`` file.

    A ``project`` aircraft's JSBSim model is the folder ``<model>/`` next to its description.
    """
    path = Path(name)
    if path.suffix != ".toml":
        path = find_airframe(str(name), directories)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: aircraft description not found") from exc
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from exc
    return _parse(raw, path)


# --- parsing -------------------------------------------------------------------------------

_TOP_KEYS = {
    "name", "model", "source", "description", "n_engines", "has_slats", "has_stabilizer",
    "mac_in", "lemac_in", "vane", "properties", "scaling", "mass", "presets", "derive",
    "regimes", "wing_area_ft2",
}


class _Reader:
    """Typed access to one TOML table that names ``file: key`` in every error."""

    def __init__(self, table: Mapping[str, Any], path: Path, prefix: str = "") -> None:
        self.table, self.path, self.prefix = table, path, prefix

    def where(self, key: str) -> str:
        return f"{self.path}: {self.prefix}{key}"

    def check_keys(self, allowed: set[str]) -> None:
        extra = sorted(set(self.table) - allowed)
        if extra:
            raise ConfigError(f"{self.where(extra[0])}: unknown key (allowed: "
                              f"{', '.join(sorted(allowed))})")

    def _get(self, key: str, default: Any) -> Any:
        if key in self.table:
            return self.table[key]
        if default is _REQUIRED:
            raise ConfigError(f"{self.where(key)}: missing")
        return default

    def text(self, key: str, default: Any = None) -> str:
        val = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(val, str):
            raise ConfigError(f"{self.where(key)}: expected a string, got {val!r}")
        return val

    def flag(self, key: str, default: Any = None) -> bool:
        val = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(val, bool):
            raise ConfigError(f"{self.where(key)}: expected true/false, got {val!r}")
        return val

    def number(self, key: str, default: Any = None, positive: bool = False) -> float:
        val = self._get(key, _REQUIRED if default is None else default)
        if isinstance(val, bool) or not isinstance(val, int | float) or not math.isfinite(val):
            raise ConfigError(f"{self.where(key)}: expected a finite number, got {val!r}")
        if positive and val <= 0:
            raise ConfigError(f"{self.where(key)}: must be > 0, got {val!r}")
        return float(val)

    def index(self, key: str, default: Any = None) -> int:
        val = self._get(key, _REQUIRED if default is None else default)
        if isinstance(val, bool) or not isinstance(val, int) or val < 0:
            raise ConfigError(f"{self.where(key)}: expected a non-negative integer, got {val!r}")
        return val

    def interval(self, key: str) -> Range:
        val = self._get(key, _REQUIRED)
        ok = (isinstance(val, list) and len(val) == 2
              and all(isinstance(v, int | float) and not isinstance(v, bool) for v in val))
        if not ok or not val[0] <= val[1]:
            raise ConfigError(f"{self.where(key)}: expected [lo, hi] with lo <= hi, got {val!r}")
        return Range(float(val[0]), float(val[1]))

    def sub(self, key: str, required: bool = True) -> _Reader:
        val = self._get(key, _REQUIRED if required else {})
        if not isinstance(val, dict):
            raise ConfigError(f"{self.where(key)}: expected a table")
        return _Reader(val, self.path, f"{self.prefix}{key}.")

    def point(self, key: str) -> Point:
        sub = self.sub(key)
        sub.check_keys({"x_in", "y_in", "z_in"})
        return Point(sub.number("x_in"), sub.number("y_in"), sub.number("z_in"))


_REQUIRED = object()


def _parse(raw: Mapping[str, Any], path: Path) -> Airframe:
    top = _Reader(raw, path)
    top.check_keys(_TOP_KEYS)
    source = top.text("source")
    if source not in SOURCES:
        raise ConfigError(f"{top.where('source')}: must be one of {SOURCES}, got {source!r}")
    has_slats, has_stab = top.flag("has_slats"), top.flag("has_stabilizer")

    props = _parse_properties(top.sub("properties"), has_slats, has_stab)
    scaling = _parse_scaling(top.sub("scaling"), has_slats, has_stab)
    mass = _parse_mass(top.sub("mass"))
    derive = _parse_derive(top.sub("derive", required=False))

    presets_r = top.sub("presets", required=False)
    presets = tuple((k, presets_r.number(k)) for k in presets_r.table)

    regimes_r = top.sub("regimes")
    regimes_r.check_keys(set(REGIMES))
    area = top.number("wing_area_ft2", positive=True) if "wing_area_ft2" in raw else None
    regimes = tuple(dataclasses.replace(_parse_regime(regimes_r.sub(name), name, has_slats),
                                        wing_area_ft2=area) for name in REGIMES)

    n_engines = top.index("n_engines")
    if n_engines < 1:
        raise ConfigError(f"{top.where('n_engines')}: must be >= 1, got {n_engines}")
    return Airframe(
        name=top.text("name"), model=top.text("model"), source=source, path=path,
        description=top.text("description", ""), n_engines=n_engines,
        has_slats=has_slats, has_stabilizer=has_stab,
        mac_in=top.number("mac_in", positive=True), lemac_in=top.number("lemac_in"),
        vane=top.point("vane"), properties=props, scaling=scaling, mass=mass,
        presets=presets, derive=derive, regimes=regimes,
        wing_area_ft2=area,
    )


def _parse_properties(r: _Reader, has_slats: bool, has_stab: bool) -> Properties:
    required = ["elevator_cmd", "aileron_cmd", "rudder_cmd", "throttle_cmd", "pitch_trim_cmd",
                "flap_cmd", "gear_cmd", "elevator_pos_deg", "aileron_pos_deg",
                "rudder_pos_deg", "flap_pos", "gear_pos_norm"]
    optional = ["slat_cmd", "slat_pos_deg", "stabilizer_pos_deg"]
    r.check_keys(set(required) | set(optional))
    if has_slats:
        required += ["slat_cmd", "slat_pos_deg"]
    if has_stab:
        required.append("stabilizer_pos_deg")
    vals = {k: r.text(k) for k in required}
    vals.update({k: r.text(k, "") for k in optional if k not in vals})
    for k, v in vals.items():
        if k in required and not v:
            raise ConfigError(f"{r.where(k)}: empty property name")
    return Properties(**vals)


def _parse_scaling(r: _Reader, has_slats: bool, has_stab: bool) -> Scaling:
    r.check_keys({"flap_cmd_per_deg", "flap_pos_per_deg", "slat_cmd_per_deg",
                  "pitch_trim_deg_per_norm"})
    return Scaling(
        flap_cmd_per_deg=r.number("flap_cmd_per_deg", positive=True),
        flap_pos_per_deg=r.number("flap_pos_per_deg", 1.0, positive=True),
        slat_cmd_per_deg=(r.number("slat_cmd_per_deg", positive=True) if has_slats
                          else r.number("slat_cmd_per_deg", 0.0)),
        pitch_trim_deg_per_norm=(r.number("pitch_trim_deg_per_norm", 0.0) if has_stab
                                 else r.number("pitch_trim_deg_per_norm", positive=True)),
    )


def _parse_mass(r: _Reader) -> Mass:
    r.check_keys({"payload_pointmass", "payload_x_range_in", "fuel_lbs", "fuel_tanks"})
    tanks = r._get("fuel_tanks", _REQUIRED)
    if (not isinstance(tanks, list) or not tanks
            or not all(isinstance(t, int) and not isinstance(t, bool) and t >= 0
                       for t in tanks)):
        raise ConfigError(f"{r.where('fuel_tanks')}: expected a list of tank indices")
    return Mass(payload_pointmass=r.index("payload_pointmass"),
                payload_x_range_in=r.interval("payload_x_range_in"),
                fuel_lbs=r.number("fuel_lbs", positive=True), fuel_tanks=tuple(tanks))


def _parse_derive(r: _Reader) -> Derive:
    r.check_keys({"strip_io", "payload_pointmass_at"})
    at = r.point("payload_pointmass_at") if "payload_pointmass_at" in r.table else None
    return Derive(strip_io=r.flag("strip_io", False), payload_pointmass_at=at)


def _parse_regime(r: _Reader, name: str, has_slats: bool) -> Regime:
    r.check_keys({"flap_deg", "slat_deg", "gear_down", "gamma_deg", "kcas", "gross_weight_lbs",
                  "cg_pct_mac", "altitude_ft", "limits", "cl_max", "cruise"})
    slat = r.number("slat_deg", 0.0)
    if slat and not has_slats:
        raise ConfigError(f"{r.where('slat_deg')}: aircraft has no slats (has_slats = false)")
    lim = r.sub("limits")
    lim.check_keys({"max_alpha_deg", "min_alpha_deg", "max_kcas", "max_bank_deg"})
    limits = Limits(max_alpha_deg=lim.number("max_alpha_deg"),
                    min_alpha_deg=lim.number("min_alpha_deg", -10.0),
                    max_kcas=lim.number("max_kcas", positive=True),
                    max_bank_deg=lim.number("max_bank_deg", positive=True))
    reg = Regime(name=name, flap_deg=r.number("flap_deg"), slat_deg=slat,
                 gear_down=r.flag("gear_down"), gamma_deg=r.number("gamma_deg"),
                 kcas=r.interval("kcas"), gross_weight_lbs=r.interval("gross_weight_lbs"),
                 cg_pct_mac=r.interval("cg_pct_mac"), altitude_ft=r.interval("altitude_ft"),
                 limits=limits,
                 cl_max=r.number("cl_max", positive=True) if "cl_max" in r.table else None,
                 cruise=_parse_cruise(r.sub("cruise")) if "cruise" in r.table else None)
    if reg.kcas.hi > limits.max_kcas:
        raise ConfigError(f"{r.where('kcas')}: upper speed {reg.kcas.hi} exceeds "
                          f"limits.max_kcas {limits.max_kcas}")
    if reg.kcas.lo <= 0 or reg.gross_weight_lbs.lo <= 0:
        raise ConfigError(f"{r.where('kcas')}: speeds and weights must be > 0")
    return reg


def _parse_cruise(r: _Reader) -> CruiseBand:
    r.check_keys({"altitude_ft", "mach", "max_cl"})
    band = CruiseBand(altitude_ft=r.interval("altitude_ft"), mach=r.interval("mach"),
                      max_cl=r.number("max_cl", positive=True))
    if not 0.0 < band.mach.lo <= band.mach.hi < 1.0:
        raise ConfigError(f"{r.where('mach')}: expected 0 < lo <= hi < 1, got "
                          f"[{band.mach.lo:g}, {band.mach.hi:g}]")
    if band.altitude_ft.lo < 0.0:
        raise ConfigError(f"{r.where('altitude_ft')}: must be >= 0")
    return band
