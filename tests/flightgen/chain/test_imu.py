"""Lever-arm terms and the boresight residual against hand computations."""

from __future__ import annotations

import numpy as np

from aoa_vs.flightgen.chain import imu

G = 32.174049


def test_lever_arm_against_hand_computation():
    p, q, r = 0.05, 0.1, 0.02
    pd_, qd, rd = 0.1, 0.5, -0.2
    x, y, z = 20.0, 1.0, 3.0
    got = imu.lever_arm_acceleration(np.array([[p, q, r]]), np.array([[pd_, qd, rd]]),
                                     np.array([x, y, z]))[0]
    # omega_dot x r + omega x (omega x r), written out component by component.
    hand = np.array([
        qd * z - rd * y + (p * q * y + p * r * z - (q * q + r * r) * x),
        rd * x - pd_ * z + (q * r * z + p * q * x - (p * p + r * r) * y),
        pd_ * y - qd * x + (p * r * x + q * r * y - (p * p + q * q) * z),
    ])
    assert np.allclose(got, hand, rtol=0, atol=1e-14)


def test_pitch_acceleration_and_centripetal_terms_in_g():
    zero = np.zeros((1, 3))
    one = np.ones(1)
    # 0.5 rad/s^2 nose-up, IMU 20 ft ahead: the nose accelerates up by 10 ft/s^2.
    ax, ay, az = imu.accelerometers_at(0 * one, 0 * one, one, zero, np.array([[0, 0.5, 0]]),
                                       (20.0, 0.0, 0.0), G)
    assert np.isclose(az[0], 1.0 + 10.0 / G) and ax[0] == 0 and ay[0] == 0
    # 0.2 rad/s pitch rate: centripetal 20 * 0.04 ft/s^2 towards the CG (aft).
    ax, _, az = imu.accelerometers_at(0 * one, 0 * one, one, np.array([[0, 0.2, 0]]), zero,
                                      (20.0, 0.0, 0.0), G)
    assert np.isclose(ax[0], -0.8 / G) and np.isclose(az[0], 1.0)
    # 3 ft below the CG, pitch acceleration pushes the unit forward.
    ax, _, _ = imu.accelerometers_at(0 * one, 0 * one, one, zero, np.array([[0, 0.5, 0]]),
                                     (0.0, 0.0, 3.0), G)
    assert np.isclose(ax[0], 1.5 / G)


def test_at_the_cg_the_columns_pass_unchanged():
    a = np.linspace(0.9, 1.1, 7)
    w = np.random.default_rng(0).normal(size=(7, 3))
    out = imu.accelerometers_at(a, a, a, w, w, (0.0, 0.0, 0.0), G)
    assert all(np.array_equal(o, a) for o in out)


def test_boresight_residual_in_level_flight():
    ax, az, th = imu.misaligned(np.zeros(1), np.ones(1), np.full(1, 2.0), 0.1)
    assert np.isclose(ax[0], np.sin(np.radians(0.1))) and np.isclose(az[0], np.cos(np.radians(0.1)))
    assert np.isclose(th[0], 2.1)
    same = imu.misaligned(np.zeros(1), np.ones(1), np.full(1, 2.0), 0.0)
    assert same[0][0] == 0 and same[1][0] == 1 and same[2][0] == 2.0
