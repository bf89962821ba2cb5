"""Campaign scenarios: the TOML schema as frozen dataclasses, validated at load time.

A scenario file describes one campaign for one aircraft and one regime::

    name = "landing"                # optional, defaults to the file stem
    aircraft = "rj90"
    regime = "landing"              # landing | takeoff | clean (configuration from the aircraft)
    seed = 2024

    [configuration]                 # optional overrides of the regime's configuration
    flap_deg = 40.0
    gamma_deg = -3.0

    [simulation]
    rate_hz = 100                   # integration rate, a multiple of 50 Hz
    settle_s = 5.0                  # flown after trim, before logging starts
    max_attempts = 10               # draws per flight before the campaign gives up

    [splits.structure]
    flights = 10
    duration_s = 90.0

    [conditions]                    # [min, max] ranges; missing ones come from the aircraft
    speed = "crew"                  # crew (VREF/V2 of the weight) | uniform (kcas range)
    cruise_fraction = 0.5           # level regimes: share of flights in the cruise band
    gross_weight_lbs = [70000, 90000]
    isa_dev_degc = [-15, 15]
    wind_speed_kt = [0, 20]

    [turbulence]
    level = "light"                 # none | light | moderate | severe (MIL-F-8785C)
    model = "tustin"                # tustin (Dryden forms) | milspec (JSBSim turb-type 3)
    axes = "flight-path"            # flight-path | wind (JSBSim's own, along the mean wind)

    [pilot]
    manoeuvres = ["doublet", "3211", "multisine", "random"]
    stick_norm = [0.10, 0.30]

    [sensors]
    mode = "default"                # default | noise-free
    [sensors.vane]
    noise_std = 0.15                # in the channel's unit (deg for the vane)

    [chain]                         # the measurement chain (aoa_vs.flightgen.chain.spec)
    preset = "realistic"            # realistic | ideal; single keys override the preset

Every table rejects unknown keys, wrong types and out-of-range values with a
:class:`~aoa_vs.errors.ConfigError` naming the file and the key. Optional tables added by
later stages (e.g. ``[faults]``) plug in through :func:`register_section`; the generator's
own ones are registered by :mod:`aoa_vs.flightgen.sections` (imported with the package).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..dataset import REGIMES, SPLITS
from ..errors import ConfigError
from .chain import ChainSpec, check_overrides, parse_chain
from .sensors import SENSOR_CHANNELS, SENSOR_MODES, ChannelSpec, SensorSpec

TURBULENCE_LEVELS: dict[str, tuple[float, int]] = {
    # level: (windspeed at 20 ft AGL [ft/s], probability-of-exceedance severity index)
    "none": (0.0, 0),
    "light": (25.0, 3),
    "moderate": (50.0, 4),
    "severe": (75.0, 6),
}
MANOEUVRES = ("doublet", "3211", "multisine", "random")
#: JSBSim Dryden forms: ``atmosphere/turb-type`` 3 (Milspec) and 4 (Tustin).
TURBULENCE_MODELS = ("milspec", "tustin")
#: Gust axes: along the flight path, or JSBSim's own (along the mean wind).
TURBULENCE_AXES = ("flight-path", "wind")
CONFIGURATION_KEYS = ("flap_deg", "slat_deg", "gear_down", "gamma_deg")
#: Speed programmes of ``[conditions] speed`` (crew: Vref/V2 of the drawn weight).
SPEED_PROGRAMMES = ("crew", "uniform")
#: Regimes whose crew speed follows the weight (so a ``kcas`` range has no meaning there).
WEIGHT_SCHEDULED_REGIMES = ("landing", "takeoff")

Range = tuple[float, float]


@dataclass(frozen=True)
class SplitSpec:
    """How many flights a split has and how long each is logged."""

    flights: int
    duration_s: float


@dataclass(frozen=True)
class SimulationSpec:
    rate_hz: int = 100
    settle_s: float = 5.0
    max_attempts: int = 10


@dataclass(frozen=True)
class ConditionRanges:
    """Draw ranges; ``None`` means 'the aircraft's regime envelope'.

    ``speed`` names the speed programme (:data:`SPEED_PROGRAMMES`, see
    :mod:`aoa_vs.flightgen.conditions`): ``crew`` flies approaches at Vref of the drawn weight
    plus the wind additive (half the headwind plus the gust, clipped to ``wind_additive_kt``)
    and climb-outs at V2 plus a ``climb_additive_kt`` draw; ``uniform`` draws ``kcas``
    uniformly, independent of weight. Unset (``None``): ``crew`` where the aircraft
    description gives the regime's ``cl_max`` and the scenario no ``kcas`` range for a
    weight-scheduled regime, else ``uniform`` (:func:`.conditions.programme`).
    ``cruise_fraction`` of the flights (level-flight regimes) are drawn in the regime's cruise
    band, Mach-scheduled, ``cruise_altitude_ft`` and ``cruise_mach`` narrowing it.
    """

    gross_weight_lbs: Range | None = None
    cg_pct_mac: Range | None = None
    altitude_ft: Range | None = None
    kcas: Range | None = None
    isa_dev_degc: Range = (-15.0, 15.0)
    wind_speed_kt: Range = (0.0, 15.0)
    wind_from_deg: Range = (0.0, 360.0)
    speed: str | None = None
    wind_additive_kt: Range = (5.0, 15.0)
    gust_kt: Range = (0.0, 10.0)
    climb_additive_kt: Range = (10.0, 20.0)
    cruise_fraction: float = 0.0
    cruise_altitude_ft: Range | None = None
    cruise_mach: Range | None = None


@dataclass(frozen=True)
class TurbulenceSpec:
    """JSBSim Dryden turbulence: intensity, form and axes (see ``turbulence.py``)."""

    level: str = "light"
    windspeed_at_20ft_fps: float = 25.0
    severity: int = 3
    model: str = "tustin"
    axes: str = "flight-path"

    @property
    def enabled(self) -> bool:
        return self.windspeed_at_20ft_fps > 0.0


@dataclass(frozen=True)
class LoopGains:
    """The stabilising pilot: pitch-attitude hold, wing leveller, speed hold with throttle.

    Gains are in normalised control per degree (per deg/s for rates, per kt for speed).
    """

    theta_norm_per_deg: float = 0.04
    q_norm_per_dps: float = 0.03
    phi_norm_per_deg: float = 0.02
    p_norm_per_dps: float = 0.02
    speed_norm_per_kt: float = 0.05
    speed_int_norm_per_kt_s: float = 0.01
    #: The speed hold sees CAS through this first-order filter (a pilot does not chase gusts).
    speed_filter_s: float = 2.0


@dataclass(frozen=True)
class PilotSpec:
    """The manoeuvre programme flown on stick, wheel and pedal (amplitudes: normalised)."""

    manoeuvres: tuple[str, ...] = MANOEUVRES
    stick_norm: Range = (0.10, 0.30)
    wheel_norm: Range = (0.05, 0.20)
    pedal_norm: Range = (0.03, 0.12)
    pulse_s: Range = (0.6, 2.0)
    gap_s: Range = (1.0, 4.0)
    multisine_s: Range = (8.0, 16.0)
    multisine_band_hz: Range = (0.1, 1.5)
    random_s: Range = (8.0, 16.0)
    random_cutoff_hz: Range = (0.3, 1.0)
    loop: LoopGains = field(default_factory=LoopGains)


@dataclass(frozen=True)
class Scenario:
    """One campaign: an aircraft, a regime, splits, condition ranges, turbulence, pilot."""

    name: str
    aircraft: str
    regime: str
    seed: int
    splits: Mapping[str, SplitSpec]
    configuration: Mapping[str, float | bool] = field(default_factory=dict)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    conditions: ConditionRanges = field(default_factory=ConditionRanges)
    turbulence: TurbulenceSpec = field(default_factory=TurbulenceSpec)
    pilot: PilotSpec = field(default_factory=PilotSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    chain: ChainSpec = field(default_factory=ChainSpec)
    sections: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str = field(default="<memory>", compare=False)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (what the hash covers and the flight metadata records)."""
        d = asdict(self)
        d.pop("source")
        d["sections"] = {k: _plain(v) for k, v in self.sections.items()}
        return _plain(d)

    @property
    def digest(self) -> str:
        """SHA-256 over the canonical JSON of everything that shapes each flight.

        Flight counts and the description are left out: flight k does not depend on them, so
        a campaign can grow (resume adds the new flights) without invalidating its files.
        """
        d = self.to_dict()
        d.pop("description")
        d["splits"] = {k: v["duration_s"] for k, v in d["splits"].items()}
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()


