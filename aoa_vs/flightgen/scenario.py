"""Campaign scenarios: the TOML schema as frozen dataclasses that validate on construction.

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
    max_alpha_deg = 18.0            # optional: the envelope check's AoA limit for these
                                    # flights (default the aircraft's stall warning)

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

The dataclasses check their own values (:mod:`aoa_vs.fields`), so a scenario built in Python
with a negative duration or an inverted range fails where it is made; read from a file
(:mod:`aoa_vs.tomlfile`) every table also rejects unknown keys and wrong types, and every
error is a :class:`~aoa_vs.errors.ConfigError` naming the file and the dotted key. Optional
tables added by later stages (e.g. ``[faults]``) plug in through :func:`register_section`;
the generator's own ones are registered by :mod:`aoa_vs.flightgen.sections` (imported with
the package).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from ..dataset import REGIMES, SPLITS
from ..fields import Fields, as_boolean, as_number
from ..tomlfile import Table, read_toml
from .chain import ChainSpec, check_overrides, parse_chain
from .sensors import CHANNEL_FIGURES, SensorSpec
from .sensors import ChannelSpec as ChannelSpec  # re-exported (the scenario's vocabulary)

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
#: Bounds of the numeric ``[configuration]`` overrides (``gear_down`` is true or false).
CONFIGURATION_BOUNDS: dict[str, tuple[float, float]] = {
    "flap_deg": (0.0, 60.0), "slat_deg": (0.0, 40.0), "gamma_deg": (-10.0, 20.0)}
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

    def __post_init__(self) -> None:
        f = Fields(self)
        f.integer("flights", 0, 100_000)
        f.number("duration_s", 1.0, 36_000.0)


@dataclass(frozen=True)
class SimulationSpec:
    """JSBSim integration rate, the time flown after trim before logging, draws per flight,
    and optionally the AoA at which the envelope check rejects a flight.

    ``max_alpha_deg`` replaces the regime's low-speed AoA limit (the aircraft's stall
    warning, ``Limits.max_alpha_deg``) for this scenario's flights, e.g. the stall AoA itself
    for a validation campaign in severe turbulence, whose gusts alone pass the stall warning
    on most climb-outs: rejecting those would keep only the calmest draws.
    """

    rate_hz: int = 100
    settle_s: float = 5.0
    max_attempts: int = 10
    max_alpha_deg: float | None = None

    def __post_init__(self) -> None:
        f = Fields(self)
        rate = f.integer("rate_hz", 50, 1000)
        f.that(rate % 50 == 0, "rate_hz", f"{rate} is not a multiple of 50 Hz (the log rate)")
        f.number("settle_s", 0.0, 600.0)
        f.integer("max_attempts", 1, 1000)
        f.number("max_alpha_deg", 0.0, 90.0, lo_open=True, optional=True)


#: ConditionRanges field -> (lowest, highest) value its [min, max] may take.
CONDITION_BOUNDS: dict[str, tuple[float | None, float | None]] = {
    "gross_weight_lbs": (1.0, None), "cg_pct_mac": (-50.0, 150.0),
    "altitude_ft": (0.0, 60_000.0), "kcas": (30.0, 600.0), "isa_dev_degc": (-60.0, 60.0),
    "wind_speed_kt": (0.0, 100.0), "wind_from_deg": (0.0, 360.0),
    "wind_additive_kt": (0.0, 50.0), "gust_kt": (0.0, 50.0), "climb_additive_kt": (0.0, 100.0),
    "cruise_altitude_ft": (0.0, 60_000.0), "cruise_mach": (0.05, 0.95),
}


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

    def __post_init__(self) -> None:
        f = Fields(self)
        for name, (lo, hi) in CONDITION_BOUNDS.items():
            f.range(name, lo, hi, optional=True)
        f.string("speed", SPEED_PROGRAMMES, optional=True)
        fraction = f.number("cruise_fraction", 0.0, 1.0)
        for name in ("cruise_altitude_ft", "cruise_mach"):
            f.that(getattr(self, name) is None or fraction > 0.0, name,
                   "has no effect with cruise_fraction = 0")


@dataclass(frozen=True)
class TurbulenceSpec:
    """JSBSim Dryden turbulence: intensity, form and axes (see ``turbulence.py``).

    ``windspeed_at_20ft_fps`` and ``severity`` left ``None`` are the ``level``'s
    (:data:`TURBULENCE_LEVELS`).
    """

    level: str = "light"
    windspeed_at_20ft_fps: float | None = None
    severity: int | None = None
    model: str = "tustin"
    axes: str = "flight-path"

    def __post_init__(self) -> None:
        f = Fields(self)
        w20, sev = TURBULENCE_LEVELS[f.string("level", tuple(TURBULENCE_LEVELS))]
        if self.windspeed_at_20ft_fps is None:
            object.__setattr__(self, "windspeed_at_20ft_fps", w20)
        if self.severity is None:
            object.__setattr__(self, "severity", sev)
        f.number("windspeed_at_20ft_fps", 0.0, 200.0)
        f.integer("severity", 0, 7)
        f.string("model", TURBULENCE_MODELS)
        f.string("axes", TURBULENCE_AXES)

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

    def __post_init__(self) -> None:
        f = Fields(self)
        for name in self.__dataclass_fields__:
            f.number(name, 0.0, 60.0 if name.endswith("_s") else 10.0)


#: PilotSpec field -> (lowest, highest) value its [min, max] may take.
PILOT_BOUNDS: dict[str, tuple[float, float]] = {
    "stick_norm": (0.0, 1.0), "wheel_norm": (0.0, 1.0), "pedal_norm": (0.0, 1.0),
    "pulse_s": (0.1, 30.0), "gap_s": (0.0, 60.0), "multisine_s": (1.0, 300.0),
    "multisine_band_hz": (0.01, 10.0), "random_s": (1.0, 300.0),
    "random_cutoff_hz": (0.01, 10.0),
}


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

    def __post_init__(self) -> None:
        f = Fields(self)
        # A name listed twice is flown twice as often (the draw picks from the list).
        f.strings("manoeuvres", unique=False, choices=MANOEUVRES, nonempty=True)
        for name, (lo, hi) in PILOT_BOUNDS.items():
            f.range(name, lo, hi)
        f.instance("loop", LoopGains)


@dataclass(frozen=True)
class Scenario:
    """One campaign: an aircraft, a regime, splits, condition ranges, turbulence, pilot.

    Each attribute is one table of the scenario file (``docs/generation.md`` lists the keys);
    the dataclass validates on construction, so a ``Scenario`` built in Python obeys the same
    rules as one read from TOML.

    Attributes
    ----------
    name : str
        Used in flight ids and file names.
    aircraft : str
        An airframe name found by :func:`aoa_vs.resources.aircraft_dirs`.
    regime : {"landing", "takeoff", "clean"}
    seed : int
        The campaign's root seed; every flight's streams derive from it.
    splits : mapping of str to SplitSpec
        Flights per split (``structure``, ``estimation``, ``validation``) and their length.
    configuration : mapping
        Flap/slat/gear settings of the regime.
    simulation, conditions, turbulence, pilot, sensors, chain
        The ``[simulation]``, ``[conditions]``, ``[turbulence]``, ``[pilot]``, ``[sensors]``
        and ``[chain]`` tables (rate, condition ranges, Dryden turbulence, scripted inputs,
        sensor errors, measurement chain preset).
    sections : mapping
        Optional tables other stages register (``[faults]``, ``[weight_entry]``).
    description : str
    source : str
        The file it was read from, named in errors.
    """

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

    def __post_init__(self) -> None:
        f = Fields(self)
        name = f.string("name")
        f.that(bool(name) and not any(c in name for c in "/\\=") and not name.startswith("."),
               "name", f"{name!r} cannot be used in file names")
        f.string("aircraft", nonempty=True)
        regime = f.string("regime", REGIMES)
        f.integer("seed", 0, 2**63 - 1)
        f.string("description")
        splits = f.mapping("splits")
        f.keys("splits", SPLITS, "split")
        f.that(bool(splits), "splits", f"names no split (one of {', '.join(SPLITS)})")
        for k, v in splits.items():
            f.that(isinstance(v, SplitSpec), f"splits.{k}", f"expected a SplitSpec, got {v!r}")
        object.__setattr__(self, "splits", {k: splits[k] for k in SPLITS if k in splits})
        configuration = f.mapping("configuration")
        f.keys("configuration", CONFIGURATION_KEYS)
        for k in configuration:
            if k in CONFIGURATION_BOUNDS:
                f.item("configuration", k, as_number, *CONFIGURATION_BOUNDS[k])
            else:
                f.item("configuration", k, as_boolean)
        for k, cls in (("simulation", SimulationSpec), ("conditions", ConditionRanges),
                       ("turbulence", TurbulenceSpec), ("pilot", PilotSpec),
                       ("sensors", SensorSpec), ("chain", ChainSpec)):
            f.instance(k, cls)
        f.mapping("sections")
        c = self.conditions
        f.that(not (c.speed == "crew" and regime in WEIGHT_SCHEDULED_REGIMES
                    and c.kcas is not None), "conditions.kcas",
               f"crew speeds follow the weight in the {regime} regime; a [min, max] speed "
               "range needs speed = \"uniform\"")
        check_overrides(self.chain, self.sensors, self.source)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form (what the hash covers and the flight metadata records)."""
        d = asdict(self)
        d.pop("source")
        if self.simulation.max_alpha_deg is None:
            # absent when unset: the digests (and the flights' bytes) of the scenarios
            # written before the option existed stay what they were
            d["simulation"].pop("max_alpha_deg")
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

