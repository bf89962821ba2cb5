"""Real JSBSim on short flights (the project aircraft rj90)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from aoa_vs.dataset import REQUIRED_COLUMNS, validate_frame
from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.chain import REALISTIC, Installation
from aoa_vs.flightgen.chain.bus import hold_indices
from aoa_vs.flightgen.conditions import draw_flight
from aoa_vs.flightgen.flight import (
    MEASURED,
    TAIL_S,
    effective_airframe,
    effective_regime,
    fly,
    measure_flight,
)
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.flightgen.sensors import DEFAULTS, first_order_lag, true_name
from aoa_vs.flightgen.trim import Condition, trim_flight

from .scenarios import write_scenario


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    d = tmp_path_factory.mktemp("flight")
    sc = load_scenario(write_scenario(d, duration=10.0))
    af = load_airframe(sc.aircraft)
    return sc, af, af.regime(sc.regime)


@pytest.fixture(scope="module")
def flown(setup):
    sc, af, reg = setup
    res = fly(sc, af, draw_flight(sc, reg, "estimation", 0), 10.0, "f0")
    assert res.ok, res.reason
    return res


def test_exact_50hz_samples_and_contract(flown):
    f = flown.frame
    assert list(f.columns[:10]) == list(REQUIRED_COLUMNS)
    assert len(f) == 501 and np.array_equal(f["time_s"].to_numpy(), np.arange(501) / 50.0)
    validate_frame(f, "f0", sample_rate_hz=50.0)
    for c in MEASURED:
        assert true_name(c) in f.columns
    # settle + log + the tail flown for the vane's gust look-ahead (realistic chain)
    assert flown.simulated_s == pytest.approx(12.0 + 0.02 + TAIL_S)
    # JSBSim's clock: sample k is at settle_s + k / 50 s exactly.
    assert flown.meta.extra["jsbsim_time_s"] == pytest.approx([2.0, 12.0], abs=1e-9)


@pytest.fixture(scope="module")
def flown_ideal(tmp_path_factory):
    d = tmp_path_factory.mktemp("ideal")
    sc = load_scenario(write_scenario(d, duration=10.0, extra=IDEAL_CHAIN))
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(sc.regime), "estimation", 0), 10.0, "f0")
    assert res.ok, res.reason
    return res


IDEAL_CHAIN = '\n[chain]\npreset = "ideal"\n'


@pytest.mark.parametrize(("column", "channel"), [
    ("az_g", "accel"), ("q_dps", "rate"), ("theta_deg", "attitude"), ("alpha_vane_deg", "vane"),
])
def test_sensor_errors_present_at_default_levels(flown_ideal, column, channel):
    """measured = lag(true) + per-flight bias + white noise, quantised: what is left after the
    lag of the true signal is the bias and white noise of the default figures (501 samples:
    the standard deviation is known to about 3 %)."""
    f = flown_ideal.frame
    spec = DEFAULTS[channel]
    rest = f[column].to_numpy() - first_order_lag(f[true_name(column)].to_numpy(), spec.lag_s,
                                                  50.0)
    expected = np.hypot(spec.noise_std, spec.resolution / np.sqrt(12.0))
    assert np.std(rest) == pytest.approx(expected, rel=0.15)
    assert np.std(np.diff(rest)) == pytest.approx(np.sqrt(2.0) * expected, rel=0.15)  # white
    assert abs(np.mean(rest)) < 5 * spec.bias_std  # a per-flight bias of that spread


def test_weight_and_vane_geometry_of_the_ideal_chain(flown_ideal, setup):
    _, af, _ = setup
    f = flown_ideal.frame
    ratio = f["gross_weight_fms_lbs"] / f["gross_weight_lbs"]
    assert np.ptp(ratio) < 1e-9 and 1e-5 < abs(ratio.iloc[0] - 1.0) < 0.05  # FMS weight
    # The vane's arm: its station ahead of the flight's CG (structural x aft, inches).
    arm = flown_ideal.meta.extra["vane_arm_ft"]
    cg = flown_ideal.meta.conditions["cg_pct_mac"]
    x_cg = af.lemac_in + cg / 100.0 * af.mac_in
    assert arm == pytest.approx((x_cg - af.vane.x_in) / 12.0, abs=0.01)
    # The local flow term: vane ahead of the CG reads alpha - q l / V.
    expected = f["alpha_true_deg"] - np.degrees(np.radians(f["q_true_dps"]) * arm
                                                / (f["tas_true_kt"] * 1.6878098571))
    assert np.abs(f["alpha_vane_true_deg"] - expected).max() < 0.01
    assert np.array_equal(f["az_true_g"], f["az_cg_true_g"])  # the ideal IMU sits at the CG


def test_realistic_chain_vane_meets_the_gust_ahead(flown):
    f, ex = flown.frame, flown.meta.extra
    arm = ex["vane_arm_ft"]
    small = f["alpha_true_deg"] - np.degrees(np.radians(f["q_true_dps"]) * arm
                                             / (f["tas_true_kt"] * 1.6878098571))
    lead = (f["alpha_vane_true_deg"] - small).to_numpy()
    # Frozen field: the vane's extra angle is minus the vertical gust the CG meets l/V later
    # minus the one it meets now, over V (checked here on the 50 Hz log, hence the tolerance).
    v = f["tas_true_kt"].to_numpy() * 1.6878098571
    tau = arm / v
    t = f["time_s"].to_numpy()
    w = f["turb_down_fps"].to_numpy()
    k = t + tau <= t[-1]
    ahead = np.interp(t[k] + tau[k], t, w)
    expected = -np.degrees((ahead - w[k]) / v[k])
    assert 0.1 < np.std(lead[k]) and np.corrcoef(lead[k], expected)[0, 1] > 0.97
    assert ex["chain"]["vane_lead_s"][0] == pytest.approx(arm / v.max(), rel=0.01)
    assert ex["chain"]["preset"] == "realistic" and ex["turbulence"]["axes"] == "flight-path"


def test_imu_station_lever_arm_on_a_real_flight(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, duration=6.0, extra="""
[chain]
imu_arm_ft = [20.0, 0.0, 0.0]
[sensors]
mode = "noise-free"
"""))
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(sc.regime), "structure", 0), 6.0, "i0")
    assert res.ok, res.reason
    f = res.frame
    # 20 ft ahead: az gains (qdot - p r) x / g (hand computation of omega_dot x r +
    # omega x (omega x r) for r = (x, 0, 0)); qdot from the logged pitch rate.
    q, p, r = (np.radians(f[c].to_numpy()) for c in ("q_true_dps", "p_true_dps", "r_true_dps"))
    qdot = np.gradient(q, 1 / 50.0)
    hand = (qdot - p * r) * 20.0 / 32.174049
    got = (f["az_true_g"] - f["az_cg_true_g"]).to_numpy()
    assert np.std(got) > 0.005
    assert np.sqrt(np.mean((got - hand)[2:-2] ** 2)) < 0.1 * np.std(got)
    ax = (f["ax_true_g"] - f["ax_cg_true_g"]).to_numpy()
    assert np.allclose(ax, -(q**2 + r**2) * 20.0 / 32.174049, atol=2e-4)


def test_metadata_records_conditions_seeds_and_settings(flown, setup):
    sc, af, _ = setup
    m = flown.meta
    assert m.regime == "takeoff" and m.split == "estimation" and m.aircraft == "rj90"
    assert m.sample_rate_hz == 50.0 and m.scenario == sc.name
    for key in ("gross_weight_lbs", "cg_pct_mac", "altitude_ft", "kcas_kt", "isa_dev_degc",
                "wind_speed_kt", "flap_deg", "gear_down_bool"):
        assert key in m.conditions
    ex = m.extra
    assert ex["integration_rate_hz"] == 100 and ex["scenario_hash"] == sc.digest
    assert ex["turbulence"]["turb_type"] == 4 and ex["turbulence"]["seed"] >= 2
    assert ex["sensors"]["vane"] == dataclasses.asdict(DEFAULTS["vane"])  # no overrides
    assert ex["pilot"]["manoeuvres"] and "jsbsim_version" in ex
    # The trim record: the take-off climb gradient, and the AoA the logged flight flies at.
    trim = ex["trim"]
    assert trim["theta_deg"] - trim["alpha_deg"] == pytest.approx(4.0, abs=0.05)
    assert abs(flown.frame["alpha_true_deg"].mean() - trim["alpha_deg"]) < 1.0
    assert 0 < trim["throttle_norm"] < 1
    # Fuel burnt while settling (2 s) at about the rate the logged 10 s burn.
    w = flown.frame["gross_weight_lbs"].to_numpy()
    burnt = m.conditions["gross_weight_lbs"] - w[0]
    assert burnt == pytest.approx((w[0] - w[-1]) / 10.0 * sc.simulation.settle_s, rel=0.3)


def test_same_draw_same_flight_other_turbulence_seed_differs(setup, flown):
    sc, af, reg = setup
    draw = draw_flight(sc, reg, "estimation", 0)
    again = fly(sc, af, draw, 10.0, "f0")
    pd.testing.assert_frame_equal(again.frame, flown.frame, check_exact=True)
    other = fly(sc, af, dataclasses.replace(draw, turbulence_seed=draw.turbulence_seed + 1),
                10.0, "f0")
    assert not np.allclose(other.frame["turb_down_fps"], flown.frame["turb_down_fps"])
    assert other.meta.conditions == flown.meta.conditions


def test_specific_force_and_angular_acceleration_belong_to_the_same_instant(setup):
    """JSBSim's Nz lags one step; -fbz/W does not (what the log uses). qidot read after run()
    is what takes qi to the next step: the same state as the forces (the IMU lever arm)."""
    _, af, _ = setup
    tr = trim_flight(af, "takeoff", Condition(72000, 25, 3000, 170), 100)
    fdm = tr.fdm
    fdm["fcs/elevator-cmd-norm"] = 0.2
    nz, fz, q, qd = [], [], [], []
    for _ in range(50):
        fdm.run()
        nz.append(fdm["accelerations/Nz"])
        fz.append(-fdm["forces/fbz-total-lbs"] / fdm["inertia/weight-lbs"])
        q.append(fdm["velocities/qi-rad_sec"])
        qd.append(fdm["accelerations/qidot-rad_sec2"])
    nz, fz, q, qd = np.array(nz), np.array(fz), np.array(q), np.array(qd)
    assert np.abs(nz[1:] - fz[:-1]).max() < 1e-6 < np.abs(nz - fz).max()
    assert np.abs(np.diff(q) / 0.01 - qd[:-1]).max() < 1e-9 * np.abs(qd).max() + 1e-12
    assert np.abs(np.diff(q) / 0.01 - qd[1:]).max() > 1e-4


@pytest.mark.parametrize("regime, flap, slat, gear, gamma, extra", [
    ("landing", 40.0, 25.0, 1.0, -3.0, "kcas = [128, 135]\naltitude_ft = [3000, 3500]"),
    ("takeoff", 20.0, 25.0, 0.0, 4.0, "kcas = [165, 170]"),
    ("clean", 0.0, 0.0, 0.0, 0.0, "kcas = [240, 250]\naltitude_ft = [12000, 14000]"),
])
def test_regime_configuration_in_the_log(tmp_path, regime, flap, slat, gear, gamma, extra):
    p = tmp_path / f"{regime}.toml"
    p.write_text(f"""
