from __future__ import annotations

import numpy as np

from aoa_vs.flightgen.pilot import (
    PilotLoop,
    draw_programme,
    hand_lag,
    multisine,
    smoothed_random,
    square_wave,
)
from aoa_vs.flightgen.scenario import LoopGains, PilotSpec

RATE = 50.0


def test_square_wave_3211_durations():
    x = square_wave((3, -2, 1, -1), 0.5, RATE)
    assert len(x) == 7 * 25
    assert (x[:75] == 1).all() and (x[75:125] == -1).all()
    assert (x[125:150] == 1).all() and (x[150:] == -1).all()


def test_multisine_band_and_peak():
    x = multisine(20.0, (0.2, 1.0), RATE)
    assert np.isclose(np.abs(x).max(), 1.0)
    f = np.fft.rfftfreq(len(x), 1 / RATE)
    power = np.abs(np.fft.rfft(x)) ** 2
    assert power[(f >= 0.15) & (f <= 1.1)].sum() / power.sum() > 0.95


def test_smoothed_random_is_low_passed():
    x = smoothed_random(60.0, 0.5, RATE, np.random.default_rng(0))
    f = np.fft.rfftfreq(len(x), 1 / RATE)
    power = np.abs(np.fft.rfft(x)) ** 2
    assert power[f > 2.0].sum() / power.sum() < 0.01


def test_hand_lag_time_constant():
    y = hand_lag(np.ones(100), RATE, tau_s=0.2)
    assert np.isclose(y[9], 1 - np.exp(-10 / (RATE * 0.2)), atol=1e-12)


def test_programme_deterministic_within_amplitudes_and_zero_before_start():
    spec = PilotSpec()
    a = draw_programme(spec, 3000, RATE, 5.0, seed=3)
    b = draw_programme(spec, 3000, RATE, 5.0, seed=3)
    c = draw_programme(spec, 3000, RATE, 5.0, seed=4)
    assert np.array_equal(a.stick, b.stick) and not np.array_equal(a.stick, c.stick)
    assert (a.stick[:250] == 0).all() and (a.wheel[:250] == 0).all()
    assert np.abs(a.stick).max() <= spec.stick_norm[1] + 1e-12
    assert np.abs(a.pedal).max() <= spec.pedal_norm[1] + 1e-12
    kinds = {m.kind for m in a.manoeuvres}
    assert len(a.manoeuvres) >= 6 and kinds <= set(spec.manoeuvres)
    only = draw_programme(PilotSpec(manoeuvres=("doublet",)), 3000, RATE, 5.0, seed=3)
    assert {m.kind for m in only.manoeuvres} == {"doublet"}


def test_loop_signs_and_speed_integral_anti_windup():
    loop = PilotLoop(LoopGains(), elevator_trim=0.0, aileron_trim=0.0, rudder_trim=0.0,
                     throttle_trim=0.5, theta_ref_deg=5.0, kcas_ref=150.0, dt_s=0.02)
    elev, ail, rud, thr = loop.commands(theta_deg=3.0, q_dps=0.0, phi_deg=10.0, p_dps=0.0,
                                        kcas=140.0)
    assert elev < 0        # nose below reference: pull (JSBSim: negative elevator = nose up)
    assert ail < 0         # right bank: roll left
    assert rud == 0.0 and thr > 0.5
    saturated = PilotLoop(LoopGains(), 0.0, 0.0, 0.0, throttle_trim=1.0, theta_ref_deg=0.0,
                          kcas_ref=150.0, dt_s=0.02)
    for _ in range(100):
        *_, thr = saturated.commands(0.0, 0.0, 0.0, 0.0, kcas=100.0)
    assert thr == 1.0 and saturated.speed_integral_kt_s == 0.0