#: name -> parser(table) for optional top-level tables added by other stages.
_SECTIONS: dict[str, Callable[[Table], Any]] = {}
#: name -> apply(columns, config, rng, split) -> JSON-ready metadata, run on every flight.
_APPLIERS: dict[str, Callable[..., Any]] = {}


def register_section(name: str, parser: Callable[[Table], Any],
                     apply: Callable[..., Any] | None = None) -> None:
    """Let another stage add an optional ``[name]`` table (e.g. ``faults``).

    ``parser(table)`` reads the :class:`~aoa_vs.tomlfile.Table` ``[name]`` and returns a
    frozen dataclass that validates itself, kept in ``Scenario.sections[name]``: the one way
    is ``return table.make(Spec, key=table.number("key", default), ...)`` (see
    :mod:`aoa_vs.tomlfile`), which refuses unknown keys and names the file and the key in
    every error. ``apply(columns, config, rng, split)``, if given, runs after the sensor
    models on every flight of a scenario that has the table: it may change or add columns in
    the dict ``columns`` (name -> array) and returns what the flight's metadata records under
    ``name``.
    """
    _SECTIONS[name] = parser
    if apply is not None:
        _APPLIERS[name] = apply


def section_appliers(scenario: Scenario) -> list[tuple[str, Callable[..., Any]]]:
    """The ``apply`` hooks of the optional tables this scenario has, in name order."""
    return [(n, _APPLIERS[n]) for n in sorted(scenario.sections) if n in _APPLIERS]