aircraft = "rj90"
regime = "{regime}"
seed = 1
[simulation]
settle_s = 1.0
[splits.validation]
flights = 1
duration_s = 5.0
[conditions]
gross_weight_lbs = [68000, 70000]
{extra}
""")
    sc = load_scenario(p)
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(regime), "validation", 0), 5.0, "r0")
    assert res.ok, res.reason
    f = res.frame
    assert np.allclose(f["flap_true_deg"], flap, atol=0.01)
    assert np.allclose(f["slat_true_deg"], slat, atol=0.01)
    assert np.allclose(f["gear_norm"], gear)
    assert res.meta.conditions["flap_deg"] == flap and res.meta.conditions["slat_deg"] == slat
    # The regime's flight path (approach descent, climb-out, level cruise): the air-relative
    # flight-path angle theta - alpha of the trimmed flight, wings near level.
    assert np.abs(f["phi_true_deg"]).max() < 10.0
    path = (f["theta_true_deg"] - f["alpha_true_deg"]).to_numpy()
    assert path.mean() == pytest.approx(gamma, abs=1.0)


def test_envelope_exceedance_is_rejected_with_reason(setup):
    sc, af, reg = setup
    tight = dataclasses.replace(reg, limits=dataclasses.replace(reg.limits, max_bank_deg=0.5))
    af2 = dataclasses.replace(af, regimes=tuple(tight if r.name == reg.name else r
                                                for r in af.regimes))
    res = fly(sc, af2, draw_flight(sc, reg, "estimation", 0), 10.0, "f0")
    assert not res.ok and res.frame is None
    assert res.reason.startswith("bank: |phi|") and " at t=" in res.reason


def test_mach_scheduled_aoa_limit_rejects_what_the_low_speed_limit_lets_through(setup, flown):
    # A limit held at every Mach (one schedule point) between the trimmed AoA and the
    # manoeuvre's peak: the same draw flies within max_alpha_deg but not within the schedule.
    sc, af, reg = setup
    alpha = flown.frame["alpha_true_deg"].to_numpy()
    assert alpha.max() - alpha[0] > 1.0 and alpha.max() < reg.limits.max_alpha_deg
    limit = alpha[0] + 0.3 * (alpha.max() - alpha[0])
    lim = dataclasses.replace(reg.limits, max_alpha_mach=(0.5,), max_alpha_at_mach_deg=(limit,))
    af2 = dataclasses.replace(af, regimes=tuple(
        dataclasses.replace(r, limits=lim) if r.name == reg.name else r for r in af.regimes))
    res = fly(sc, af2, draw_flight(sc, reg, "estimation", 0), 10.0, "f0")
    assert not res.ok and res.frame is None
    assert res.reason.startswith("stall: AoA (filtered) ") and f"> {limit:.3f} deg at M 0." \
        in res.reason, res.reason


def test_noise_free_mode_logs_true_values(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, duration=4.0,
                                      extra='\n[sensors]\nmode = "noise-free"\n' + IDEAL_CHAIN))
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(sc.regime), "structure", 0), 4.0, "n0")
    f = res.frame
    for c in ("az_g", "theta_deg", "qbar_psf", "elevator_deg", "gross_weight_fms_lbs"):
        assert np.array_equal(f[c], f[true_name(c)])


def test_noise_free_realistic_chain_logs_the_held_truth(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, duration=4.0,
                                      extra='\n[sensors]\nmode = "noise-free"\n'))
    af = load_airframe(sc.aircraft)
    res = fly(sc, af, draw_flight(sc, af.regime(sc.regime), "structure", 0), 4.0, "n0")
    f, ch = res.frame, res.meta.extra["chain"]
    assert ch["installation"] == Installation().to_dict()
    for c, b in (("az_g", "irs"), ("theta_deg", "irs"), ("qbar_psf", "adc"),
                 ("cas_kt", "adc"), ("elevator_deg", "surface")):
        bus_name = "fcs" if b == "surface" else b
        spec = REALISTIC.buses[bus_name]
        idx = hold_indices(len(f), 50.0, spec.refresh_hz, spec.latency_s,
                           ch["bus_phase_s"][bus_name])
        assert np.allclose(f[c], f[true_name(c)].to_numpy()[idx], rtol=1e-10, atol=1e-9), c
    assert np.array_equal(f["gross_weight_fms_lbs"], f["gross_weight_lbs"])


def test_a_record_measured_through_another_chain_is_that_chain_s_flight(tmp_path):
    """What bench/bench_realism.py relies on: the JSBSim part does not depend on the chain."""
    real = load_scenario(write_scenario(tmp_path, "real", duration=4.0))
    ideal = load_scenario(write_scenario(tmp_path, "ideal", duration=4.0, extra=IDEAL_CHAIN))
    af = load_airframe(real.aircraft)
    draw = draw_flight(real, af.regime(real.regime), "structure", 0)
    flown_real = fly(real, af, draw, 4.0, "x0", keep_record=True)
    assert flown_real.ok and flown_real.record is not None
    frame, meta = measure_flight(ideal, af, draw, "x0", flown_real.record)
    direct = fly(ideal, af, draw, 4.0, "x0")
    assert direct.record is None
    pd.testing.assert_frame_equal(frame, direct.frame, check_exact=True)
    assert meta == direct.meta


def test_scenario_alpha_limit_replaces_the_regimes_low_speed_limit(setup):
    sc, af, reg = setup
    raised = dataclasses.replace(sc, simulation=dataclasses.replace(sc.simulation,
                                                                    max_alpha_deg=18.0))
    lim = effective_regime(af, raised).limits
    assert lim.max_alpha_deg == 18.0 and reg.limits.max_alpha_deg == pytest.approx(13.73)
    assert dataclasses.replace(lim, max_alpha_deg=reg.limits.max_alpha_deg) == reg.limits
    # what trim and the loop read
    assert effective_airframe(af, raised).regime(sc.regime).limits == lim
    assert effective_regime(af, sc) == reg  # unset: the aircraft's own


def test_scenario_alpha_limit_refused_where_the_limit_falls_with_mach(setup):
    sc, af, _ = setup
    clean = dataclasses.replace(sc, regime="clean", simulation=dataclasses.replace(
        sc.simulation, max_alpha_deg=13.0))
    assert af.regime("clean").limits.scheduled
    with pytest.raises(ConfigError, match=r"clean regime's AoA limit falls with Mach"):
        effective_regime(af, clean)
