"""The vane: frozen-field gust lead, local flow angle, second-order dynamics."""

from __future__ import annotations

import numpy as np

from aoa_vs.flightgen.chain import vane


def test_gust_lead_is_the_frozen_field_shift():
    rng = np.random.default_rng(3)
    fine = np.cumsum(rng.normal(size=(3000, 3)), axis=0)  # a rough field, 100 Hz
    t = np.arange(1000) / 50.0
    # 30 ft at 200 ft/s = 0.15 s = 15 samples of the 100 Hz record: an exact shift.
    ahead = vane.frozen_field_lead(fine, 100.0, t, np.full(1000, 30.0 / 200.0))
    assert np.allclose(ahead, fine[np.arange(1000) * 2 + 15], rtol=0, atol=1e-9)
    # Between samples: linear interpolation.
    mid = vane.frozen_field_lead(fine, 100.0, t[:5], np.full(5, 0.155))
    assert np.allclose(mid, 0.5 * (fine[np.arange(5) * 2 + 15] + fine[np.arange(5) * 2 + 16]))


def test_look_ahead_past_the_record_is_refused():
    fine = np.zeros((100, 3))
    try:
        vane.frozen_field_lead(fine, 100.0, np.array([0.9]), np.array([0.2]))
    except ValueError as exc:
        assert "look-ahead" in str(exc)
    else:
        raise AssertionError("no error")


def test_local_angle_with_a_vertical_gust_and_pitch_rate():
    u, w = np.full(1, 200.0), np.full(1, 200.0 * np.tan(np.radians(4.0)))
    # No gust difference, no rate: the CG's angle.
    assert np.isclose(vane.local_alpha(u, w, np.zeros(1), 30.0, np.zeros((1, 3)))[0], 4.0)
    # A 2 ft/s stronger down-gust at the vane lowers its angle by atan(2/200).
    dg = np.array([[0.0, 0.0, 2.0]])
    got = vane.local_alpha(u, w, np.zeros(1), 30.0, dg)[0]
    assert np.isclose(got, np.degrees(np.arctan2(w[0] - 2.0, u[0])))
    # Pitch rate: the small-angle ideal chain and the exact form agree to second order.
    q = np.full(1, 0.05)
    exact = vane.local_alpha(u, w, q, 30.0, np.zeros((1, 3)))[0]
    small = vane.small_angle_alpha(np.full(1, 4.0), q, np.full(1, np.hypot(u[0], w[0])), 30.0)
    assert abs(exact - small[0]) < 0.01 and small[0] < 4.0


def test_ned_to_body_rotations():
    v = np.array([[1.0, 0.0, 0.0]])
    # Heading east: north is to the left.
    assert np.allclose(vane.ned_to_body(v, [0.0], [0.0], [90.0]), [[0.0, -1.0, 0.0]])
    # Nose up 90 deg: down is forward... body z points north.
    assert np.allclose(vane.ned_to_body(np.array([[0.0, 0.0, 1.0]]), [0.0], [90.0], [0.0]),
                       [[-1.0, 0.0, 0.0]], atol=1e-12)


def test_second_order_step_response_is_exact_at_the_samples():
    rate, fn, zeta = 50.0, 8.0, 0.3
    x = np.r_[0.0, np.ones(199)]
    y = vane.second_order(x, fn, zeta, rate)
    wn = 2 * np.pi * fn
    wd = wn * np.sqrt(1 - zeta**2)
    t = (np.arange(200) - 1) / rate
    s = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / np.sqrt(1 - zeta**2)
                                      * np.sin(wd * t))
    assert y[0] == 0.0
    assert np.allclose(y[1:], s[1:], atol=1e-10)
    # At rest at the first value, unit DC gain.
    c = vane.second_order(np.full(50, 3.0), fn, zeta, rate)
    assert np.allclose(c, 3.0, atol=1e-12)


def test_natural_frequency_scales_with_equivalent_airspeed():
    assert vane.natural_frequency_hz(8.0, 150.0, 300.0) == 16.0
    assert np.allclose(vane.calibration_residual(np.array([5.0]), 0.02, 0.2), 5.3)
