"""The chain put together: the ideal chain is the old sensor model, the realistic one holds."""

from __future__ import annotations

import numpy as np

from aoa_vs.flightgen import sensors as sens
from aoa_vs.flightgen.chain import (
    IDEAL,
    REALISTIC,
    Installation,
    Record,
    apply_chain,
    bus,
    vane,
)
from aoa_vs.flightgen.flight import MEASURED

N = 400


def _record(seed: int = 0) -> Record:
    rng = np.random.default_rng(seed)
    t = np.arange(N) / 50.0

    def wave(a, f):
        return a * np.sin(2 * np.pi * f * t + rng.uniform(0, 6))

    true = {c: 1.0 + wave(0.1, 0.7) for c in MEASURED}
    true["mach_mach"] = 0.3 + wave(0.01, 0.2)
    true["altitude_ft"] = 3000 + wave(20, 0.1)
    vt = 330.0 + wave(3, 0.2)
    alpha = 3.0 + wave(1.0, 0.5)
    sig = {"alpha": alpha, "q": wave(0.02, 0.5), "vt_fps": vt, "phi": wave(2, 0.1),
           "theta": 2 + wave(1, 0.3), "psi": wave(3, 0.05),
           "u_aero": vt * np.cos(np.radians(alpha)), "w_aero": vt * np.sin(np.radians(alpha)),
           "p_static": 1900 + wave(5, 0.1), "t_static": 508 + wave(0.5, 0.1)}
    for k in ("pi", "qi", "ri", "pidot", "qidot", "ridot"):
        sig[k] = wave(0.05, 0.9)
    true["qbar_psf"] = 0.7 * sig["p_static"] * true["mach_mach"] ** 2  # one atmosphere
    return Record(true_cg=true, signals=sig, vane_arm_ft=35.0, rate_hz=50.0,
                  turbulence_ned=rng.normal(size=(2 * N + 120, 3)), fine_rate_hz=100.0)


def test_ideal_chain_is_the_sensor_model_of_before():
    rec = _record()
    ch = sens.resolve(sens.SensorSpec())
    out = apply_chain(rec, IDEAL, ch, Installation(), seed=42)
    before = sens.measure_all(dict(rec.true_cg), ch, 42, 50.0)
    for c in MEASURED:
        assert np.array_equal(out.measured[c], before[c]), c
        assert np.array_equal(out.true[c], rec.true_cg[c]), c
    s = rec.signals
    local = vane.small_angle_alpha(s["alpha"], s["q"], s["vt_fps"], 35.0)
    assert np.array_equal(out.vane_true, local)
    assert np.array_equal(out.vane, sens.measure(local, ch["vane"],
                                                 sens.column_rng(42, "alpha_vane_deg"), 50.0))
    assert np.array_equal(out.extra_true["az_cg_true_g"], rec.true_cg["az_g"])


def test_noise_free_realistic_chain_is_the_held_station_truth():
    rec = _record(1)
    ch = sens.resolve(sens.SensorSpec(mode="noise-free"))
    out = apply_chain(rec, REALISTIC, ch, Installation(), seed=3)
    ph = out.meta["bus_phase_s"]
    for c, b in (("az_g", "irs"), ("elevator_deg", "fcs"), ("cas_kt", "adc"),
                 ("qbar_psf", "adc"), ("theta_deg", "irs")):
        spec = REALISTIC.buses[b]
        idx = bus.hold_indices(N, 50.0, spec.refresh_hz, spec.latency_s, ph[b])
        assert np.allclose(out.measured[c], out.true[c][idx], rtol=1e-11, atol=1e-11), c
    # Lever arm moved the accelerometers; the CG truth is kept beside them.
    assert not np.allclose(out.true["az_g"], out.extra_true["az_cg_true_g"])
    # The vane: second-order mechanics then the 16 Hz hold of the station truth.
    x = vane.second_order(out.vane_true, out.meta["natural_hz"], REALISTIC.vane_damping, 50.0)
    spec = REALISTIC.buses["adc"]
    idx = bus.hold_indices(N, 50.0, spec.refresh_hz, spec.latency_s, ph["adc"])
    assert np.allclose(out.vane, x[idx], atol=1e-12)


def test_installation_residuals_reach_the_signals():
    rec = _record(2)
    ch = sens.resolve(sens.SensorSpec(mode="noise-free"))
    spec = IDEAL
    out = apply_chain(rec, spec, ch, Installation(imu_pitch_deg=0.2, vane_gain=0.02,
                                                  vane_offset_deg=0.3), seed=3)
    assert np.allclose(out.vane, 1.02 * out.vane_true + 0.3)
    assert np.allclose(out.measured["theta_deg"], out.true["theta_deg"] + 0.2)
    assert np.array_equal(out.true["theta_deg"], rec.true_cg["theta_deg"])
