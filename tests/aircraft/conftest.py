"""Fixtures for the aircraft flight-worthiness tests."""

from __future__ import annotations

import pytest

from aoa_vs.flightgen.airframe import Airframe, load_airframe
from aoa_vs.flightgen.trim import Condition


@pytest.fixture(scope="session")
def rj90() -> Airframe:
    return load_airframe("rj90")


def mid_condition(af: Airframe, regime: str, **kw: float) -> Condition:
    """The middle of a regime's envelope (weight, CG, altitude, speed)."""
    r = af.regime(regime)
    vals = {"gross_weight_lbs": (r.gross_weight_lbs.lo + r.gross_weight_lbs.hi) / 2,
            "cg_pct_mac": (r.cg_pct_mac.lo + r.cg_pct_mac.hi) / 2,
            "altitude_ft": (r.altitude_ft.lo + r.altitude_ft.hi) / 2,
            "kcas": (r.kcas.lo + r.kcas.hi) / 2}
    vals.update(kw)
    return Condition(**vals)
