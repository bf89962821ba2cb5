"""rj90 trims over each regime's envelope with plausible surfaces, and fails cleanly outside."""

from __future__ import annotations

import itertools

import pytest

from aoa_vs.errors import TrimError
from aoa_vs.flightgen.trim import Condition, trim_flight

REGIMES = ("landing", "takeoff", "clean")


@pytest.mark.parametrize("regime", REGIMES)
def test_trims_at_every_envelope_corner(rj90, regime: str) -> None:
    r = rj90.regime(regime)
    corners = itertools.product((r.gross_weight_lbs.lo, r.gross_weight_lbs.hi),
                                (r.cg_pct_mac.lo, r.cg_pct_mac.hi), (r.kcas.lo, r.kcas.hi))
    alphas = {}
    for w, cg, v in corners:
        tr = trim_flight(rj90, regime, Condition(w, cg, r.altitude_ft.lo, v), 100.0)
        alphas[(w, cg, v)] = tr.alpha_deg
        # AoA: inside the regime's limits with >= 6 deg to the stall-warning AoA
        assert r.limits.min_alpha_deg + 4 < tr.alpha_deg < r.limits.max_alpha_deg - 3
        # trimmed by the stabilizer with authority to spare, elevator unloaded
        assert -11.0 < tr.stabilizer_deg < 3.0
        assert tr.elevator_deg == pytest.approx(0.0, abs=0.01)
        assert 0.05 < tr.throttle_norm < 0.95
        assert tr.gamma_deg == pytest.approx(r.gamma_deg, abs=0.05)
    lo_w, hi_w = r.gross_weight_lbs.lo, r.gross_weight_lbs.hi
    for cg, v in itertools.product((r.cg_pct_mac.lo, r.cg_pct_mac.hi), (r.kcas.lo, r.kcas.hi)):
        assert alphas[(hi_w, cg, v)] > alphas[(lo_w, cg, v)]
        assert alphas[(hi_w, cg, r.kcas.lo)] > alphas[(hi_w, cg, r.kcas.hi)]


def test_fore_cg_needs_more_nose_up_stabilizer(rj90) -> None:
    fore = trim_flight(rj90, "landing", Condition(66000, 12, 2500, 140), 100.0)
    aft = trim_flight(rj90, "landing", Condition(66000, 35, 2500, 140), 100.0)
    assert fore.stabilizer_deg < aft.stabilizer_deg - 3.0


def test_below_stall_speed_fails_cleanly(rj90) -> None:
    # heavy landing configuration, 1-g stall near 102 KCAS
    with pytest.raises(TrimError, match=r"rj90 landing at 74000 lbs.*95.0 KCAS"):
        trim_flight(rj90, "landing", Condition(74000, 25, 2500, 95), 100.0)


def test_above_flap_limit_speed_fails_cleanly(rj90) -> None:
    with pytest.raises(TrimError, match="above the limit speed 165"):
        trim_flight(rj90, "landing", Condition(66000, 25, 2500, 175), 100.0)


def test_stabilizer_authority_runs_out_cleanly(rj90) -> None:
    # far forward of the certified CG, slow: the stabilizer cannot trim it
    with pytest.raises(TrimError, match="trim failed for rj90 landing"):
        trim_flight(rj90, "landing", Condition(74000, -8, 2500, 122), 100.0)
