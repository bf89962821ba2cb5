"""rj90 dynamics: Level 1 modes, and 100 s of doublets in turbulence in every configuration."""

from __future__ import annotations

import pytest

from aoa_vs.flightgen.characterise import (
    LEVEL1,
    fly_doublets,
    lateral_modes,
    longitudinal_modes,
)
from aoa_vs.flightgen.conditions import slowest_kcas

from .conftest import mid_condition

REGIMES = ("landing", "takeoff", "clean")


@pytest.mark.parametrize("regime", REGIMES)
def test_longitudinal_modes_are_level_1(rj90, regime: str) -> None:
    lv = LEVEL1[regime]
    m = longitudinal_modes(rj90, regime, mid_condition(rj90, regime))
    sp, ph = m["short_period"], m["phugoid"]
    assert len(sp.eigenvalues) == 2 and sp.eigenvalues[0].imag != 0
    assert lv["sp_zeta"][0] <= sp.zeta <= lv["sp_zeta"][1]
    assert lv["cap"][0] <= m["cap"] <= lv["cap"][1]
    assert 0.7 < sp.omega_rad_s < 3.0
    assert ph.zeta >= lv["ph_zeta_min"]
    assert 30.0 < ph.period_s < 120.0


@pytest.mark.parametrize("regime", REGIMES)
def test_lateral_modes_are_level_1(rj90, regime: str) -> None:
    lv = LEVEL1[regime]
    m = lateral_modes(rj90, regime, mid_condition(rj90, regime))
    dr = m["dutch_roll"]
    assert dr.zeta >= lv["dr_zeta_min"]
    assert dr.omega_rad_s >= lv["dr_omega_min"]
    assert dr.zeta * dr.omega_rad_s >= lv["dr_zeta_omega_min"]
    assert m["roll"].time_constant_s <= lv["roll_tau_max_s"]
    spiral = m["spiral"].eigenvalues[0].real
    assert spiral <= 0 or 0.693 / spiral >= lv["spiral_t2_min_s"]


@pytest.mark.parametrize("turbulence", ["light", "moderate"])
@pytest.mark.parametrize("regime", REGIMES)
def test_doublets_in_turbulence_stay_controlled(rj90, regime: str, turbulence: str) -> None:
    r = rj90.regime(regime)
    d = fly_doublets(rj90, regime, mid_condition(rj90, regime, altitude_ft=r.altitude_ft.hi),
                     turbulence, seed=3)
    assert d.controlled, d.reason
    assert d.finite
    assert d.stabilizer_span_deg > 0.02  # auto-trim moves the stabilizer within the flight
    assert d.alpha_max_deg - d.alpha_min_deg > 1.0  # the doublets and gusts did excite AoA


def test_heavy_fore_cg_slow_approach_in_moderate_turbulence(rj90) -> None:
    r = rj90.regime("landing")
    cond = mid_condition(rj90, "landing", gross_weight_lbs=r.gross_weight_lbs.hi,
                         cg_pct_mac=r.cg_pct_mac.lo,
                         kcas=slowest_kcas(r, r.gross_weight_lbs.hi),  # VREF of the weight
                         altitude_ft=r.altitude_ft.hi)
    d = fly_doublets(rj90, "landing", cond, "moderate", seed=11)
    assert d.controlled, d.reason


def test_light_fast_approach_reaches_negative_aoa_safely(rj90) -> None:
    r = rj90.regime("landing")
    cond = mid_condition(rj90, "landing", gross_weight_lbs=r.gross_weight_lbs.lo,
                         kcas=r.kcas.hi, altitude_ft=r.altitude_ft.hi)
    d = fly_doublets(rj90, "landing", cond, "light", seed=5)
    assert d.controlled, d.reason
    # 160 KCAS light is VREF + 45 kt: the approach AoA (-0.5 deg trimmed) goes negative,
    # where the lift model is linear to -12 deg
    assert d.alpha_min_deg < -2.5


def test_severe_turbulence_approach_stays_controlled(rj90) -> None:
    cond = mid_condition(rj90, "landing", altitude_ft=rj90.regime("landing").altitude_ft.hi)
    d = fly_doublets(rj90, "landing", cond, "severe", seed=1)
    assert d.controlled, d.reason
    assert d.alpha_max_deg - d.alpha_min_deg > 8.0  # severe gusts: much wider AoA excursions


@pytest.mark.parametrize("regime", REGIMES)
def test_short_period_level_1_at_the_aft_cg_limit(rj90, regime: str) -> None:
    # the least stable corner: aft CG, light weight (lowest static margin and CAP)
    r = rj90.regime(regime)
    cond = mid_condition(rj90, regime, cg_pct_mac=r.cg_pct_mac.hi,
                         gross_weight_lbs=r.gross_weight_lbs.lo)
    m = longitudinal_modes(rj90, regime, cond)
    lv = LEVEL1[regime]
    assert lv["cap"][0] <= m["cap"] <= lv["cap"][1]
    assert lv["sp_zeta"][0] <= m["short_period"].zeta <= lv["sp_zeta"][1]
