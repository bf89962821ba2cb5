"""Per-flight random draws that depend on (scenario seed, split, flight index, attempt) alone.

Every flight gets its own :class:`numpy.random.SeedSequence` keyed by those four integers, and
spawns independent child streams for its conditions, turbulence, pilot programme, sensor errors
and optional sections (faults). The draws therefore do not depend on how many flights a split
has, how many jobs run, or the order in which flights finish. A rejected flight is replaced by
the next ``attempt`` of the same index.

Speed programmes (``[conditions] speed``):

* ``crew`` (the default where the aircraft description gives the stall data): what a crew
  flies. Approach (``landing``) at VREF = 1.23 VS1g of the drawn
  weight (CS/FAR 25.125) plus the wind additive: half the headwind component plus the gust,
  clipped to ``wind_additive_kt`` (5..15 kt, the Airbus/Boeing practice). Climb-out
  (``takeoff``) at V2 = 1.13 VS1g (CS/FAR 25.107) plus a ``climb_additive_kt`` draw (10..20 kt).
  Level flight (``clean``) at a uniform KCAS of the low-altitude band.
* ``uniform``: KCAS uniform over the ``kcas`` range, independent of weight (the old draws).

In a level-flight regime with a cruise band, ``cruise_fraction`` of the flights are cruise
flights: altitude and Mach uniform within what the weight allows (the regime's ``max_cl`` buffet
margin caps the altitude and the slowest Mach, VMO the fastest), KCAS from Mach through the
JSBSim atmosphere with the drawn ISA deviation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..dataset import SPLITS
from ..errors import ConfigError
from .airframe import CruiseBand, Regime
from .airframe import Range as Interval
from .scenario import WEIGHT_SCHEDULED_REGIMES, Range, Scenario

KT_TO_FPS = 1.6878098571011957
#: ISA sea-level density (slug/ft^3), pressure (lbf/ft^2), temperature (R), speed of sound (kt).
RHO0_SLUG_FT3, P0_PSF, T0_R, A0_KT = 0.0023769, 2116.228, 518.67, 661.4786
#: JSBSim's standard atmosphere below 65,617 ft: lapse rate (R/ft, geopotential), tropopause.
_LAPSE_R_FT, _TROPOPAUSE_FT, _G_OVER_R = -0.00356616, 36089.239, 32.174049 / 1716.557
_EARTH_RADIUS_FT = 20925646.32546

#: Certification speed factors on the 1-g (reference) stall speed VSR.
VREF_FACTOR = 1.23   # CS/FAR 25.125(b): landing reference speed
V2_FACTOR = 1.13     # CS/FAR 25.107(b): take-off safety speed, turbofan transports
#: Cruise draws stay this far below VMO (the flight loop rejects filtered CAS above it).
VMO_MARGIN_KT = 15.0

#: Per-flight uniforms, in draw order (append only: reordering changes every flight).
UNIFORMS = ("gross_weight_lbs", "cg_pct_mac", "altitude_ft", "kcas", "isa_dev_degc",
            "wind_speed_kt", "wind_from_deg", "gust_kt", "climb_additive_kt", "cruise_pick",
            "cruise_altitude_ft", "cruise_mach")

#: Stream order inside a flight's SeedSequence (append only: reordering changes every flight).
STREAMS = ("conditions", "turbulence", "pilot", "sensors", "sections")

#: JSBSim's generator treats seed 0 like seed 1 and its seed property is a C int, so derived
#: seeds are drawn from [2, 2**31 - 1).
_JSBSIM_SEED_LO = 2
_JSBSIM_SEED_HI = 2**31 - 1


def flight_seed_sequence(seed: int, split: str, index: int, attempt: int) -> np.random.SeedSequence:
    """The root entropy of one attempt at one flight."""
    return np.random.SeedSequence([seed, SPLITS.index(split), index, attempt])


def jsbsim_seed(ss: np.random.SeedSequence) -> int:
    """A JSBSim random seed derived from ``ss``, never 0 or 1 (which give the same stream)."""
    word = int(ss.generate_state(1, dtype=np.uint64)[0])
    return _JSBSIM_SEED_LO + word % (_JSBSIM_SEED_HI - _JSBSIM_SEED_LO)


@dataclass(frozen=True)
class FlightDraw:
    """Everything random about one attempt at one flight."""

    split: str
    index: int
    attempt: int
    gross_weight_lbs: float
    cg_pct_mac: float
    altitude_ft: float
    kcas: float
    isa_dev_degc: float
    wind_speed_kt: float
    wind_from_deg: float
    turbulence_seed: int
    pilot_seed: int
    sensor_seed: int
    sections_seed: int
    #: ``crew``/``uniform`` speed programme; ``low``/``cruise`` band of a level regime.
    speed_programme: str = "uniform"
    band: str = "low"
    #: VREF or V2 of the drawn weight (0 when the programme has none) and what was added to it.
    speed_ref_kcas: float = 0.0
    speed_additive_kt: float = 0.0
    gust_kt: float = 0.0
    mach: float = 0.0    # the drawn cruise Mach (0 outside the cruise band)

    @property
    def headwind_kt(self) -> float:
        """Headwind component on the flights' northbound track."""
        return self.wind_speed_kt * math.cos(math.radians(self.wind_from_deg))

    @property
    def wind_north_fps(self) -> float:
        # "from" direction: a wind from the north (0 deg) blows towards the south.
        return -self.wind_speed_kt * KT_TO_FPS * math.cos(math.radians(self.wind_from_deg))

    @property
    def wind_east_fps(self) -> float:
        return -self.wind_speed_kt * KT_TO_FPS * math.sin(math.radians(self.wind_from_deg))

    def conditions(self) -> dict[str, Any]:
        """The drawn conditions with units in the key names (for metadata and manifest)."""
        return {
            "gross_weight_lbs": self.gross_weight_lbs,
            "cg_pct_mac": self.cg_pct_mac,
            "altitude_ft": self.altitude_ft,
            "kcas_kt": self.kcas,
            "isa_dev_degc": self.isa_dev_degc,
            "wind_speed_kt": self.wind_speed_kt,
            "wind_from_deg": self.wind_from_deg,
            "wind_north_fps": self.wind_north_fps,
            "wind_east_fps": self.wind_east_fps,
            "speed_programme": self.speed_programme,
            "band": self.band,
            "speed_ref_kcas_kt": self.speed_ref_kcas,
            "speed_additive_kt": self.speed_additive_kt,
            "gust_kt": self.gust_kt,
            "cruise_mach_mach": self.mach,
        }

    def seeds(self) -> dict[str, int]:
        return {"turbulence": self.turbulence_seed, "pilot": self.pilot_seed,
                "sensors": self.sensor_seed, "sections": self.sections_seed}


