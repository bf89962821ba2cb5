"""Per-aircraft descriptions: which JSBSim properties are which controls, and what a regime means.

An aircraft description is a TOML file ``<name>.toml`` in an aircraft folder: the shipped
``aircraft/`` (see ``aircraft/README.md``) or a user's own (:func:`aoa_vs.resources.aircraft_dirs`).
It maps the project's vocabulary (elevator, stabilizer, flap, slat, ...) onto one JSBSim model's
properties and defines the ``landing``, ``takeoff`` and ``clean`` regimes for that aircraft, so a
scenario that only changes the aircraft name flies the same regime on another aircraft.

:func:`load_airframe` returns a frozen :class:`Airframe`. The dataclasses check their own values
on construction (:mod:`aoa_vs.fields`), so a description built in Python fails where it is made;
read from a file (:mod:`aoa_vs.tomlfile`) every problem raises
:class:`~aoa_vs.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import bisect
import dataclasses
import hashlib
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ..dataset import REGIMES
from ..errors import ConfigError
from ..fields import Fields
from ..resources import aircraft_dirs
from ..tomlfile import Table, read_toml

SOURCES = ("project", "jsbsim")


@dataclass(frozen=True)
class Range:
    """A closed interval ``[lo, hi]`` in the unit its owner's name declares."""

    lo: float
    hi: float

    def __post_init__(self) -> None:
        f = Fields(self)
        lo, hi = f.number("lo"), f.number("hi")
        f.that(lo <= hi, "hi", f"{hi:g} is below lo {lo:g}")

    def contains(self, value: float) -> bool:
        return self.lo <= value <= self.hi


@dataclass(frozen=True)
class Point:
    """A location in the JSBSim structural frame (x aft, y right, z up), inches."""

    x_in: float
    y_in: float
    z_in: float

    def __post_init__(self) -> None:
        f = Fields(self)
        for name in POINT_AXES:
            f.number(name)


POINT_AXES = ("x_in", "y_in", "z_in")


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

    def __post_init__(self) -> None:
        f = Fields(self)
        for field in dataclasses.fields(self):
            # The slat and stabilizer names are needed only if the aircraft has them (Airframe).
            f.string(field.name, nonempty=field.default is dataclasses.MISSING)


@dataclass(frozen=True)
class Scaling:
    """Command scaling: surface degrees <-> the normalised command the model expects."""

    flap_cmd_per_deg: float
    flap_pos_per_deg: float = 1.0
    slat_cmd_per_deg: float = 0.0
    #: Aircraft without a stabilizer log the pitch trim as ``stabilizer_deg``: degrees of
    #: equivalent surface deflection per unit of ``pitch_trim_cmd``.
    pitch_trim_deg_per_norm: float = 0.0

    def __post_init__(self) -> None:
        f = Fields(self)
        f.number("flap_cmd_per_deg", 0.0, lo_open=True)
        f.number("flap_pos_per_deg", 0.0, lo_open=True)
        # > 0 where the aircraft has slats / has no stabilizer (checked by Airframe)
        f.number("slat_cmd_per_deg")
        f.number("pitch_trim_deg_per_norm")


@dataclass(frozen=True)
class Mass:
    """How gross weight and CG are set: fuel in the listed tanks, payload in one point mass."""

    payload_pointmass: int
    payload_x_range_in: Range
    fuel_lbs: float
    fuel_tanks: tuple[int, ...]

    def __post_init__(self) -> None:
        f = Fields(self)
        f.integer("payload_pointmass", 0)
        f.instance("payload_x_range_in", Range)
        f.number("fuel_lbs", 0.0, lo_open=True)
        f.integers("fuel_tanks", 0, nonempty=True)


@dataclass(frozen=True)
class Derive:
    """Changes made to a stock model in a private temporary copy before loading it."""

    strip_io: bool = False
    #: Add a payload point mass at this location (for models without one).
    payload_pointmass_at: Point | None = None

    def __post_init__(self) -> None:
        f = Fields(self)
        f.boolean("strip_io")
        f.instance("payload_pointmass_at", Point, optional=True)


