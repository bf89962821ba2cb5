from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.campaign import check_scenarios, quiet_native_stdout
from aoa_vs.flightgen.conditions import (
    cas_from_mach,
    condition_ranges,
    draw_flight,
    flight_seed_sequence,
    jsbsim_seed,
    mach_from_cas,
    pressure_psf,
    programme,
)
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.flightgen.trim import new_fdm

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


# --- speed programmes and cruise draws -------------------------------------------------------

CREW = """
aircraft = "rj90"
regime = "{regime}"
seed = 7
[splits.validation]
flights = 1
duration_s = 10.0
[conditions]
{extra}
"""


def _crew(tmp_path, regime: str, extra: str = ""):
    p = tmp_path / f"{regime}.toml"
    p.write_text(CREW.format(regime=regime, extra=extra))
    sc = load_scenario(p)
    return sc, load_airframe(sc.aircraft).regime(regime)


def test_crew_approach_is_vref_of_the_weight_plus_the_wind_additive(tmp_path):
    sc, reg = _crew(tmp_path, "landing")
    assert sc.conditions.speed is None  # unset: crew, the default for the rj90
    assert programme(sc, reg) == "crew"
    draws = [draw_flight(sc, reg, "validation", i) for i in range(300)]
    for d in draws:
        vs = math.sqrt(2 * d.gross_weight_lbs / (0.0023769 * 783.0 * reg.cl_max)) / 1.6878098571
        add = min(15.0, max(5.0, 0.5 * max(d.headwind_kt, 0.0) + d.gust_kt))
        assert d.speed_ref_kcas == pytest.approx(1.23 * vs)
        assert d.kcas == pytest.approx(1.23 * vs + add)
        assert d.speed_additive_kt == pytest.approx(add)
        assert d.speed_programme == "crew"
    adds = np.array([d.speed_additive_kt for d in draws])
    assert adds.min() == 5.0 and adds.max() == 15.0 and 5.0 < np.median(adds) < 15.0
    # heavier flights fly faster: the speed follows the weight
    w = np.array([d.gross_weight_lbs for d in draws])
    ref = np.array([d.speed_ref_kcas for d in draws])
    assert np.all(np.diff(ref[np.argsort(w)]) > 0)


def test_crew_climb_out_is_v2_plus_10_to_20_kt(tmp_path):
    sc, reg = _crew(tmp_path, "takeoff")
    draws = [draw_flight(sc, reg, "estimation", i) for i in range(200)]
    adds = np.array([d.kcas - d.speed_ref_kcas for d in draws])
    assert adds.min() >= 10.0 and adds.max() <= 20.0 and np.ptp(adds) > 9.0
    d = draws[0]
    vs = math.sqrt(2 * d.gross_weight_lbs / (0.0023769 * 783.0 * reg.cl_max)) / 1.6878098571
    assert d.speed_ref_kcas == pytest.approx(1.13 * vs)


def test_uniform_programme_keeps_the_old_draws(tmp_path):
    """Same (seed, split, index, attempt): the first seven uniforms are the old ones."""
    sc, reg = _crew(tmp_path, "landing", 'speed = "uniform"\nkcas = [120, 140]')
    d = draw_flight(sc, reg, "validation", 3, attempt=1)
    root = flight_seed_sequence(sc.seed, "validation", 3, 1)
    u = np.random.default_rng(root.spawn(5)[0]).random(7)
    assert d.kcas == pytest.approx(120 + 20 * u[3])
    assert d.gross_weight_lbs == pytest.approx(reg.gross_weight_lbs.lo + u[0] * (
        reg.gross_weight_lbs.hi - reg.gross_weight_lbs.lo))
    assert d.speed_programme == "uniform" and d.speed_ref_kcas == 0.0


