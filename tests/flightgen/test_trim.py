"""Trim on real JSBSim: mass set-up, trimmed state, clean failures, turbulence left off."""

from __future__ import annotations

import math

import pytest

from aoa_vs.errors import ConfigError, TrimError
from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.trim import Condition, new_fdm, trim_flight


@pytest.fixture(scope="module")
def fokker100():
    return load_airframe("fokker100")


def test_new_fdm_runs_engines_at_the_requested_rate(fokker100) -> None:
    fdm = new_fdm(fokker100, 120.0)
    assert fdm.get_delta_t() == pytest.approx(1 / 120)
    fdm.run_ic()
    assert fdm["propulsion/engine[0]/set-running"] == 1
    assert fdm["atmosphere/turb-type"] == 0


@pytest.mark.parametrize("regime", ["landing", "takeoff", "clean"])
def test_trim_sets_mass_and_holds_the_condition(fokker100, regime: str) -> None:
    reg = fokker100.regime(regime)
    cond = Condition(gross_weight_lbs=reg.gross_weight_lbs.hi, cg_pct_mac=22.0,
                     altitude_ft=reg.altitude_ft.lo, kcas=reg.kcas.lo)
    tr = trim_flight(fokker100, regime, cond, 100.0)
    assert tr.gross_weight_lbs == pytest.approx(cond.gross_weight_lbs, abs=1.0)
    assert tr.cg_pct_mac == pytest.approx(22.0, abs=0.05)
    assert tr.kcas == pytest.approx(cond.kcas, abs=0.5)
    assert tr.gamma_deg == pytest.approx(reg.gamma_deg, abs=0.1)
    assert 0.0 < tr.alpha_deg < reg.limits.max_alpha_deg
    assert 0.0 < tr.throttle_norm < 1.0
    assert tr.fdm[fokker100.properties.flap_pos] == pytest.approx(reg.flap_deg, abs=0.01)
    assert tr.fdm["atmosphere/turb-type"] == 0
    # the live instance flies on from the trim: 2 s later the AoA has barely moved
    for _ in range(200):
        tr.fdm.run()
    assert tr.fdm["aero/alpha-deg"] == pytest.approx(tr.alpha_deg, abs=0.3)


def test_heavier_and_slower_trims_at_higher_aoa(fokker100) -> None:
    light = trim_flight(fokker100, "clean", Condition(75000, 20, 10000, 280), 100)
    heavy = trim_flight(fokker100, "clean", Condition(90000, 20, 10000, 280), 100)
    slow = trim_flight(fokker100, "clean", Condition(75000, 20, 10000, 230), 100)
    assert heavy.alpha_deg > light.alpha_deg
    assert slow.alpha_deg > light.alpha_deg
    # fore CG needs more nose-up (negative) pitch control
    fore = trim_flight(fokker100, "clean", Condition(75000, 12, 10000, 280), 100)
    assert fore.stabilizer_deg < light.stabilizer_deg


def test_wind_and_isa_deviation_keep_the_calibrated_speed(fokker100) -> None:
    tr = trim_flight(fokker100, "clean", Condition(80000, 20, 15000, 260, isa_dev_degc=15,
                                                   wind_north_fps=-40.0, wind_east_fps=25.0), 100)
    std = trim_flight(fokker100, "clean", Condition(80000, 20, 15000, 260), 100)
    assert tr.kcas == pytest.approx(260, abs=0.5)
    assert tr.tas_kt > std.tas_kt  # warmer air, same CAS -> faster TAS
    assert tr.fdm["atmosphere/total-wind-north-fps"] == pytest.approx(-40.0)
    assert tr.fdm["atmosphere/total-wind-east-fps"] == pytest.approx(25.0)
    assert tr.alpha_deg == pytest.approx(std.alpha_deg, abs=0.5)
    assert tr.fdm["aero/beta-deg"] == pytest.approx(0.0, abs=1e-6)


def test_too_slow_fails_cleanly(fokker100) -> None:
    with pytest.raises(TrimError, match=r"fokker100 landing at 85000 lbs.*80.0 KCAS"):
        trim_flight(fokker100, "landing", Condition(85000, 20, 1500, 80), 100)


def test_post_stall_root_is_rejected(fokker100) -> None:
    # flaps 25, light and fast: the lift CL(AoA 0) gives is already too much and the stock
    # table is flat below 0, so JSBSim finds the post-stall root at AoA ~16 deg
    with pytest.raises(TrimError, match="AoA 1[4-8].* deg outside"):
        trim_flight(fokker100, "landing", Condition(72000, 20, 1500, 175), 100)


def test_above_limit_speed_fails_before_simulating(fokker100) -> None:
    with pytest.raises(TrimError, match="above the limit speed 180"):
        trim_flight(fokker100, "landing", Condition(80000, 20, 1500, 200), 100)


def test_infeasible_mass_is_a_config_error(fokker100) -> None:
    with pytest.raises(ConfigError, match="below empty weight"):
        trim_flight(fokker100, "clean", Condition(50000, 20, 10000, 250), 100)
    with pytest.raises(ConfigError, match="payload_x_range_in"):
        trim_flight(fokker100, "clean", Condition(66000, 80, 10000, 250), 100)


def test_non_finite_condition_is_a_config_error(fokker100) -> None:
    with pytest.raises(ConfigError, match="non-finite"):
        trim_flight(fokker100, "clean", Condition(80000, math.nan, 10000, 250), 100)


def test_same_condition_same_trim(fokker100) -> None:
    a = trim_flight(fokker100, "takeoff", Condition(85000, 25, 3000, 175), 100)
    b = trim_flight(fokker100, "takeoff", Condition(85000, 25, 3000, 175), 100)
    assert a == b  # the dataclass equality ignores the live instance
