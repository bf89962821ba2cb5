"""The stock fokker100's lift table and the envelope its description and scenarios fly.

JSBSim's fokker100 gives lift as one table of AoA whose first breakpoint is 0 rad: below it
JSBSim holds the end value, so CL does not change with AoA and no lift signal (W nz / qbar)
can tell -3 deg from 0 deg. Flights that went there gave the virtual sensor its 4-8 deg error
peaks (docs/aircraft.md, "The fokker100's flat lift below AoA 0"). These tests pin the trap on
real JSBSim and check that the description and the shipped scenarios keep clear of it (and of
the stall, where CL falls again).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from aoa_vs.errors import TrimError
from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.characterise import lift_curve
from aoa_vs.flightgen.conditions import condition_ranges, crew_speed, programme
from aoa_vs.flightgen.flight import effective_airframe, effective_regime
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.flightgen.trim import Condition, trim_flight
from aoa_vs.resources import scenario_path

REGIMES = ("landing", "takeoff", "clean")
#: Trim AoA kept above the limit at every corner of a scenario's draws: the manoeuvres and
#: light turbulence of the shipped scenarios take the AoA 3 deg (median flight; 4 deg at the
#: 90th percentile) below trim, measured on the development seed k = 1 (docs/aircraft.md); the
#: limit check filters the AoA over 0.5 s, so the corner needs 2 deg and the flight check
#: rejects the rest.
TRIM_MARGIN_DEG = 2.0
#: The model's lift table starts here (aero/coefficient/CLflaps, first AoA breakpoint 0 rad).
FLAT_BELOW_DEG = 0.0
#: "Rising": a fifth of the model's attached-flow lift slope (0.09 per deg).
MIN_SLOPE_PER_DEG = 0.02


@pytest.fixture(scope="module")
def fokker100():
    return load_airframe("fokker100")


def _mid(reg) -> Condition:
    return Condition(gross_weight_lbs=0.5 * (reg.gross_weight_lbs.lo + reg.gross_weight_lbs.hi),
                     cg_pct_mac=0.5 * (reg.cg_pct_mac.lo + reg.cg_pct_mac.hi),
                     altitude_ft=reg.altitude_ft.lo, kcas=reg.kcas.hi)


def test_the_stock_lift_table_is_flat_below_aoa_zero(fokker100) -> None:
    """The trap itself, measured: CL(-4 deg) == CL(0), then the usual ~0.09 per deg."""
    reg = fokker100.regime("clean")
    edge = FLAT_BELOW_DEG
    lc = lift_curve(fokker100, "clean", _mid(reg), edge + np.array([-4.0, -2.0, 0.0, 2.0, 4.0]),
                    mach=0.3)
    assert lc.cl[0] == pytest.approx(lc.cl[2], abs=2e-3)
    assert lc.cl[1] == pytest.approx(lc.cl[2], abs=2e-3)
    assert (lc.cl[4] - lc.cl[2]) / 4.0 == pytest.approx(0.09, abs=0.01)


@pytest.mark.parametrize("regime", REGIMES)
def test_aoa_limits_lie_on_the_rising_part_of_the_lift_curve(fokker100, regime: str) -> None:
    """Between the regime's AoA limits CL rises strictly: below AoA 0 it is flat, above the
    CL peak (12 deg with flaps, 14 deg clean) it falls; either makes AoA unobservable."""
    reg = fokker100.regime(regime)
    lim = reg.limits
    alphas = np.arange(lim.min_alpha_deg, lim.max_alpha_deg + 1e-9, 0.25)
    lc = lift_curve(fokker100, regime, _mid(reg), alphas, mach=0.25)
    slope = np.diff(lc.cl) / np.diff(alphas)
    flat = alphas[1:][slope < MIN_SLOPE_PER_DEG]
    assert flat.size == 0, (f"{regime}: CL does not rise at AoA {flat.min():g}..{flat.max():g} "
                            f"deg inside the limits [{lim.min_alpha_deg:g}, "
                            f"{lim.max_alpha_deg:g}]")


def _corners(airframe, scenario):
    """The corners of a scenario's draws (weight x speed x altitude), each with the CGs to try:
    crew programmes fly the drawn weight's reference speed plus the lowest/highest additive."""
    reg = effective_regime(airframe, scenario)
    ranges = condition_ranges(scenario, reg)
    c = scenario.conditions
    cg_lo, cg_hi = ranges["cg_pct_mac"]
    cgs = (cg_hi, 0.5 * (cg_lo + cg_hi), cg_lo)
    for w, h in itertools.product(ranges["gross_weight_lbs"], ranges["altitude_ft"]):
        if programme(scenario, reg) == "crew" and reg.name != "clean":
            lo, hi = c.wind_additive_kt if reg.name == "landing" else c.climb_additive_kt
            speeds = [crew_speed(scenario, reg, w, 0.0, add, add)[0] for add in (lo, hi)]
        else:
            speeds = list(c.kcas if c.kcas is not None else (reg.kcas.lo, reg.kcas.hi))
        for v in speeds:
            yield [Condition(gross_weight_lbs=w, cg_pct_mac=cg, altitude_ft=h, kcas=v)
                   for cg in cgs]


def _first_trim(airframe, regime: str, conditions: list[Condition]):
    """The first of ``conditions`` JSBSim trims: its trim fails erratically for some CGs (the
    take-off at 16 % MAC fails at every speed, 12 % and 20 % trim), while the CG moves the trim
    AoA by less than 0.4 deg over the range."""
    errors = []
    for cond in conditions:
        try:
            return trim_flight(airframe, regime, cond, 100.0), cond
        except TrimError as exc:
            errors.append(str(exc))
    raise AssertionError("no CG of this corner trims: " + "; ".join(errors))


@pytest.mark.parametrize("regime", REGIMES)
def test_scenario_draws_trim_clear_of_the_flat_lift(fokker100, regime: str) -> None:
    """Every corner of scenarios/fokker100-<regime>.toml trims at least TRIM_MARGIN_DEG above
    the flat lift and inside the AoA limits (the old draws trimmed at 0.1-0.5 deg, on the edge
    of the flat part, and every landing flight went below it)."""
    scenario = load_scenario(scenario_path(f"fokker100-{regime}"))
    airframe = effective_airframe(fokker100, scenario)
    lim = effective_regime(fokker100, scenario).limits
    trimmed = []
    for conditions in _corners(fokker100, scenario):
        tr, cond = _first_trim(airframe, regime, conditions)
        trimmed.append((tr.alpha_deg, cond.describe()))
    low, where_low = min(trimmed)
    high, where_high = max(trimmed)
    floor = max(lim.min_alpha_deg, FLAT_BELOW_DEG)
    assert low >= floor + TRIM_MARGIN_DEG, f"trims at {low:.2f} deg at {where_low}"
    assert high <= lim.max_alpha_deg - TRIM_MARGIN_DEG, f"trims at {high:.2f} deg at {where_high}"