def _plain(obj: Any) -> Any:
    if hasattr(obj, "__dataclass_fields__"):
        return _plain(asdict(obj))
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return obj


# --- optional sections --------------------------------------------------------------------

#: name -> parser(table, source) for optional top-level tables added by other stages.
_SECTIONS: dict[str, Callable[[Mapping[str, Any], str], Any]] = {}
#: name -> apply(columns, config, rng, split) -> JSON-ready metadata, run on every flight.
_APPLIERS: dict[str, Callable[..., Any]] = {}


def register_section(name: str, parser: Callable[[Mapping[str, Any], str], Any],
                     apply: Callable[..., Any] | None = None) -> None:
    """Let another stage add an optional ``[name]`` table (e.g. ``faults``).

    ``parser(table, source)`` validates the table (raising :class:`ConfigError` that names
    ``source`` and the key) and returns a frozen object kept in ``Scenario.sections[name]``.
    ``apply(columns, config, rng, split)``, if given, runs after the sensor models on every
    flight of a scenario that has the table: it may change or add columns in the dict
    ``columns`` (name -> array) and returns what the flight's metadata records under ``name``.
    """
    _SECTIONS[name] = parser
    if apply is not None:
        _APPLIERS[name] = apply


def section_appliers(scenario: Scenario) -> list[tuple[str, Callable[..., Any]]]:
    """The ``apply`` hooks of the optional tables this scenario has, in name order."""
    return [(n, _APPLIERS[n]) for n in sorted(scenario.sections) if n in _APPLIERS]