# --- atmosphere and speeds (pure numerics) -----------------------------------------------


def pressure_psf(altitude_ft: float, isa_dev_degc: float = 0.0) -> float:
    """Static pressure at a geometric altitude, as JSBSim's standard atmosphere computes it.

    JSBSim integrates the hydrostatic equation through the biased temperature profile, so an
    ISA deviation changes the pressure at a given altitude (checked against JSBSim in the tests).
    """
    h = altitude_ft * _EARTH_RADIUS_FT / (_EARTH_RADIUS_FT + altitude_ft)  # geopotential
    t0 = T0_R + 1.8 * isa_dev_degc
    if h <= _TROPOPAUSE_FT:
        return P0_PSF * ((t0 + _LAPSE_R_FT * h) / t0) ** (-_G_OVER_R / _LAPSE_R_FT)
    t_trop = t0 + _LAPSE_R_FT * _TROPOPAUSE_FT
    p_trop = P0_PSF * (t_trop / t0) ** (-_G_OVER_R / _LAPSE_R_FT)
    return p_trop * math.exp(-_G_OVER_R * (h - _TROPOPAUSE_FT) / t_trop)


def cas_from_mach(mach: float, p_psf: float) -> float:
    """Calibrated airspeed (kt) of a subsonic Mach at static pressure ``p_psf``."""
    qc = p_psf * ((1.0 + 0.2 * mach * mach) ** 3.5 - 1.0)
    return A0_KT * math.sqrt(5.0 * ((qc / P0_PSF + 1.0) ** (2.0 / 7.0) - 1.0))


