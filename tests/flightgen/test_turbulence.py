from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.conditions import draw_flight
from aoa_vs.flightgen.flight import fly
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.flightgen.turbulence import dryden_sigmas


def test_dryden_sigmas_known_values():
    # Low altitude: sigma_w = 0.1 W20, sigma_u = sigma_w / (0.177 + 0.000823 h)^0.4.
    su, sv, sw = dryden_sigmas(300.0, 25.0, 3)
    assert np.isclose(sw, 2.5) and np.isclose(su, 2.5 / (0.177 + 0.000823 * 300) ** 0.4)
    assert np.isclose(su, 3.52, atol=0.01) and su == sv
    # High altitude: the MIL-F-8785C probability-of-exceedance table, linear in altitude.
    assert np.allclose(dryden_sigmas(7500.0, 50.0, 4), 10.1)
    assert np.allclose(dryden_sigmas(10000.0, 25.0, 3), 6.7 + (4.6 - 6.7) / 3)
    # Blend between 1000 and 2000 ft.
    lo, hi = dryden_sigmas(1000.0, 25.0, 3)[2], dryden_sigmas(2000.0, 25.0, 3)[2]
    assert np.isclose(dryden_sigmas(1500.0, 25.0, 3)[2], (lo + hi) / 2)
    assert dryden_sigmas(5000.0, 0.0, 0) == (0.0, 0.0, 0.0)


def _scenario(tmp_path, level: str, altitude: float):
    p = tmp_path / f"turb-{level}.toml"
    p.write_text(f"""
aircraft = "rj90"
regime = "clean"
seed = 3
[configuration]
gamma_deg = 0.0
[simulation]
settle_s = 5.0
[splits.validation]
flights = 4
duration_s = 150.0
[conditions]
altitude_ft = [{altitude}, {altitude}]
kcas = [225, 235]
wind_speed_kt = [0, 0]
[turbulence]
level = "{level}"
""")
    return load_scenario(p)


@pytest.mark.parametrize("level, altitude", [("light", 800.0), ("severe", 800.0),
                                             ("moderate", 10000.0)])
def test_flown_turbulence_matches_milspec(tmp_path, level, altitude):
    sc = _scenario(tmp_path, level, altitude)
    af = load_airframe(sc.aircraft)
    reg = af.regime(sc.regime)
    parts = []
    for i in range(4):
        res = fly(sc, af, draw_flight(sc, reg, "validation", i), 150.0, f"t{i}")
        assert res.ok, res.reason
        parts.append(res.frame)
    su, sv, sw = dryden_sigmas(altitude, sc.turbulence.windspeed_at_20ft_fps,
                               sc.turbulence.severity)
    # No mean wind: the u axis is north, v east, w down.
    # 4 x 150 s gives the sigmas to a few percent; JSBSim's u/v come out ~8 % low everywhere
    # (w within 2-8 %), hence the tolerances. A wrong level or W20 is off by 35 % or more.
    # Below 1000 ft the sigmas hold only there: samples a flight flew above it (the
    # attitude-hold pilot lets the aircraft climb a few hundred feet) are left out.
    parts = [f[f["altitude_true_ft"] < 1000.0] if altitude < 1000.0 else f for f in parts]
    for col, sigma, tol in (("turb_north_fps", su, 0.15), ("turb_east_fps", sv, 0.15),
                            ("turb_down_fps", sw, 0.10)):
        measured = np.sqrt(np.mean([np.var(f[col]) for f in parts]))
        assert measured == pytest.approx(sigma, rel=tol), col
