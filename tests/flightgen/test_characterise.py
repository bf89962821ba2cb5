"""Characterisation numerics against known answers (synthetic systems), on any airframe."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.flightgen.characterise import (
    LiftCurve,
    Mode,
    _classify,
    fit_modes,
    lift_curve,
    stall_speed_kcas,
)
from aoa_vs.flightgen.trim import Condition


def _second_order(omega: float, zeta: float) -> np.ndarray:
    return np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]])


def _free_response(a: np.ndarray, x0: np.ndarray, dt: float, n: int) -> np.ndarray:
    step = expm(a * dt)
    x = [x0]
    for _ in range(n - 1):
        x.append(step @ x[-1])
    return np.array(x)


def test_fit_modes_recovers_two_known_oscillations() -> None:
    # short period 1.5 rad/s zeta 0.6 and phugoid 0.12 rad/s zeta 0.05, block diagonal,
    # then mixed by a rotation so every measured state sees both modes
    a = np.zeros((4, 4))
    a[:2, :2] = _second_order(1.5, 0.6)
    a[2:, 2:] = _second_order(0.12, 0.05)
    rng = np.random.default_rng(0)
    t, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    x = _free_response(t @ a @ t.T, t @ np.array([1.0, 0.0, 1.0, 0.0]), 0.1, 2400)
    modes = _classify(fit_modes(x * np.array([1.0, 300.0, 0.01, 5.0]), 0.1),
                      ("short_period", "phugoid"))
    sp, ph = modes["short_period"], modes["phugoid"]
    assert sp.omega_rad_s == pytest.approx(1.5, rel=1e-6)
    assert sp.zeta == pytest.approx(0.6, rel=1e-6)
    assert ph.omega_rad_s == pytest.approx(0.12, rel=1e-6)
    assert ph.zeta == pytest.approx(0.05, rel=1e-5)
    assert ph.period_s == pytest.approx(2 * math.pi / (0.12 * math.sqrt(1 - 0.05**2)))


def test_overdamped_pair_is_reported_as_two_real_roots() -> None:
    a = np.diag([-3.0, -0.5, -0.05, -0.01])
    x = _free_response(a, np.ones(4), 0.1, 600)
    modes = _classify(fit_modes(x, 0.1), ("fast", "slow"))
    fast = modes["fast"]
    assert sorted(e.real for e in fast.eigenvalues) == pytest.approx([-3.0, -0.5], rel=1e-6)
    assert fast.omega_rad_s == pytest.approx(math.sqrt(1.5))
    assert fast.zeta == pytest.approx(3.5 / (2 * math.sqrt(1.5)))


def test_real_mode_time_constant() -> None:
    assert Mode("roll", (complex(-2.0, 0.0),)).time_constant_s == pytest.approx(0.5)


def test_stall_speed_formula() -> None:
    # W = 0.5 rho V^2 S CL with V in ft/s
    v = stall_speed_kcas(783.0, 70000.0, 2.6)
    assert 0.5 * 0.0023769 * (v * 1.6878098571) ** 2 * 783.0 * 2.6 == pytest.approx(70000.0)


def test_lift_curve_helpers_on_a_known_curve() -> None:
    a = np.arange(-10.0, 20.01, 0.5)
    cl = np.where(a < 14, 0.2 + 0.1 * a, 1.6 - 0.05 * (a - 14))
    c = LiftCurve(a, cl, 0.02 + 0.05 * cl**2, -0.02 * a)
    assert c.alpha_stall_deg == 14.0
    assert c.cl_max == pytest.approx(1.6)
    assert c.cl_alpha_per_rad(0.0) == pytest.approx(0.1 * 180 / math.pi)
    assert c.monotonic_between(-6, 14)
    assert not c.monotonic_between(-6, 16)


def test_lift_curve_of_the_stock_fokker100_is_flat_below_zero() -> None:
    # the documented trap that made the project build its own aircraft
    c = lift_curve(load_airframe("fokker100"), "landing", Condition(80000, 20, 3000, 126),
                   np.arange(-6.0, 4.01, 1.0))
    assert not c.monotonic_between(-6.0, 0.0)