# --- parsing: TOML values into the dataclasses, which check them ----------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : str or path-like
        A TOML scenario (see :func:`aoa_vs.resources.scenario_path` for shipped names).

    Returns
    -------
    Scenario

    Raises
    ------
    ConfigError
        Naming the file and the dotted key of the first problem (unknown key, wrong type,
        value out of range).
    """
    path = Path(path)
    return read_scenario(read_toml(path, "scenario file"), default_name=path.stem)


def parse_scenario(data: Mapping[str, Any], source: str = "<memory>",
                   default_name: str = "scenario") -> Scenario:
    """Validate a scenario given as a parsed TOML mapping."""
    return read_scenario(Table(data, source), default_name)


def read_scenario(top: Table, default_name: str = "scenario") -> Scenario:
    """The scenario of a TOML :class:`~aoa_vs.tomlfile.Table` (its top level)."""
    return top.make(
        Scenario,
        name=top.string("name", default_name),
        description=top.string("description", ""),
        aircraft=top.string("aircraft"),
        regime=top.string("regime"),
        seed=top.integer("seed"),
        splits=_splits(top.table("splits", required=True)),
        configuration=_configuration(top.table("configuration")),
        simulation=_simulation(top.table("simulation")),
        conditions=_conditions(top.table("conditions")),
        turbulence=_turbulence(top.table("turbulence")),
        pilot=_pilot(top.table("pilot")),
        sensors=_sensors(top.table("sensors")),
        chain=parse_chain(top.table("chain")),
        sections={name: parser(top.table(name)) for name, parser in sorted(_SECTIONS.items())
                  if top.has(name)},
        source=top.source,
    )


def _splits(t: Table) -> dict[str, SplitSpec]:
    out = {}
    for name in t.keys():
        s = t.table(name)
        out[name] = s.make(SplitSpec, flights=s.integer("flights"),
                           duration_s=s.number("duration_s"))
    t.done()
    return out


def _configuration(t: Table) -> dict[str, float | bool]:
    out = {k: t.boolean(k) if k == "gear_down" else t.number(k)
           for k in CONFIGURATION_KEYS if t.has(k)}
    t.done()
    return out


def _simulation(t: Table) -> SimulationSpec:
    d = SimulationSpec()
    return t.make(SimulationSpec, rate_hz=t.integer("rate_hz", d.rate_hz),
                  settle_s=t.number("settle_s", d.settle_s),
                  max_attempts=t.integer("max_attempts", d.max_attempts),
                  max_alpha_deg=t.number("max_alpha_deg", d.max_alpha_deg))


def _conditions(t: Table) -> ConditionRanges:
    d = ConditionRanges()
    return t.make(ConditionRanges, speed=t.string("speed", None),
                  cruise_fraction=t.number("cruise_fraction", d.cruise_fraction),
                  **{k: t.range(k, getattr(d, k)) for k in CONDITION_BOUNDS})


def _turbulence(t: Table) -> TurbulenceSpec:
    d = TurbulenceSpec()
    return t.make(TurbulenceSpec, level=t.string("level", d.level),
                  windspeed_at_20ft_fps=t.number("windspeed_at_20ft_fps", None),
                  severity=t.integer("severity", None), model=t.string("model", d.model),
                  axes=t.string("axes", d.axes))


def _pilot(t: Table) -> PilotSpec:
    d = PilotSpec()
    g = t.table("loop")
    loop = g.make(LoopGains, **{k: g.number(k, getattr(d.loop, k))
                                for k in LoopGains.__dataclass_fields__})
    return t.make(PilotSpec, manoeuvres=t.strings("manoeuvres", d.manoeuvres, unique=False),
                  loop=loop, **{k: t.range(k, getattr(d, k)) for k in PILOT_BOUNDS})


def _sensors(t: Table) -> SensorSpec:
    overrides = {}
    for name in t.keys():
        if name != "mode":
            c = t.table(name)
            overrides[name] = {k: c.number(k) for k in CHANNEL_FIGURES if c.has(k)}
            c.done()
    return t.make(SensorSpec, keys={"overrides": ""}, mode=t.string("mode", "default"),
                  overrides=overrides)