def mach_from_cas(kcas: float, p_psf: float) -> float:
    """Inverse of :func:`cas_from_mach`."""
    qc = P0_PSF * ((1.0 + 0.2 * (kcas / A0_KT) ** 2) ** 3.5 - 1.0)
    return math.sqrt(5.0 * ((qc / p_psf + 1.0) ** (2.0 / 7.0) - 1.0))


def stall_speed_kcas(wing_area_ft2: float, weight_lbs: float, cl_max: float) -> float:
    """1-g stall speed (equivalent airspeed, ~CAS at low altitude and Mach), knots."""
    return math.sqrt(2 * weight_lbs / (RHO0_SLUG_FT3 * wing_area_ft2 * cl_max)) / KT_TO_FPS


def _stall_speed(regime: Regime, weight_lbs: float) -> float:
    if regime.cl_max is None or regime.wing_area_ft2 is None:
        missing = (f"regimes.{regime.name}.cl_max" if regime.cl_max is None
                   else "wing_area_ft2")
        raise ConfigError(f"key 'conditions.speed': \"crew\" needs the aircraft "
                          f"description's {missing} (or speed = \"uniform\")")
    return stall_speed_kcas(regime.wing_area_ft2, weight_lbs, regime.cl_max)


def crew_speed(scenario: Scenario, regime: Regime, weight_lbs: float, headwind_kt: float,
               gust_kt: float, climb_additive_kt: float) -> tuple[float, float, float]:
    """(KCAS, reference speed, additive) of the crew programme in a weight-scheduled regime."""
    c = scenario.conditions
    vs = _stall_speed(regime, weight_lbs)
    if regime.name == "landing":
        lo, hi = c.wind_additive_kt
        add = min(hi, max(lo, 0.5 * max(headwind_kt, 0.0) + gust_kt))
        ref = VREF_FACTOR * vs
    else:
        add, ref = climb_additive_kt, V2_FACTOR * vs
    return ref + add, ref, add


def slowest_kcas(regime: Regime, weight_lbs: float) -> float:
    """The slowest speed flown at this weight: the regime's lower speed, and in a
    weight-scheduled regime with a known CLmax not below VREF (landing) or V2 (take-off)."""
    if regime.name not in WEIGHT_SCHEDULED_REGIMES or regime.cl_max is None \
            or regime.wing_area_ft2 is None:
        return regime.kcas.lo
    factor = VREF_FACTOR if regime.name == "landing" else V2_FACTOR
    vs = stall_speed_kcas(regime.wing_area_ft2, weight_lbs, regime.cl_max)
    return max(regime.kcas.lo, factor * vs)


def cruise_band(scenario: Scenario, regime: Regime) -> CruiseBand:
    """The regime's cruise band narrowed by the scenario's ``cruise_*`` ranges."""
    c = scenario.conditions
    band = regime.cruise
    if band is None or regime.wing_area_ft2 is None:
        raise ConfigError(f"key 'conditions.cruise_fraction': the aircraft's "
                          f"regime {regime.name!r} has no cruise band (regimes.{regime.name}"
                          ".cruise and wing_area_ft2)")
    alt, mach = band.altitude_ft, band.mach
    if c.cruise_altitude_ft is not None:
        alt = Interval(*c.cruise_altitude_ft)
    if c.cruise_mach is not None:
        mach = Interval(*c.cruise_mach)
    return CruiseBand(altitude_ft=alt, mach=mach, max_cl=band.max_cl)


def cruise_mach_limits(band: CruiseBand, regime: Regime, weight_lbs: float,
                       altitude_ft: float, isa_dev_degc: float) -> tuple[float, float]:
    """(slowest, fastest) Mach at this weight and altitude: buffet margin and VMO."""
    p = pressure_psf(altitude_ft, isa_dev_degc)
    assert regime.wing_area_ft2 is not None
    m_cl = math.sqrt(weight_lbs / (0.7 * p * regime.wing_area_ft2 * band.max_cl))
    m_vmo = mach_from_cas(regime.limits.max_kcas - VMO_MARGIN_KT, p)
    return max(band.mach.lo, m_cl), min(band.mach.hi, m_vmo)


