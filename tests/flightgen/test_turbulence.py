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


# --- gust spectra against MIL-F-8785C (Dryden) and the gust axes -------------------------

SPECTRA_S = 240.0
#: Bands well above the Dryden corners (V/L ~ 0.04 Hz at 10,000 ft) and below the aliasing of
#: the 100 Hz turbulence into the 50 Hz log.
BANDS_HZ = ((0.5, 2.0), (2.0, 5.0))
NPERSEG = 512


def _spectra_flight(tmp_path, model: str):
    p = tmp_path / f"spectra-{model}.toml"
    # An east wind: with JSBSim's own axes the along-path gust would get the lateral spectrum.
    p.write_text(f"""
aircraft = "rj90"
regime = "clean"
seed = 7
[configuration]
gamma_deg = 0.0
[simulation]
settle_s = 10.0
[splits.validation]
flights = 1
duration_s = {SPECTRA_S}
[conditions]
altitude_ft = [10000, 10000]
kcas = [240, 250]
wind_speed_kt = [20, 20]
wind_from_deg = [90, 90]
[turbulence]
level = "light"
model = "{model}"
[pilot]
manoeuvres = ["doublet"]
stick_norm = [0.0, 0.0]
wheel_norm = [0.0, 0.0]
pedal_norm = [0.0, 0.0]
""")
    sc = load_scenario(p)
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(sc.regime), "validation", 0), SPECTRA_S, "s0")
    assert res.ok, res.reason
    return sc, res.frame


def _band_ratios(sc, f) -> tuple[dict[str, list[float]], float]:
    """Measured / MIL-F-8785C band-mean PSD per body-axis component, and the tolerance."""
    from scipy import signal

    from aoa_vs.flightgen.turbulence import dryden_psd, dryden_scales

    psi = np.radians(f["psi_true_deg"].to_numpy())
    n, e, d = (f[c].to_numpy() for c in ("turb_north_fps", "turb_east_fps", "turb_down_fps"))
    comp = {"u": n * np.cos(psi) + e * np.sin(psi), "v": -n * np.sin(psi) + e * np.cos(psi),
            "w": d}
    v = float(f["tas_true_kt"].mean()) * 1.6878098571
    h = float(f["altitude_true_ft"].mean())
    sig = dryden_sigmas(h, sc.turbulence.windspeed_at_20ft_fps, sc.turbulence.severity)
    scale = dryden_scales(h)
    out = {}
    for j, c in enumerate("uvw"):
        fr, pxx = signal.welch(comp[c], fs=50.0, nperseg=NPERSEG)
        th = dryden_psd(fr, sig[j], scale[j], v, c)
        out[c] = [pxx[(fr >= a) & (fr < b)].mean() / th[(fr >= a) & (fr < b)].mean()
                  for a, b in BANDS_HZ]
    # Record-length tolerance: a Welch estimate (Hann, 50 % overlap, K segments) has a relative
    # variance of 1.06 / K per bin; neighbouring bins are correlated, so a band of B bins counts
    # as B / 2 independent ones. Three standard errors of the narrowest band.
    k = (len(f) - NPERSEG) // (NPERSEG // 2) + 1
    b = min(int((hi - lo) * NPERSEG / 50.0) for lo, hi in BANDS_HZ)
    return out, 3.0 * np.sqrt(1.06 / (k * b / 2))


def test_tustin_gusts_have_the_dryden_spectra_along_the_flight_path(tmp_path):
    sc, f = _spectra_flight(tmp_path, "tustin")
    ratios, tol = _band_ratios(sc, f)
    assert tol < 0.2
    for c, r in ratios.items():
        assert np.all(np.abs(np.array(r) - 1.0) < tol), (c, r, tol)


def test_milspec_v_and_w_carry_too_much_high_frequency_power(tmp_path):
    """Why the default is Tustin: turb-type 3 shapes v and w with first-order filters."""
    sc, f = _spectra_flight(tmp_path, "milspec")
    ratios, tol = _band_ratios(sc, f)
    assert np.all(np.abs(np.array(ratios["u"]) - 1.0) < tol)  # u is first order in both
    for c in "vw":
        assert np.all(np.array(ratios[c]) > 1.0 + tol), (c, ratios[c], tol)


def test_flight_path_axes_follow_the_heading_with_the_pitch_gust_sign_of_the_spec():
    import math

    from aoa_vs.flightgen.scenario import TurbulenceSpec
    from aoa_vs.flightgen.trim import Condition, trim_flight
    from aoa_vs.flightgen.turbulence import align_axes, enable_turbulence

    af = load_airframe("rj90")
    tr = trim_flight(af, "takeoff", Condition(70000, 25, 3000, 170, wind_east_fps=-20.0), 100)
    fdm = tr.fdm
    before = [fdm[f"atmosphere/total-wind-{a}-fps"] for a in ("north", "east", "down")]
    enable_turbulence(fdm, TurbulenceSpec(model="tustin"), seed=1234)
    node = fdm.get_property_manager().get_node("atmosphere/psiw-rad", False)
    qt, wd = [], []
    for k in range(3000):
        if k % 2 == 0:
            align_axes(node.set_double_value, fdm["attitude/psi-deg"])
            assert node.get_double_value() == pytest.approx(
                (math.pi - math.radians(fdm["attitude/psi-deg"])) % (2 * math.pi))
        fdm.run()
        qt.append(fdm["atmosphere/q-turb-rad_sec"])
        wd.append(fdm["atmosphere/turb-down-fps"])
    # The mean wind moved into the steady gust vector: the same total wind as trimmed.
    mean = [fdm[f"atmosphere/gust-{a}-fps"] + fdm[f"atmosphere/wind-{a}-fps"]
            for a in ("north", "east", "down")]
    assert np.allclose(mean, before, atol=1e-6)
    # Pitch-gust rate on the pitch axis with q_turb = -dw_g/dx (aerodynamic q = q + dw_g/dx).
    r = np.corrcoef(np.array(qt)[1:], np.diff(wd))[0, 1]
    assert r < -0.05
