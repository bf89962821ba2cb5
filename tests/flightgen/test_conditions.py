from __future__ import annotations

import dataclasses

import numpy as np

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.conditions import draw_flight, flight_seed_sequence, jsbsim_seed
from aoa_vs.flightgen.scenario import load_scenario

from .scenarios import write_scenario


def _setup(tmp_path, **kw):
    sc = load_scenario(write_scenario(tmp_path, **kw))
    return sc, load_airframe(sc.aircraft).regime(sc.regime)


def test_draw_depends_on_seed_split_index_attempt_only(tmp_path):
    sc, reg = _setup(tmp_path)
    bigger = dataclasses.replace(sc, splits={k: dataclasses.replace(v, flights=50)
                                             for k, v in sc.splits.items()})
    a = draw_flight(sc, reg, "estimation", 1)
    assert a == draw_flight(bigger, reg, "estimation", 1)
    others = [draw_flight(sc, reg, "estimation", 2), draw_flight(sc, reg, "structure", 1),
              draw_flight(sc, reg, "estimation", 1, attempt=1),
              draw_flight(dataclasses.replace(sc, seed=sc.seed + 1), reg, "estimation", 1)]
    for b in others:
        assert b.gross_weight_lbs != a.gross_weight_lbs
        assert b.turbulence_seed != a.turbulence_seed


def test_draws_lie_in_scenario_ranges_else_regime_ranges(tmp_path):
    sc, reg = _setup(tmp_path)
    draws = [draw_flight(sc, reg, "validation", i) for i in range(200)]
    kcas = np.array([d.kcas for d in draws])
    alt = np.array([d.altitude_ft for d in draws])
    assert kcas.min() >= 160 and kcas.max() <= 180 and np.ptp(kcas) > 15
    assert alt.min() >= reg.altitude_ft.lo and alt.max() <= reg.altitude_ft.hi
    assert all(0 <= d.wind_from_deg <= 360 for d in draws)


def test_wind_from_direction_convention(tmp_path):
    sc, reg = _setup(tmp_path)
    d = dataclasses.replace(draw_flight(sc, reg, "structure", 0), wind_speed_kt=10.0,
                            wind_from_deg=90.0)
    # A wind from the east blows towards the west.
    assert abs(d.wind_north_fps) < 1e-9 and np.isclose(d.wind_east_fps, -16.878, atol=1e-3)


def test_jsbsim_seeds_never_zero_or_one():
    seeds = {jsbsim_seed(flight_seed_sequence(0, "structure", i, 0)) for i in range(2000)}
    assert min(seeds) >= 2 and max(seeds) < 2**31 - 1 and len(seeds) == 2000
