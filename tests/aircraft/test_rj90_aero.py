"""rj90 static aerodynamics per configuration: stall, CLmax, lift-curve shape, polar, Cm."""

from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.flightgen.characterise import lift_curve
from aoa_vs.flightgen.trim import Condition, trim_flight

from .conftest import mid_condition

#: Published/textbook class values (aircraft/README.md): stall AoA deg and trimmed CLmax.
CLASS = {
    "landing": {"alpha": (13.0, 17.0), "clmax": (2.4, 2.9)},   # slats + double-slotted flaps
    "takeoff": {"alpha": (15.0, 19.0), "clmax": (2.0, 2.5)},
    "clean": {"alpha": (12.0, 16.0), "clmax": (1.3, 1.6)},
}


@pytest.fixture(scope="module")
def curves(rj90):
    return {reg: lift_curve(rj90, reg, mid_condition(rj90, reg, altitude_ft=5000.0))
            for reg in CLASS}


@pytest.mark.parametrize("regime", list(CLASS))
def test_stall_aoa_and_clmax_in_class_range(curves, regime: str) -> None:
    c = curves[regime]
    lo, hi = CLASS[regime]["alpha"]
    assert lo <= c.alpha_stall_deg <= hi
    lo, hi = CLASS[regime]["clmax"]
    assert lo <= c.cl_max <= hi


@pytest.mark.parametrize("regime", list(CLASS))
def test_lift_continuous_and_monotonic_from_minus_6_to_stall(curves, regime: str) -> None:
    c = curves[regime]
    assert c.monotonic_between(-6.0, c.alpha_stall_deg)
    assert np.max(np.abs(np.diff(c.cl))) < 0.04  # 0.25 deg steps: no jumps anywhere
    # lift-curve slope in the linear range: 5-6.2 per rad for this wing
    assert 5.0 < c.cl_alpha_per_rad(0.0) < 6.2
    # post-stall: lift falls, drag rises steeply
    after = c.alpha_deg > c.alpha_stall_deg + 3
    assert np.all(c.cl[after] < c.cl_max - 0.1)
    i0 = int(np.argmin(np.abs(c.alpha_deg)))
    assert c.cd[after].min() > 2 * c.cd[i0]


def test_high_lift_ordering(curves) -> None:
    assert (curves["landing"].cl_max > curves["takeoff"].cl_max
            > curves["clean"].cl_max + 0.5)
    cl0 = {k: float(np.interp(0.0, c.alpha_deg, c.cl)) for k, c in curves.items()}
    assert cl0["landing"] > cl0["takeoff"] + 0.4 > cl0["clean"] + 0.8


@pytest.mark.parametrize("regime", list(CLASS))
def test_statically_stable_in_pitch(curves, rj90, regime: str) -> None:
    c = curves[regime]
    sel = (c.alpha_deg > -6) & (c.alpha_deg < c.alpha_stall_deg - 2)
    dcm = np.gradient(c.cm[sel], np.radians(c.alpha_deg[sel]))
    dcl = np.gradient(c.cl[sel], np.radians(c.alpha_deg[sel]))
    # Cm about the quarter chord; static margin at the mid CG = -dCm/dCL - (x_cg - x_ref)/c
    sm_ref = -dcm / dcl
    cg = mid_condition(rj90, regime).cg_pct_mac / 100
    assert np.all(sm_ref - (cg - 0.25) > 0.10)


def test_clean_polar_max_lift_to_drag(curves) -> None:
    c = curves["clean"]
    ld = c.cl / c.cd
    assert 14.0 < ld.max() < 19.0  # regional jet class, no trim drag


def test_ground_effect_adds_lift_and_cuts_drag(rj90) -> None:
    def forces(agl_ft: float):
        tr = trim_flight(rj90, "landing", Condition(66000, 25, 3000.0, 135, gamma_deg=0.0), 100)
        f = tr.fdm
        f["ic/h-agl-ft"] = agl_ft
        f["ic/alpha-deg"] = 4.0
        f["ic/vc-kts"] = 135
        f.run_ic()
        return f["forces/fwz-aero-lbs"], f["forces/fwx-aero-lbs"]

    lift_hi, drag_hi = forces(2000.0)
    lift_lo, drag_lo = forces(15.0)
    assert 1.03 < lift_lo / lift_hi < 1.12
    assert drag_lo < drag_hi


@pytest.mark.parametrize("surface", ["fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm"])
def test_pitch_controls_are_effective_and_nose_down_positive(rj90, surface: str) -> None:
    tr = trim_flight(rj90, "clean", mid_condition(rj90, "clean"), 100.0)
    f = tr.fdm
    f["fcs/autotrim-enable"] = 0.0
    f[surface] = f[surface] + 0.1
    for _ in range(300):
        f.run()
    assert f["velocities/q-rad_sec"] < -0.005  # pitching nose down