def cruise_ceiling_ft(band: CruiseBand, regime: Regime, weight_lbs: float,
                      isa_dev_degc: float) -> float:
    """Highest altitude of the band where some Mach meets both limits (bisection)."""
    def ok(h: float) -> bool:
        lo, hi = cruise_mach_limits(band, regime, weight_lbs, h, isa_dev_degc)
        return lo <= hi

    a, b = band.altitude_ft.lo, band.altitude_ft.hi
    if ok(b):
        return b
    if not ok(a):
        raise ConfigError(
            f"cruise band: no Mach in [{band.mach.lo:g}, {band.mach.hi:g}] keeps CL <= "
            f"{band.max_cl:g} below VMO at {weight_lbs:.0f} lbs and {a:.0f} ft")
    for _ in range(40):
        m = 0.5 * (a + b)
        a, b = (m, b) if ok(m) else (a, m)
    return a


def cruise_draw(band: CruiseBand, regime: Regime, weight_lbs: float, isa_dev_degc: float,
                u_alt: float, u_mach: float) -> tuple[float, float, float]:
    """(altitude ft, Mach, KCAS) of a cruise flight from two uniforms."""
    top = cruise_ceiling_ft(band, regime, weight_lbs, isa_dev_degc)
    alt = band.altitude_ft.lo + u_alt * (top - band.altitude_ft.lo)
    lo, hi = cruise_mach_limits(band, regime, weight_lbs, alt, isa_dev_degc)
    mach = lo + u_mach * max(0.0, hi - lo)
    return alt, mach, cas_from_mach(mach, pressure_psf(alt, isa_dev_degc))


# --- ranges and draws ------------------------------------------------------------------------


def programme(scenario: Scenario, regime: Regime) -> str:
    """The speed programme flown: the scenario's ``speed``, or by default ``crew`` where the
    aircraft gives the stall data and the scenario no ``kcas`` range of its own for a
    weight-scheduled regime (a range then means those speeds), else ``uniform``."""
    c = scenario.conditions
    if c.speed is not None:
        return c.speed
    has_data = regime.cl_max is not None and regime.wing_area_ft2 is not None
    own_range = c.kcas is not None and regime.name in WEIGHT_SCHEDULED_REGIMES
    return "crew" if has_data and not own_range else "uniform"


def _crew_scheduled(scenario: Scenario, regime: Regime) -> bool:
    return programme(scenario, regime) == "crew" and regime.name in WEIGHT_SCHEDULED_REGIMES


def condition_ranges(scenario: Scenario, regime: Regime) -> dict[str, Range]:
    """The draw range of each condition: the scenario's, else the aircraft regime's.

    ``kcas`` is the hull of every speed the programme can fly (the flight loop's speed band):
    the crew speeds over the weight range, and the cruise band's KCAS when it is drawn.
    """
    c = scenario.conditions

    def pick(own: Range | None, reg: Any) -> Range:
        return own if own is not None else (reg.lo, reg.hi)

    weights = pick(c.gross_weight_lbs, regime.gross_weight_lbs)
    kcas = pick(c.kcas, regime.kcas)
    if _crew_scheduled(scenario, regime):
        lo_add, hi_add = (c.wind_additive_kt if regime.name == "landing"
                          else c.climb_additive_kt)
        ref = VREF_FACTOR if regime.name == "landing" else V2_FACTOR
        kcas = (ref * _stall_speed(regime, weights[0]) + lo_add,
                ref * _stall_speed(regime, weights[1]) + hi_add)
    if c.cruise_fraction > 0.0:
        band = cruise_band(scenario, regime)
        speeds = [min(cas_from_mach(m, pressure_psf(h, t)), regime.limits.max_kcas)
                  for m in (band.mach.lo, band.mach.hi)
                  for h in (band.altitude_ft.lo, band.altitude_ft.hi)
                  for t in c.isa_dev_degc]
        kcas = (min(kcas[0], *speeds), max(kcas[1], *speeds))
    return {
        "gross_weight_lbs": weights,
        "cg_pct_mac": pick(c.cg_pct_mac, regime.cg_pct_mac),
        "altitude_ft": pick(c.altitude_ft, regime.altitude_ft),
        "kcas": kcas,
        "isa_dev_degc": c.isa_dev_degc,
        "wind_speed_kt": c.wind_speed_kt,
        "wind_from_deg": c.wind_from_deg,
        "gust_kt": c.gust_kt,
        "climb_additive_kt": c.climb_additive_kt,
        "cruise_pick": (0.0, 1.0),
    }


