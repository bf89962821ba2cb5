"""Per-airframe residuals: drawn once per airframe and flap setting, reproducible."""

from __future__ import annotations

import numpy as np

from aoa_vs.flightgen.chain import IDEAL, REALISTIC, Installation, draw_installation


def test_same_airframe_same_residuals_flap_matters():
    a = draw_installation(REALISTIC, 101, 40.0)
    assert a == draw_installation(REALISTIC, 101, 40.0)
    b = draw_installation(REALISTIC, 101, 20.0)
    assert a.imu_pitch_deg == b.imu_pitch_deg  # the unit is the unit, whatever the flaps
    assert a.vane_gain != b.vane_gain and a.vane_offset_deg != b.vane_offset_deg
    assert draw_installation(REALISTIC, 102, 40.0) != a
    assert draw_installation(IDEAL, 101, 40.0) == Installation()


def test_residual_spreads_are_the_figures():
    d = [draw_installation(REALISTIC, s, 0.0) for s in range(1500)]
    for field, sigma in (("vane_gain", REALISTIC.vane_gain_residual_std),
                         ("vane_offset_deg", REALISTIC.vane_offset_residual_std_deg),
                         ("static_position_error", REALISTIC.static_position_error_std),
                         ("imu_pitch_deg", REALISTIC.imu_misalignment_std_deg)):
        v = np.array([getattr(x, field) for x in d])
        assert np.isclose(v.std(), sigma, rtol=0.08) and abs(v.mean()) < 4 * sigma / 38
