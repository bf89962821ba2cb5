"""rj90 static aerodynamics per configuration: stall, CLmax, lift-curve shape, polar, Cm, Mach.

The curves are JSBSim's own forces at set conditions (static sweeps, :func:`lift_curve`); the
documented values are those of ``aircraft/README.md`` (lift curve and Mach tables).
"""

from __future__ import annotations

import numpy as np
import pytest

from aoa_vs.flightgen.characterise import lift_curve
from aoa_vs.flightgen.trim import Condition, trim_flight

from .conftest import mid_condition

#: Published/textbook class values (aircraft/README.md): stall AoA deg and trimmed CLmax at
#: low speed (M 0.2).
CLASS = {
    "landing": {"alpha": (15.0, 18.0), "clmax": (2.4, 2.9)},   # slats + double-slotted flaps
    "takeoff": {"alpha": (16.0, 19.0), "clmax": (2.0, 2.5)},
    "clean": {"alpha": (13.0, 16.0), "clmax": (1.3, 1.6)},
}
LOW_MACH = 0.2


@pytest.fixture(scope="module")
def curves(rj90):
    return {reg: lift_curve(rj90, reg, mid_condition(rj90, reg, altitude_ft=5000.0),
                            mach=LOW_MACH) for reg in CLASS}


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
    # lift-curve slope at the foot of the curve: 5.2-6.7 per rad (flaps add chord)
    assert 5.2 < c.cl_alpha_per_rad(-4.0) < 6.7
    # post-stall: lift falls, drag rises steeply
    after = c.alpha_deg > c.alpha_stall_deg + 3
    assert np.all(c.cl[after] < c.cl_max - 0.1)
    i0 = int(np.argmin(np.abs(c.alpha_deg)))
    assert c.cd[after].min() > 2 * c.cd[i0]


@pytest.mark.parametrize("regime", list(CLASS))
def test_lift_curve_bends_before_the_stall(curves, regime: str) -> None:
    """aircraft/README.md: slope about -10 % at 8 deg, -20 % where the rounding starts."""
    c = curves[regime]
    foot = c.cl_alpha_per_rad(-4.0)
    assert 0.86 < c.cl_alpha_per_rad(8.0) / foot < 0.95
    # 2 deg below the stall (inside the rounding) the slope is well under 80 % of the foot's
    assert c.cl_alpha_per_rad(c.alpha_stall_deg - 2.0) / foot < 0.75
    # never steeper above the bend than at the foot: no kink upwards
    sel = (c.alpha_deg > -4.0) & (c.alpha_deg < c.alpha_stall_deg)
    assert np.all(np.gradient(c.cl[sel], np.radians(c.alpha_deg[sel])) < foot * 1.02)


def test_description_cl_max_is_what_the_model_gives(curves, rj90) -> None:
    # the crew speed programme's stall speeds come from the description's cl_max
    for regime, c in curves.items():
        assert rj90.regime(regime).cl_max == pytest.approx(c.cl_max, abs=0.015)


@pytest.fixture(scope="module")
def mach_curves(rj90):
    cond = mid_condition(rj90, "clean", altitude_ft=32000.0, kcas=270.0)
    alphas = np.arange(-4.0, 18.0 + 1e-9, 0.25)
    # Cm without the stabilizer and elevator shares: the airframe's tuck, not the Mach trim's
    return {m: lift_curve(rj90, "clean", cond, alphas, mach=m, moment_without=("Cmih", "Cmde"))
            for m in (0.2, 0.5, 0.63, 0.7, 0.75, 0.78, 0.8)}


def _at_cl(c, values, cl: float) -> float:
    upto = slice(0, c.i_max + 1)
    return float(np.interp(cl, c.cl[upto], values[upto]))


def test_lift_slope_compressibility_is_datcom(mach_curves) -> None:
    """DATCOM (Helmbold-Diederich, Prandtl-Glauert): +16.4 % at M 0.63, +27.7 % at 0.75."""
    ref = mach_curves[0.2].cl_alpha_per_rad(-1.5)
    ratio = {m: c.cl_alpha_per_rad(-1.5) / ref for m, c in mach_curves.items()}
    assert ratio[0.63] == pytest.approx(1.164, abs=0.01)
    assert ratio[0.75] == pytest.approx(1.277, abs=0.01)
    assert ratio[0.5] < ratio[0.63] < ratio[0.7] < ratio[0.75] < ratio[0.8]


def test_clmax_falls_with_mach(mach_curves) -> None:
    clmax = [c.cl_max for c in mach_curves.values()]
    assert all(a > b for a, b in zip(clmax, clmax[1:], strict=False))
    assert mach_curves[0.78].cl_max == pytest.approx(0.89, abs=0.03)
    assert mach_curves[0.78].alpha_stall_deg < 8.0


def test_drag_rise_near_the_cruise_mach(mach_curves) -> None:
    cd = {m: _at_cl(c, c.cd, 0.5) for m, c in mach_curves.items()}
    assert abs(cd[0.7] - cd[0.2]) < 0.0005          # no wave drag below M 0.7 at cruise CL
    assert 0.0005 < cd[0.75] - cd[0.7] < 0.0015      # creeping
    assert 0.0030 < cd[0.8] - cd[0.2] < 0.0060       # 30-60 counts by M 0.80
    # drag divergence (dCD/dM = 0.1) between M 0.78 and 0.82 at CL 0.5
    assert (cd[0.8] - cd[0.78]) / 0.02 > 0.08


def test_mach_tuck_is_nose_down_and_grows(mach_curves) -> None:
    cm = {m: _at_cl(c, c.cm, 0.5) for m, c in mach_curves.items()}
    shift = [cm[m] - cm[0.2] for m in (0.63, 0.7, 0.75, 0.78, 0.8)]
    assert all(s < 0 for s in shift)
    assert all(a > b for a, b in zip(shift, shift[1:], strict=False))
    assert -0.04 < shift[-1] < -0.015


def test_mach_trim_cancels_the_tuck_at_cruise_lift(rj90, mach_curves) -> None:
    fdm = trim_flight(rj90, "clean", Condition(70000, 25, 32000.0, 250.0), 100.0).fdm

    def trim_deg(mach: float) -> float:
        fdm["ic/mach"] = mach
        fdm.run_ic()
        return fdm["fcs/mach-trim-deg"]

    assert trim_deg(0.6) == 0.0
    # nose up (negative); its moment Cm_ih x trim cancels the tuck beyond M 0.6 at CL 0.5
    cm = {m: _at_cl(c, c.cm, 0.5) for m, c in mach_curves.items()}
    tuck = cm[0.78] - float(np.interp(0.6, [0.5, 0.63], [cm[0.5], cm[0.63]]))
    assert -4.54 * np.radians(trim_deg(0.78)) == pytest.approx(-tuck, rel=0.15)


def test_high_lift_ordering(curves) -> None:
    assert (curves["landing"].cl_max > curves["takeoff"].cl_max
            > curves["clean"].cl_max + 0.5)
    cl0 = {k: float(np.interp(0.0, c.alpha_deg, c.cl)) for k, c in curves.items()}
    assert cl0["landing"] > cl0["takeoff"] + 0.2 > cl0["clean"] + 0.6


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