def check_conditions(scenario: Scenario, regime: Regime) -> None:
    """Raise :class:`ConfigError` naming the key if the programme cannot be drawn (the
    campaign's scenario check prefixes the file)."""
    ranges = condition_ranges(scenario, regime)
    if scenario.conditions.cruise_fraction > 0.0:
        band = cruise_band(scenario, regime)
        for t in scenario.conditions.isa_dev_degc:
            try:
                cruise_ceiling_ft(band, regime, ranges["gross_weight_lbs"][1], t)
            except ConfigError as exc:
                raise ConfigError(f"key 'conditions.cruise_fraction': {exc}") from None


def draw_flight(scenario: Scenario, regime: Regime, split: str, index: int,
                attempt: int = 0) -> FlightDraw:
    """Draw one attempt at flight ``index`` of ``split`` (module docstring for the programme)."""
    root = flight_seed_sequence(scenario.seed, split, index, attempt)
    children = dict(zip(STREAMS, root.spawn(len(STREAMS)), strict=True))
    rng = np.random.default_rng(children["conditions"])
    ranges = condition_ranges(scenario, regime)
    # One uniform per condition in a fixed order, so adding one never shifts the others.
    u = dict(zip(UNIFORMS, rng.random(len(UNIFORMS)), strict=True))
    vals = {k: lo + u[k] * (hi - lo) for k, (lo, hi) in ranges.items()}
    c = scenario.conditions
    # Uniform KCAS (the uniform programme, the low band of level flight) over the speed range,
    # not over the hull that also covers crew and cruise speeds.
    lo, hi = c.kcas if c.kcas is not None else (regime.kcas.lo, regime.kcas.hi)
    vals["kcas"] = lo + u["kcas"] * (hi - lo)
    prog: dict[str, Any] = {"speed_programme": programme(scenario, regime),
                            "gust_kt": vals["gust_kt"]}
    draw = {k: vals[k] for k in UNIFORMS[:7]}
    if c.cruise_fraction > 0.0 and u["cruise_pick"] < c.cruise_fraction:
        alt, mach, kcas = cruise_draw(cruise_band(scenario, regime), regime,
                                      draw["gross_weight_lbs"], draw["isa_dev_degc"],
                                      u["cruise_altitude_ft"], u["cruise_mach"])
        draw.update(altitude_ft=alt, kcas=kcas)
        prog.update(band="cruise", mach=mach)
    elif _crew_scheduled(scenario, regime):
        headwind = draw["wind_speed_kt"] * math.cos(math.radians(draw["wind_from_deg"]))
        kcas, ref, add = crew_speed(scenario, regime, draw["gross_weight_lbs"], headwind,
                                    vals["gust_kt"], vals["climb_additive_kt"])
        draw["kcas"] = kcas
        prog.update(speed_ref_kcas=ref, speed_additive_kt=add)
    return FlightDraw(
        split=split, index=index, attempt=attempt,
        **{k: float(v) for k, v in draw.items()},
        turbulence_seed=jsbsim_seed(children["turbulence"]),
        pilot_seed=int(children["pilot"].generate_state(1, dtype=np.uint64)[0]),
        sensor_seed=int(children["sensors"].generate_state(1, dtype=np.uint64)[0]),
        sections_seed=int(children["sections"].generate_state(1, dtype=np.uint64)[0]),
        **{k: (float(v) if not isinstance(v, str) else v) for k, v in prog.items()},
    )