@dataclass(frozen=True)
class Limits:
    """Envelope limits used to reject a flight (trim result or flown state).

    ``max_alpha_deg`` is the AoA limit at low Mach (the stall warning). Where the wing's stall
    AoA falls with Mach (compressibility), ``max_alpha_mach`` and ``max_alpha_at_mach_deg``
    schedule it as a stick shaker is scheduled: linear between the points, the end values
    held beyond them, never above ``max_alpha_deg`` (:meth:`max_alpha_at`). Without them the
    limit is ``max_alpha_deg`` at every Mach.
    """

    max_alpha_deg: float
    max_kcas: float
    max_bank_deg: float
    min_alpha_deg: float = -10.0
    max_alpha_mach: tuple[float, ...] = ()
    max_alpha_at_mach_deg: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        f = Fields(self)
        top, bottom = f.number("max_alpha_deg"), f.number("min_alpha_deg")
        f.that(bottom < top, "min_alpha_deg", f"{bottom:g} is not below max_alpha_deg {top:g}")
        f.number("max_kcas", 0.0, lo_open=True)
        f.number("max_bank_deg", 0.0, lo_open=True)
        mach = f.numbers("max_alpha_mach", lo=0.0, hi=1.0)
        alpha = f.numbers("max_alpha_at_mach_deg", lo=bottom, hi=top)
        f.that(len(alpha) == len(mach), "max_alpha_at_mach_deg",
               f"{len(alpha)} value(s) for {len(mach)} max_alpha_mach point(s)")
        f.that(all(a < b for a, b in itertools.pairwise(mach)), "max_alpha_mach",
               "must be strictly increasing")

    @property
    def scheduled(self) -> bool:
        """Does the AoA limit fall with Mach?"""
        return bool(self.max_alpha_mach)

    @property
    def lowest_max_alpha_deg(self) -> float:
        """The AoA limit at its lowest over all Mach numbers."""
        return min((self.max_alpha_deg, *self.max_alpha_at_mach_deg))

    def max_alpha_at(self, mach: float) -> float:
        """The AoA limit (deg) at ``mach``."""
        if not self.max_alpha_mach:
            return self.max_alpha_deg
        m, a = self.max_alpha_mach, self.max_alpha_at_mach_deg
        i = bisect.bisect_right(m, mach)
        if i == 0:
            at = a[0]
        elif i == len(m):
            at = a[-1]
        else:
            at = a[i - 1] + (a[i] - a[i - 1]) * (mach - m[i - 1]) / (m[i] - m[i - 1])
        return min(at, self.max_alpha_deg)