# --- parsing ------------------------------------------------------------------------------


class _Ctx:
    """Reads one TOML table, naming the file and dotted key in every error."""

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = "") -> None:
        self.data = dict(data)
        self.source = source
        self.prefix = prefix
        self._seen: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.prefix}{name}"

    def error(self, name: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: key '{self.key(name)}': {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str) -> Any:
        self._seen.add(name)
        return self.data[name]

    def number(self, name: str, default: float | None = None, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False) -> float:
        if name not in self.data:
            if default is None:
                raise ConfigError(f"{self.source}: missing key '{self.key(name)}'")
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.error(name, f"expected a number, got {v!r}")
        self._check_range(name, float(v), lo, hi, lo_open)
        return float(v)

    def integer(self, name: str, default: int | None = None, *, lo: int | None = None,
                hi: int | None = None) -> int:
        if name not in self.data:
            if default is None:
                raise ConfigError(f"{self.source}: missing key '{self.key(name)}'")
            return default
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, f"expected an integer, got {v!r}")
        self._check_range(name, v, lo, hi, False)
        return v

    def string(self, name: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if name not in self.data:
            if default is None:
                raise ConfigError(f"{self.source}: missing key '{self.key(name)}'")
            return default
        v = self.raw(name)
        if not isinstance(v, str):
            raise self.error(name, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.error(name, f"{v!r} is not one of {', '.join(choices)}")
        return v

    def boolean(self, name: str) -> bool:
        v = self.raw(name)
        if not isinstance(v, bool):
            raise self.error(name, f"expected true or false, got {v!r}")
        return v

    def range(self, name: str, default: Range | None, *, lo: float | None = None,
              hi: float | None = None) -> Range | None:
        if name not in self.data:
            return default
        v = self.raw(name)
        if (not isinstance(v, list) or len(v) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)):
            raise self.error(name, f"expected [min, max], got {v!r}")
        a, b = float(v[0]), float(v[1])
        if not (math.isfinite(a) and math.isfinite(b)):
            raise self.error(name, f"expected finite numbers, got {v!r}")
        if a > b:
            raise self.error(name, f"min {a:g} is larger than max {b:g}")
        self._check_range(name, a, lo, hi, False)
        self._check_range(name, b, lo, hi, False)
        return (a, b)

    def table(self, name: str) -> _Ctx:
        if name not in self.data:
            return _Ctx({}, self.source, f"{self.prefix}{name}.")
        v = self.raw(name)
        if not isinstance(v, Mapping):
            raise self.error(name, f"expected a table, got {v!r}")
        return _Ctx(v, self.source, f"{self.prefix}{name}.")

    def done(self) -> None:
        unknown = sorted(set(self.data) - self._seen)
        if unknown:
            where = f"[{self.prefix[:-1]}]" if self.prefix else "top level"
            raise ConfigError(
                f"{self.source}: unknown key '{self.key(unknown[0])}' in {where}"
            )

    def _check_range(self, name: str, v: float, lo: float | None, hi: float | None,
                     lo_open: bool) -> None:
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise self.error(name, f"{v:g} is out of range (must be {'>' if lo_open else '>='}"
                                   f" {lo:g})")
        if hi is not None and v > hi:
            raise self.error(name, f"{v:g} is out of range (must be <= {hi:g})")


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such scenario file")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    return parse_scenario(data, source=str(path), default_name=path.stem)


def parse_scenario(data: Mapping[str, Any], source: str = "<memory>",
                   default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a parsed TOML mapping."""
    top = _Ctx(data, source)
    regime = top.string("regime", choices=REGIMES)
    name = top.string("name", default_name)
    if not name or any(c in name for c in "/\\=") or name.startswith("."):
        raise top.error("name", f"{name!r} cannot be used in file names")
    scenario = Scenario(
        name=name,
        description=top.string("description", ""),
        aircraft=top.string("aircraft"),
        regime=regime,
        seed=top.integer("seed", lo=0, hi=2**63 - 1),
        splits=_splits(top.table("splits")),
        configuration=_configuration(top.table("configuration")),
        simulation=_simulation(top.table("simulation")),
        conditions=_conditions(top.table("conditions"), regime),
        turbulence=_turbulence(top.table("turbulence")),
        pilot=_pilot(top.table("pilot")),
        sensors=_sensors(top.table("sensors")),
        chain=parse_chain(top.table("chain")),
        sections=_sections(top),
        source=source,
    )
    top.done()
    check_overrides(scenario.chain, scenario.sensors, source)
    return scenario


def _sections(top: _Ctx) -> dict[str, Any]:
    out = {}
    for name, parser in sorted(_SECTIONS.items()):
        if top.has(name):
            out[name] = parser(top.table(name).data, top.source)
    return out


def _splits(t: _Ctx) -> dict[str, SplitSpec]:
    out: dict[str, SplitSpec] = {}
    for name in list(t.data):
        if name not in SPLITS:
            raise t.error(name, f"unknown split (one of {', '.join(SPLITS)})")
        s = t.table(name)
        out[name] = SplitSpec(flights=s.integer("flights", lo=0, hi=100_000),
                              duration_s=s.number("duration_s", lo=1.0, hi=36_000.0))
        s.done()
    if not out:
        raise ConfigError(f"{t.source}: missing table [splits] (structure, estimation, "
                          "validation)")
    t.done()
    return {k: out[k] for k in SPLITS if k in out}


def _configuration(t: _Ctx) -> dict[str, float | bool]:
    out: dict[str, float | bool] = {}
    if t.has("flap_deg"):
        out["flap_deg"] = t.number("flap_deg", lo=0.0, hi=60.0)
    if t.has("slat_deg"):
        out["slat_deg"] = t.number("slat_deg", lo=0.0, hi=40.0)
    if t.has("gear_down"):
        out["gear_down"] = t.boolean("gear_down")
    if t.has("gamma_deg"):
        out["gamma_deg"] = t.number("gamma_deg", lo=-10.0, hi=20.0)
    t.done()
    return out


def _simulation(t: _Ctx) -> SimulationSpec:
    d = SimulationSpec()
    rate = t.integer("rate_hz", d.rate_hz, lo=50, hi=1000)
    if rate % 50:
        raise t.error("rate_hz", f"{rate} is not a multiple of 50 Hz (the log rate)")
    s = SimulationSpec(rate_hz=rate, settle_s=t.number("settle_s", d.settle_s, lo=0.0, hi=600.0),
                       max_attempts=t.integer("max_attempts", d.max_attempts, lo=1, hi=1000))
    t.done()
    return s


def _conditions(t: _Ctx, regime: str) -> ConditionRanges:
    d = ConditionRanges()
    speed = t.string("speed", choices=SPEED_PROGRAMMES) if t.has("speed") else None
    if speed == "crew" and regime in WEIGHT_SCHEDULED_REGIMES and t.has("kcas"):
        raise t.error("kcas", f"crew speeds follow the weight in the {regime} regime; a "
                              "[min, max] speed range needs speed = \"uniform\"")
    fraction = t.number("cruise_fraction", d.cruise_fraction, lo=0.0, hi=1.0)
    for key in ("cruise_altitude_ft", "cruise_mach"):
        if t.has(key) and fraction == 0.0:
            raise t.error(key, "has no effect with cruise_fraction = 0")
    c = ConditionRanges(
        gross_weight_lbs=t.range("gross_weight_lbs", d.gross_weight_lbs, lo=1.0),
        cg_pct_mac=t.range("cg_pct_mac", d.cg_pct_mac, lo=-50.0, hi=150.0),
        altitude_ft=t.range("altitude_ft", d.altitude_ft, lo=0.0, hi=60_000.0),
        kcas=t.range("kcas", d.kcas, lo=30.0, hi=600.0),
        isa_dev_degc=t.range("isa_dev_degc", d.isa_dev_degc, lo=-60.0, hi=60.0),
        wind_speed_kt=t.range("wind_speed_kt", d.wind_speed_kt, lo=0.0, hi=100.0),
        wind_from_deg=t.range("wind_from_deg", d.wind_from_deg, lo=0.0, hi=360.0),
        speed=speed,
        wind_additive_kt=t.range("wind_additive_kt", d.wind_additive_kt, lo=0.0, hi=50.0),
        gust_kt=t.range("gust_kt", d.gust_kt, lo=0.0, hi=50.0),
        climb_additive_kt=t.range("climb_additive_kt", d.climb_additive_kt, lo=0.0, hi=100.0),
        cruise_fraction=fraction,
        cruise_altitude_ft=t.range("cruise_altitude_ft", None, lo=0.0, hi=60_000.0),
        cruise_mach=t.range("cruise_mach", None, lo=0.05, hi=0.95),
    )
    t.done()
    return c


def _turbulence(t: _Ctx) -> TurbulenceSpec:
    level = t.string("level", "light", choices=tuple(TURBULENCE_LEVELS))
    w20, sev = TURBULENCE_LEVELS[level]
    spec = TurbulenceSpec(
        level=level,
        windspeed_at_20ft_fps=t.number("windspeed_at_20ft_fps", w20, lo=0.0, hi=200.0),
        severity=t.integer("severity", sev, lo=0, hi=7),
        model=t.string("model", "tustin", choices=TURBULENCE_MODELS),
        axes=t.string("axes", "flight-path", choices=TURBULENCE_AXES),
    )
    t.done()
    return spec


def _pilot(t: _Ctx) -> PilotSpec:
    d = PilotSpec()
    kinds = d.manoeuvres
    if t.has("manoeuvres"):
        v = t.raw("manoeuvres")
        if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
            raise t.error("manoeuvres", f"expected a non-empty list of names, got {v!r}")
        bad = [x for x in v if x not in MANOEUVRES]
        if bad:
            raise t.error("manoeuvres", f"unknown manoeuvre {bad[0]!r} (one of "
                                        f"{', '.join(MANOEUVRES)})")
        kinds = tuple(v)
    g = t.table("loop")
    dg = LoopGains()
    loop = LoopGains(**{k: g.number(k, getattr(dg, k), lo=0.0, hi=60.0 if k.endswith("_s")
                                    else 10.0)
                        for k in dg.__dataclass_fields__})
    g.done()
    spec = PilotSpec(
        manoeuvres=kinds,
        stick_norm=t.range("stick_norm", d.stick_norm, lo=0.0, hi=1.0),
        wheel_norm=t.range("wheel_norm", d.wheel_norm, lo=0.0, hi=1.0),
        pedal_norm=t.range("pedal_norm", d.pedal_norm, lo=0.0, hi=1.0),
        pulse_s=t.range("pulse_s", d.pulse_s, lo=0.1, hi=30.0),
        gap_s=t.range("gap_s", d.gap_s, lo=0.0, hi=60.0),
        multisine_s=t.range("multisine_s", d.multisine_s, lo=1.0, hi=300.0),
        multisine_band_hz=t.range("multisine_band_hz", d.multisine_band_hz, lo=0.01, hi=10.0),
        random_s=t.range("random_s", d.random_s, lo=1.0, hi=300.0),
        random_cutoff_hz=t.range("random_cutoff_hz", d.random_cutoff_hz, lo=0.01, hi=10.0),
        loop=loop,
    )
    t.done()
    return spec


def _sensors(t: _Ctx) -> SensorSpec:
    mode = t.string("mode", "default", choices=SENSOR_MODES)
    overrides: dict[str, dict[str, float]] = {}
    for name in list(t.data):
        if name == "mode":
            continue
        if name not in SENSOR_CHANNELS:
            raise t.error(name, f"unknown sensor channel (one of {', '.join(SENSOR_CHANNELS)})")
        c = t.table(name)
        vals = {k: c.number(k, lo=0.0, hi=1e3) for k in ChannelSpec.__dataclass_fields__
                if c.has(k)}
        c.done()
        overrides[name] = vals
    t.done()
    return SensorSpec(mode=mode, overrides=overrides)
