"""rj90 trims over each regime's envelope with plausible surfaces, and fails cleanly outside."""

from __future__ import annotations

import itertools

import pytest

from aoa_vs.errors import TrimError
from aoa_vs.flightgen.conditions import (
    VREF_FACTOR,
    cas_from_mach,
    cruise_ceiling_ft,
    cruise_mach_limits,
    pressure_psf,
    slowest_kcas,
    stall_speed_kcas,
)
from aoa_vs.flightgen.trim import Condition, trim_flight

REGIMES = ("landing", "takeoff", "clean")


@pytest.mark.parametrize("regime", REGIMES)
def test_trims_at_every_envelope_corner(rj90, regime: str) -> None:
    # the slowest corner of a weight is the slowest speed flown at it (VREF, V2)
    r = rj90.regime(regime)
    corners = itertools.product((r.gross_weight_lbs.lo, r.gross_weight_lbs.hi),
                                (r.cg_pct_mac.lo, r.cg_pct_mac.hi), ("slow", "fast"))
    alphas = {}
    for w, cg, s in corners:
        v = slowest_kcas(r, w) if s == "slow" else r.kcas.hi
        tr = trim_flight(rj90, regime, Condition(w, cg, r.altitude_ft.lo, v), 100.0)
        alphas[(w, cg, s)] = tr.alpha_deg
        # AoA: inside the regime's limits with room to manoeuvre: at the slowest speed (V2 =
        # 1.13 VS1g) the aircraft trims at 1 / 1.13^2 = 0.78 CLmax, 0.12 CLmax (about 3 deg)
        # below the 0.906 CLmax limit
        assert r.limits.min_alpha_deg + 4 < tr.alpha_deg < r.limits.max_alpha_deg - 2.5
        # trimmed by the stabilizer with authority to spare, elevator unloaded
        assert -11.0 < tr.stabilizer_deg < 3.0
        assert tr.elevator_deg == pytest.approx(0.0, abs=0.01)
        assert 0.05 < tr.throttle_norm < 0.95
        assert tr.gamma_deg == pytest.approx(r.gamma_deg, abs=0.05)
    lo_w, hi_w = r.gross_weight_lbs.lo, r.gross_weight_lbs.hi
    for cg in (r.cg_pct_mac.lo, r.cg_pct_mac.hi):
        assert alphas[(hi_w, cg, "fast")] > alphas[(lo_w, cg, "fast")]
        assert alphas[(hi_w, cg, "slow")] > alphas[(hi_w, cg, "fast")]


def test_trims_at_the_cruise_corners(rj90) -> None:
    """FL250 at the fastest Mach (VMO - 15 kt, M 0.80) and the weight's ceiling at the
    slowest (CL 0.60), light/heavy x fore/aft CG: trimmed with margins, Mach as drawn."""
    r = rj90.regime("clean")
    band = r.cruise
    for w, cg in itertools.product((r.gross_weight_lbs.lo, r.gross_weight_lbs.hi),
                                   (r.cg_pct_mac.lo, r.cg_pct_mac.hi)):
        top = cruise_ceiling_ft(band, r, w, 0.0)
        assert top == band.altitude_ft.hi or band.altitude_ft.lo < top
        for h, i in ((band.altitude_ft.lo, 1), (top, 0)):
            mach = cruise_mach_limits(band, r, w, h, 0.0)[i]
            kcas = cas_from_mach(mach, pressure_psf(h))
            tr = trim_flight(rj90, "clean", Condition(w, cg, h, kcas), 100.0)
            assert tr.fdm["velocities/mach"] == pytest.approx(mach, abs=0.002)
            assert -1.0 < tr.alpha_deg < 4.0
            assert -11.0 < tr.stabilizer_deg < 0.0
            assert 0.3 < tr.throttle_norm < 0.95
            assert w / (tr.fdm["aero/qbar-psf"] * 783.0) <= band.max_cl + 0.005


@pytest.mark.parametrize("additive_kt", [5.0, 10.0, 15.0])
def test_approach_aoa_at_crew_speeds_is_what_jets_fly(rj90, additive_kt: float) -> None:
    """VREF + 5..15 kt: AoA +2.8..+6 deg over weights and CGs (real jets +3..+6 deg)."""
    r = rj90.regime("landing")
    for w, cg in itertools.product((r.gross_weight_lbs.lo, r.gross_weight_lbs.hi),
                                   (r.cg_pct_mac.lo, r.cg_pct_mac.hi)):
        v = VREF_FACTOR * stall_speed_kcas(783.0, w, r.cl_max) + additive_kt
        tr = trim_flight(rj90, "landing", Condition(w, cg, 2500.0, v), 100.0)
        assert 2.7 < tr.alpha_deg < 6.0
        assert tr.theta_deg > -0.5  # not nose down on the glide path


def test_fore_cg_needs_more_nose_up_stabilizer(rj90) -> None:
    fore = trim_flight(rj90, "landing", Condition(66000, 12, 2500, 140), 100.0)
    aft = trim_flight(rj90, "landing", Condition(66000, 35, 2500, 140), 100.0)
    assert fore.stabilizer_deg < aft.stabilizer_deg - 3.0


def test_below_stall_speed_fails_cleanly(rj90) -> None:
    # heavy landing configuration, 1-g stall near 105 KCAS
    with pytest.raises(TrimError, match=r"rj90 landing at 74000 lbs.*95.0 KCAS"):
        trim_flight(rj90, "landing", Condition(74000, 25, 2500, 95), 100.0)


def test_above_flap_limit_speed_fails_cleanly(rj90) -> None:
    with pytest.raises(TrimError, match="above the limit speed 165"):
        trim_flight(rj90, "landing", Condition(66000, 25, 2500, 175), 100.0)


def test_stabilizer_authority_runs_out_cleanly(rj90) -> None:
    # far forward of the certified CG, slow: the stabilizer cannot trim it
    with pytest.raises(TrimError, match="trim failed for rj90 landing"):
        trim_flight(rj90, "landing", Condition(74000, -8, 2500, 122), 100.0)