@dataclass(frozen=True)
class CruiseBand:
    """A cruise band of a level-flight regime: altitude and Mach ranges, and the highest lift
    coefficient a draw may need (the buffet margin crews keep; it caps altitude and slow Mach
    at high weight)."""

    altitude_ft: Range
    mach: Range
    max_cl: float

    def __post_init__(self) -> None:
        f = Fields(self)
        alt, mach = f.instance("altitude_ft", Range), f.instance("mach", Range)
        f.that(alt.lo >= 0.0, "altitude_ft", f"{alt.lo:g} is out of range (must be >= 0)")
        f.that(0.0 < mach.lo and mach.hi < 1.0, "mach",
               f"expected 0 < min <= max < 1, got [{mach.lo:g}, {mach.hi:g}]")
        f.number("max_cl", 0.0, lo_open=True)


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

    def __post_init__(self) -> None:
        f = Fields(self)
        f.string("name", REGIMES)
        for name in ("flap_deg", "slat_deg", "gamma_deg"):
            f.number(name)
        f.boolean("gear_down")
        for name in ("kcas", "gross_weight_lbs", "cg_pct_mac", "altitude_ft"):
            f.instance(name, Range)
        limits = f.instance("limits", Limits)
        f.that(self.kcas.hi <= limits.max_kcas, "kcas",
               f"upper speed {self.kcas.hi:g} exceeds limits.max_kcas {limits.max_kcas:g}")
        f.that(self.kcas.lo > 0, "kcas", f"speeds must be > 0, got {self.kcas.lo:g}")
        f.that(self.gross_weight_lbs.lo > 0, "gross_weight_lbs",
               f"weights must be > 0, got {self.gross_weight_lbs.lo:g}")
        f.number("cl_max", 0.0, lo_open=True, optional=True)
        f.instance("cruise", CruiseBand, optional=True)
        f.number("wing_area_ft2", 0.0, lo_open=True, optional=True)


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
    #: :func:`airframe_sha256` of the files it was loaded from ('' for one built in Python):
    #: flights record it, so a kept flight of another version of the aircraft is told apart.
    sha256: str = ""

    def __post_init__(self) -> None:
        f = Fields(self)
        f.string("name", nonempty=True)
        f.string("sha256")
        f.string("model", nonempty=True)
        f.string("source", SOURCES)
        f.instance("path", Path)
        f.string("description")
        f.integer("n_engines", 1)
        slats, stab = f.boolean("has_slats"), f.boolean("has_stabilizer")
        f.number("mac_in", 0.0, lo_open=True)
        f.number("lemac_in")
        f.instance("vane", Point)
        props, scaling = f.instance("properties", Properties), f.instance("scaling", Scaling)
        f.instance("mass", Mass)
        f.instance("derive", Derive)
        presets = tuple((str(k), float(v)) for k, v in self.presets)
        object.__setattr__(self, "presets", presets)
        for name, flag, has in (("slat_cmd", "has_slats", slats),
                                ("slat_pos_deg", "has_slats", slats),
                                ("stabilizer_pos_deg", "has_stabilizer", stab)):
            f.that(not has or bool(getattr(props, name)), f"properties.{name}",
                   f"a property name is needed with {flag} = true")
        f.that(not slats or scaling.slat_cmd_per_deg > 0, "scaling.slat_cmd_per_deg",
               f"must be > 0 with has_slats = true, got {scaling.slat_cmd_per_deg:g}")
        f.that(stab or scaling.pitch_trim_deg_per_norm > 0, "scaling.pitch_trim_deg_per_norm",
               "must be > 0 without a stabilizer (has_stabilizer = false), got "
               f"{scaling.pitch_trim_deg_per_norm:g}")
        area = f.number("wing_area_ft2", 0.0, lo_open=True, optional=True)
        regimes = tuple(self.regimes)
        for r in regimes:
            f.that(isinstance(r, Regime), "regimes", f"expected Regime entries, got {r!r}")
        f.that(tuple(r.name for r in regimes) == REGIMES, "regimes",
               f"expected the regimes {', '.join(REGIMES)} in this order, got "
               f"{', '.join(r.name for r in regimes)}")
        object.__setattr__(self, "regimes", tuple(
            r if r.wing_area_ft2 == area else dataclasses.replace(r, wing_area_ft2=area)
            for r in regimes))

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
    af = read_airframe(read_toml(path, "aircraft description"), path)
    return dataclasses.replace(af, sha256=airframe_sha256(af))


def airframe_sha256(airframe: Airframe) -> str:
    """SHA-256 of the files that describe ``airframe``: its description file and, for a
    ``project`` aircraft, every XML file of its JSBSim model folder.

    Files are taken by their path under the description's folder and their bytes, so the
    hash is the same in any checkout and ignores modification times. A stock (``jsbsim``)
    model's files come from the installed JSBSim wheel, fixed by its version (which flights
    record as ``jsbsim_version``), and are not hashed.
    """
    base = airframe.path.parent
    files = [airframe.path]
    if airframe.source == "project":
        files += (base / airframe.model).rglob("*.xml")
    h = hashlib.sha256()
    for rel in sorted(p.relative_to(base).as_posix() for p in files):
        data = (base / rel).read_bytes()
        # name and length first: moving bytes from one file to the next changes the hash
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
    return h.hexdigest()


# --- parsing: TOML values into the dataclasses, which check them ----------------------------