def test_cruise_draws_stay_inside_the_band_vmo_and_buffet_margin(tmp_path):
    sc, reg = _crew(tmp_path, "clean", "cruise_fraction = 0.5")
    draws = [draw_flight(sc, reg, "validation", i) for i in range(300)]
    cruise = [d for d in draws if d.band == "cruise"]
    low = [d for d in draws if d.band == "low"]
    assert 120 < len(cruise) < 180
    band = reg.cruise
    for d in cruise:
        p = pressure_psf(d.altitude_ft, d.isa_dev_degc)
        assert band.altitude_ft.lo <= d.altitude_ft <= band.altitude_ft.hi
        assert band.mach.lo - 1e-9 <= d.mach <= band.mach.hi + 1e-9
        assert d.kcas == pytest.approx(cas_from_mach(d.mach, p))
        assert d.kcas <= reg.limits.max_kcas - 15.0 + 1e-6
        assert d.gross_weight_lbs / (0.7 * p * d.mach**2 * 783.0) <= band.max_cl + 1e-6
    machs = np.array([d.mach for d in cruise])
    assert machs.min() < 0.65 and machs.max() > 0.77
    assert max(d.altitude_ft for d in cruise) > 37000
    for d in low:
        assert reg.kcas.lo <= d.kcas <= reg.kcas.hi and d.mach == 0.0
        assert reg.altitude_ft.lo <= d.altitude_ft <= reg.altitude_ft.hi
    # the flight loop's speed band covers both bands
    lo, hi = condition_ranges(sc, reg)["kcas"]
    assert lo <= min(d.kcas for d in draws) and hi >= max(d.kcas for d in draws)


@pytest.mark.parametrize("altitude_ft", [0.0, 5000.0, 25000.0, 36000.0, 39000.0, 41000.0])
@pytest.mark.parametrize("isa_dev_degc", [-15.0, 0.0, 15.0])
def test_atmosphere_and_mach_to_cas_match_jsbsim(altitude_ft, isa_dev_degc):
    af = load_airframe("rj90")
    with quiet_native_stdout():
        fdm = new_fdm(af, 100.0)
    fdm["ic/h-sl-ft"] = altitude_ft
    fdm["atmosphere/delta-T"] = 1.8 * isa_dev_degc
    fdm["ic/mach"] = 0.74
    fdm.run_ic()
    p = pressure_psf(altitude_ft, isa_dev_degc)
    assert p == pytest.approx(fdm["atmosphere/P-psf"], rel=2e-5)
    assert cas_from_mach(0.74, p) == pytest.approx(fdm["velocities/vc-kts"], abs=0.01)
    assert mach_from_cas(cas_from_mach(0.74, p), p) == pytest.approx(0.74, abs=1e-9)


@pytest.mark.parametrize("regime, extra, key, words", [
    ("landing", 'speed = "crew"\nkcas = [120, 140]', "conditions.kcas",
     "crew speeds follow the weight"),
    ("takeoff", 'speed = "crew"\nkcas = [150, 170]', "conditions.kcas",
     'needs speed = "uniform"'),
    ("landing", 'speed = "fast"', "conditions.speed", "not one of"),
    ("clean", "cruise_fraction = 1.5", "conditions.cruise_fraction", "out of range"),
    ("clean", "cruise_mach = [0.6, 0.7]", "conditions.cruise_mach", "cruise_fraction = 0"),
])
def test_bad_speed_programme_keys_are_named(tmp_path, regime, extra, key, words):
    p = tmp_path / "bad.toml"
    p.write_text(CREW.format(regime=regime, extra=extra))
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and f"'{key}'" in msg and words in msg


def test_programme_the_aircraft_cannot_fly_is_refused_before_any_flight(tmp_path):
    p = tmp_path / "f100.toml"
    p.write_text(CREW.format(regime="landing", extra='speed = "crew"').replace('"rj90"',
                                                                              '"737"'))
    sc = load_scenario(p)
    with pytest.raises(ConfigError, match=r"f100.toml.*'conditions.speed'.*cl_max"):
        check_scenarios([sc])
    p.write_text(CREW.format(regime="landing", extra="cruise_fraction = 0.5"))
    with pytest.raises(ConfigError, match=r"'conditions.cruise_fraction'.*no cruise band"):
        check_scenarios([load_scenario(p)])


def test_default_programme_follows_what_the_scenario_and_aircraft_give(tmp_path):
    sc, reg = _crew(tmp_path, "landing", "kcas = [125, 135]")  # its own range: those speeds
    assert programme(sc, reg) == "uniform"
    assert all(125 <= draw_flight(sc, reg, "structure", i).kcas <= 135 for i in range(20))
    p = tmp_path / "f100.toml"
    p.write_text(CREW.format(regime="landing", extra="").replace('"rj90"', '"737"'))
    sc = load_scenario(p)
    reg = load_airframe("737").regime("landing")
    assert programme(sc, reg) == "uniform"  # no stall data in the 737's description
    check_scenarios([sc])