def read_airframe(top: Table, path: Path) -> Airframe:
    """The aircraft description of a TOML :class:`~aoa_vs.tomlfile.Table` read from ``path``."""
    presets = top.table("presets")
    regimes = top.table("regimes", required=True)
    return top.make(
        Airframe,
        name=top.string("name"), model=top.string("model"), source=top.string("source"),
        path=path, description=top.string("description", ""),
        n_engines=top.integer("n_engines"), has_slats=top.boolean("has_slats"),
        has_stabilizer=top.boolean("has_stabilizer"), mac_in=top.number("mac_in"),
        lemac_in=top.number("lemac_in"), vane=Point(*top.point("vane", POINT_AXES)),
        properties=_properties(top.table("properties", required=True)),
        scaling=_scaling(top.table("scaling", required=True)),
        mass=_mass(top.table("mass", required=True)),
        presets=tuple((k, presets.number(k)) for k in presets.keys()),
        derive=_derive(top.table("derive")),
        regimes=_regimes(regimes, top.boolean("has_slats")),
        wing_area_ft2=top.number("wing_area_ft2", None),
    )


def _properties(t: Table) -> Properties:
    return t.make(Properties, **{
        f.name: t.string(f.name) if f.default is dataclasses.MISSING else t.string(f.name, "")
        for f in dataclasses.fields(Properties)})


def _scaling(t: Table) -> Scaling:
    return t.make(Scaling, flap_cmd_per_deg=t.number("flap_cmd_per_deg"),
                  flap_pos_per_deg=t.number("flap_pos_per_deg", 1.0),
                  slat_cmd_per_deg=t.number("slat_cmd_per_deg", 0.0),
                  pitch_trim_deg_per_norm=t.number("pitch_trim_deg_per_norm", 0.0))


def _mass(t: Table) -> Mass:
    return t.make(Mass, payload_pointmass=t.integer("payload_pointmass"),
                  payload_x_range_in=Range(*t.range("payload_x_range_in")),
                  fuel_lbs=t.number("fuel_lbs"), fuel_tanks=t.integers("fuel_tanks"))


def _derive(t: Table) -> Derive:
    at = t.point("payload_pointmass_at", POINT_AXES, None)
    return t.make(Derive, strip_io=t.boolean("strip_io", False),
                  payload_pointmass_at=None if at is None else Point(*at))


def _regimes(t: Table, has_slats: bool) -> tuple[Regime, ...]:
    out = tuple(_regime(t.table(name, required=True), name) for name in REGIMES)
    t.done()
    for r in out:
        # The description's own consistency; a scenario's [configuration] may still set slats
        # on a copy (effective_airframe), as it always could.
        if r.slat_deg and not has_slats:
            raise t.table(r.name).error("slat_deg", "aircraft has no slats (has_slats = false)")
    return out


def _regime(t: Table, name: str) -> Regime:
    lim = t.table("limits", required=True)
    limits = lim.make(Limits, max_alpha_deg=lim.number("max_alpha_deg"),
                      min_alpha_deg=lim.number("min_alpha_deg", -10.0),
                      max_kcas=lim.number("max_kcas"), max_bank_deg=lim.number("max_bank_deg"),
                      max_alpha_mach=tuple(lim.numbers("max_alpha_mach", ())),
                      max_alpha_at_mach_deg=tuple(lim.numbers("max_alpha_at_mach_deg", ())))
    cruise = None
    if t.has("cruise"):
        c = t.table("cruise")
        cruise = c.make(CruiseBand, altitude_ft=Range(*c.range("altitude_ft")),
                        mach=Range(*c.range("mach")), max_cl=c.number("max_cl"))
    return t.make(
        Regime, name=name, flap_deg=t.number("flap_deg"), slat_deg=t.number("slat_deg", 0.0),
        gear_down=t.boolean("gear_down"), gamma_deg=t.number("gamma_deg"),
        kcas=Range(*t.range("kcas")), gross_weight_lbs=Range(*t.range("gross_weight_lbs")),
        cg_pct_mac=Range(*t.range("cg_pct_mac")), altitude_ft=Range(*t.range("altitude_ft")),
        limits=limits, cl_max=t.number("cl_max", None), cruise=cruise)
