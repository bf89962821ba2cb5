"""Characterise an aircraft description and write its figures table into aircraft/README.md.

    .venv/bin/python aircraft/characterise.py [rj90] [--print]

For every regime: the static lift curve (stall AoA, CLmax, 1-g stall speeds), trims at the
corners of the envelope (light/heavy x fore/aft CG x slow/fast), the dynamic modes at the four
weight/CG corners (mid speed, level flight) against the MIL-F-8785C Level 1 bounds, and 100 s
doublet flights in light and moderate Dryden turbulence. The table replaces the block between
the ``characterise:<name>`` markers in ``aircraft/README.md`` (atomic write); ``--print`` only
prints it. Deterministic: the same model gives the same table.
"""

from __future__ import annotations

import argparse
import itertools
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

from aoa_vs.errors import AoaVsError
from aoa_vs.fileio import write_text_atomic
from aoa_vs.flightgen import characterise as ch
from aoa_vs.flightgen import conditions as cond
from aoa_vs.flightgen.airframe import Airframe, Regime, load_airframe
from aoa_vs.flightgen.trim import Condition, trim_flight

README = Path(__file__).resolve().parent / "README.md"


def _mid(r) -> float:
    return 0.5 * (r.lo + r.hi)


def _mid_condition(reg: Regime, altitude_ft: float) -> Condition:
    """Mid weight, CG and speed of the regime, at the given altitude."""
    return Condition(_mid(reg.gross_weight_lbs), _mid(reg.cg_pct_mac), altitude_ft,
                     _mid(reg.kcas))


def _head(*columns: str) -> list[str]:
    """Header and separator lines of a Markdown table."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _span(values: list[float], fmt: str = "{:.1f}") -> str:
    """'lo .. hi' of the values a fit produced (NaN = mode not separated; none -> n/a)."""
    values = [v for v in values if not math.isnan(v)]
    if not values:
        return "n/a"
    lo, hi = min(values), max(values)
    return fmt.format(lo) if math.isclose(lo, hi, abs_tol=1e-9) else \
        f"{fmt.format(lo)} .. {fmt.format(hi)}"


#: The low-speed tables' Mach: stall AoA, CLmax and stall speeds are read there.
LOW_SPEED_MACH = 0.2
#: Mach numbers of the compressibility table (clean configuration).
MACH_TABLE = (0.2, 0.4, 0.5, 0.63, 0.7, 0.75, 0.78, 0.8)
#: Where the compressible lift slope is read: the foot of the curve, below the bend at every
#: Mach of the table (the linear range shortens with Mach).
SLOPE_AT_DEG = -1.5


def corners(reg: Regime, speeds: bool) -> list[Condition]:
    """Light/heavy x fore/aft CG x (slowest flown at that weight, fastest) at mid altitude.

    The slowest speed of a weight is VREF (landing) or V2 (take-off) when the description gives
    the regime's CLmax, the lower end of the speed range otherwise; without ``speeds``: the
    middle of the speed range.
    """
    alt = _mid(reg.altitude_ft)
    out = []
    for w, cg in itertools.product((reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi),
                                   (reg.cg_pct_mac.lo, reg.cg_pct_mac.hi)):
        v = (cond.slowest_kcas(reg, w), reg.kcas.hi) if speeds else (_mid(reg.kcas),)
        out += [Condition(w, cg, alt, k) for k in v]
    return out


def cruise_corners(reg: Regime) -> list[Condition]:
    """Light/heavy x fore/aft CG x (FL at the band's floor, fastest Mach; the weight's ceiling
    in the band, slowest Mach), ISA: the corners of the cruise draws."""
    band = reg.cruise
    if band is None or reg.wing_area_ft2 is None:
        return []
    out = []
    for w, cg in itertools.product((reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi),
                                   (reg.cg_pct_mac.lo, reg.cg_pct_mac.hi)):
        low = band.altitude_ft.lo
        high = cond.cruise_ceiling_ft(band, reg, w, 0.0)
        for h, which in ((low, 1), (high, 0)):
            m = cond.cruise_mach_limits(band, reg, w, h, 0.0)[which]
            out.append(Condition(w, cg, h, cond.cas_from_mach(m, cond.pressure_psf(h))))
    return out


def _low_speed_curve(af: Airframe, reg: Regime) -> ch.LiftCurve:
    c = _mid_condition(reg, reg.altitude_ft.lo)
    return ch.lift_curve(af, reg.name, c, mach=LOW_SPEED_MACH)


def static_rows(af: Airframe) -> list[str]:
    out = _head("regime", "flap/slat deg", "stall AoA deg", "CLmax", "Vs1g KCAS (light/heavy)",
                "speed range KCAS", "min speed / Vs1g", "CL monotonic -6 deg..stall")
    for reg in af.regimes:
        lc = _low_speed_curve(af, reg)
        area = trim_flight(af, reg.name, _mid_condition(reg, reg.altitude_ft.lo),
                           100.0).fdm["metrics/Sw-sqft"]
        weights = (reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi)
        vs = [ch.stall_speed_kcas(area, w, lc.cl_max) for w in weights]
        slow = [cond.slowest_kcas(reg, w) for w in weights]
        out.append(
            f"| {reg.name} | {reg.flap_deg:g}/{reg.slat_deg:g} | {lc.alpha_stall_deg:.2f} | "
            f"{lc.cl_max:.2f} | {vs[0]:.0f} / {vs[1]:.0f} | {reg.kcas.lo:g} .. {reg.kcas.hi:g} | "
            f"{slow[1] / vs[1]:.2f} (heavy) .. {slow[0] / vs[0]:.2f} (light) | "
            f"{'yes' if lc.monotonic_between(-6, lc.alpha_stall_deg) else 'NO'} |")
    return out


def _trim_row(af: Airframe, reg: Regime, label: str, conds: list[Condition]) -> str:
    res, fails = [], []
    for c in conds:
        try:
            res.append(trim_flight(af, reg.name, c, 100.0))
        except AoaVsError as exc:
            fails.append(str(exc))
    if not res:
        return f"| {label} | 0/{len(fails)} | | | | | |"
    return (f"| {label} | {len(res)}/{len(res) + len(fails)} | "
            f"{_span([t.alpha_deg for t in res])} | {_span([t.stabilizer_deg for t in res])} | "
            f"{_span([t.elevator_deg for t in res])} | "
            f"{_span([t.throttle_norm for t in res], '{:.2f}')} | "
            f"{_span([t.gamma_deg for t in res])} |")


def trim_rows(af: Airframe) -> list[str]:
    out = _head("regime", "trims", "AoA deg", "stabilizer deg", "elevator deg", "throttle",
                "gamma deg")
    for reg in af.regimes:
        out.append(_trim_row(af, reg, reg.name, corners(reg, speeds=True)))
        cruise = cruise_corners(reg)
        if cruise:
            out.append(_trim_row(af, reg, f"{reg.name} (cruise)", cruise))
    return out


def crew_speed_rows(af: Airframe) -> list[str]:
    """Trimmed AoA and pitch attitude at the crew speeds (weights x CGs x additives)."""
    out = _head("regime", "speed", "KCAS", "AoA deg", "pitch attitude deg")
    for reg in af.regimes:
        if reg.name not in ("landing", "takeoff") or reg.cl_max is None \
                or reg.wing_area_ft2 is None:
            continue
        if reg.name == "landing":
            factor, label, adds = cond.VREF_FACTOR, "VREF", (5.0, 15.0)
        else:
            factor, label, adds = cond.V2_FACTOR, "V2", (10.0, 20.0)
        w3 = (reg.gross_weight_lbs.lo, _mid(reg.gross_weight_lbs), reg.gross_weight_lbs.hi)
        for add in (0.0, *adds):
            trims, n = [], 0
            for w, cg in itertools.product(w3, (reg.cg_pct_mac.lo, reg.cg_pct_mac.hi)):
                v = factor * cond.stall_speed_kcas(reg.wing_area_ft2, w, reg.cl_max) + add
                n += 1
                try:  # JSBSim's trim fails erratically at some CGs of the stock models
                    trims.append(trim_flight(af, reg.name,
                                             Condition(w, cg, reg.altitude_ft.lo, v), 100.0))
                except AoaVsError:
                    pass
            if not trims:
                out.append(f"| {reg.name} | {label} + {add:g} kt (0/{n} trim) | | | |")
                continue
            count = "" if len(trims) == n else f" ({len(trims)}/{n} trim)"
            out.append(f"| {reg.name} | {label} + {add:g} kt{count} | "
                       f"{_span([t.kcas for t in trims], '{:.0f}')} | "
                       f"{_span([t.alpha_deg for t in trims])} | "
                       f"{_span([t.theta_deg for t in trims])} |")
    return out


def _mach_curves(af: Airframe, machs: tuple[float, ...], step_deg: float = 0.25
                 ) -> dict[float, ch.LiftCurve]:
    """Clean-configuration static lift curves at ``machs``, at the cruise band's mid
    altitude, mid weight/CG."""
    reg = af.regime("clean")
    band = reg.cruise
    alt = _mid(band.altitude_ft) if band is not None else reg.altitude_ft.hi
    c = Condition(_mid(reg.gross_weight_lbs), _mid(reg.cg_pct_mac), alt, _mid(reg.kcas))
    alphas = np.arange(-4.0, 18.0 + 1e-9, step_deg)
    without = tuple(n for n in ("Cmih", "Cmde") if af.has_stabilizer)
    return {m: ch.lift_curve(af, "clean", c, alphas, mach=m, moment_without=without)
            for m in machs}


def _alpha_at_share(lc: ch.LiftCurve, share: float) -> float:
    """AoA of ``share`` x CLmax on the lift curve's rising branch."""
    upto = slice(0, lc.i_max + 1)
    return float(np.interp(share * lc.cl_max, lc.cl[upto], lc.alpha_deg[upto]))


def _clmax_share(lc: ch.LiftCurve, alpha_deg: float) -> float:
    """CL(``alpha_deg``) / CLmax."""
    return float(np.interp(alpha_deg, lc.alpha_deg, lc.cl)) / lc.cl_max


def alpha_limit_rows(af: Airframe) -> list[str]:
    """The clean AoA limit's Mach schedule (the description's) against the AoA of the same
    share of each Mach's CLmax as the low-speed limit (``max_alpha_deg`` at M 0.2)."""
    lim = af.regime("clean").limits
    curves = _mach_curves(af, (LOW_SPEED_MACH, *lim.max_alpha_mach), step_deg=0.1)
    share = _clmax_share(curves[LOW_SPEED_MACH], lim.max_alpha_deg)
    out = _head("Mach", "stall AoA deg", "CLmax", "AoA limit deg (description)",
                f"AoA at {share:.3f} CLmax deg")
    for m in lim.max_alpha_mach:
        lc = curves[m]
        out.append(f"| {m:.2f} | {lc.alpha_stall_deg:.1f} | {lc.cl_max:.3f} | "
                   f"{lim.max_alpha_at(m):.2f} | {_alpha_at_share(lc, share):.2f} |")
    return out


def flap_alpha_limit_rows(af: Airframe) -> list[str]:
    """Each flap regime's AoA limit (the description's) against the AoA of the clean
    low-speed limit's share of that regime's CLmax (M 0.2, mid weight/CG/altitude/speed)."""
    clean = af.regime("clean")
    share = _clmax_share(_mach_curves(af, (LOW_SPEED_MACH,), step_deg=0.1)[LOW_SPEED_MACH],
                         clean.limits.max_alpha_deg)
    out = _head("regime", "flap deg", "stall AoA deg", "CLmax", "AoA limit deg (description)",
                "its share of CLmax", f"AoA at {share:.3f} CLmax deg")
    alphas = np.arange(-4.0, 24.0 + 1e-9, 0.1)
    for reg in af.regimes:
        if reg.name == "clean":
            continue
        c = Condition(_mid(reg.gross_weight_lbs), _mid(reg.cg_pct_mac), _mid(reg.altitude_ft),
                      _mid(reg.kcas))
        lc = ch.lift_curve(af, reg.name, c, alphas, mach=LOW_SPEED_MACH)
        lim = reg.limits.max_alpha_deg
        out.append(f"| {reg.name} | {reg.flap_deg:g} | {lc.alpha_stall_deg:.1f} | "
                   f"{lc.cl_max:.3f} | {lim:.2f} | {_clmax_share(lc, lim):.3f} | "
                   f"{_alpha_at_share(lc, share):.2f} |")
    return out


def mach_rows(af: Airframe) -> list[str]:
    """Clean-configuration compressibility at the cruise band's mid altitude, mid weight/CG."""
    curves = _mach_curves(af, MACH_TABLE)
    ref = curves[MACH_TABLE[0]]

    def at_cl(lc: ch.LiftCurve, values: np.ndarray, cl: float) -> float:
        upto = slice(0, lc.i_max + 1)
        return float(np.interp(cl, lc.cl[upto], values[upto]))

    out = _head("Mach", f"CL_alpha / CL_alpha(M 0.2) at {SLOPE_AT_DEG:g} deg", "stall AoA deg",
                "CLmax", "CD at CL 0.5", "Cm shift at CL 0.5")
    for m, lc in curves.items():
        ratio = lc.cl_alpha_per_rad(SLOPE_AT_DEG) / ref.cl_alpha_per_rad(SLOPE_AT_DEG)
        out.append(f"| {m:.2f} | {ratio:.3f} | "
                   f"{lc.alpha_stall_deg:.2f} | {lc.cl_max:.2f} | {at_cl(lc, lc.cd, 0.5):.4f} | "
                   f"{at_cl(lc, lc.cm, 0.5) - at_cl(ref, ref.cm, 0.5):+.4f} |")
    return out


def cruise_mid(reg: Regime, speeds: bool = False) -> list[Condition]:
    """Mid cruise: the band's mid altitude at M 0.76 (the four weight/CG corners, or the middle
    weight and CG), ISA."""
    band = reg.cruise
    if band is None:
        return []
    alt = _mid(band.altitude_ft)
    kcas = cond.cas_from_mach(0.76, cond.pressure_psf(alt))
    if speeds:
        return [Condition(_mid(reg.gross_weight_lbs), _mid(reg.cg_pct_mac), alt, kcas)]
    return [Condition(w, cg, alt, kcas)
            for w, cg in itertools.product((reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi),
                                           (reg.cg_pct_mac.lo, reg.cg_pct_mac.hi))]


def mode_rows(af: Airframe) -> list[str]:
    out = _head("regime", "SP omega rad/s", "SP zeta", "CAP", "phugoid period s", "phugoid zeta",
                "Dutch roll omega rad/s", "DR zeta", "roll tau s", "spiral T2 s", "Level 1")
    for reg in af.regimes:
        out.append(_mode_row(af, reg, reg.name, corners(reg, speeds=False)))
        cruise = cruise_mid(reg)
        if cruise:
            out.append(_mode_row(af, reg, f"{reg.name} (cruise M 0.76)", cruise))
    return out


def _mode_row(af: Airframe, reg: Regime, label: str, corners_: list[Condition]) -> str:
    lv = ch.LEVEL1[reg.name]
    sp_w, sp_z, cap, ph_t, ph_z, dr_w, dr_z, roll, spiral = ([] for _ in range(9))
    for c in corners_:
        try:
            lon = ch.longitudinal_modes(af, reg.name, c)
            lat = ch.lateral_modes(af, reg.name, c)
        except AoaVsError:  # a corner that does not trim in level flight: reported below
            continue
        sp, ph = lon["short_period"], lon["phugoid"]
        sp_w.append(sp.omega_rad_s)
        sp_z.append(sp.zeta)
        cap.append(lon["cap"])
        ph_t.append(ph.period_s if len(ph.eigenvalues) == 2 and ph.eigenvalues[0].imag
                    else math.nan)
        ph_z.append(ph.zeta)
        dr = lat.get("dutch_roll")
        dr_w.append(dr.omega_rad_s if dr else math.nan)
        dr_z.append(dr.zeta if dr else math.nan)
        roll.append(lat["roll"].time_constant_s if "roll" in lat else math.nan)
        s = lat["spiral"].eigenvalues[0].real if "spiral" in lat else math.nan
        spiral.append(math.log(2) / s if s > 0 else math.inf if s <= 0 else math.nan)
    ok = (all(lv["sp_zeta"][0] <= z <= lv["sp_zeta"][1] for z in sp_z)
          and all(lv["cap"][0] <= x <= lv["cap"][1] for x in cap)
          and all(z >= lv["ph_zeta_min"] for z in ph_z)
          and all(z >= lv["dr_zeta_min"] and w >= lv["dr_omega_min"]
                  and z * w >= lv["dr_zeta_omega_min"] for z, w in zip(dr_z, dr_w, strict=True))
          and all(t <= lv["roll_tau_max_s"] for t in roll)
          and all(t >= lv["spiral_t2_min_s"] for t in spiral))
    if not sp_w:
        return f"| {label} | no corner trims in level flight |" + " |" * 9
    ok = ok and len(sp_w) == len(corners_)
    spiral_txt = ("stable" if all(math.isinf(t) for t in spiral)
                  else _span([t for t in spiral if math.isfinite(t)], "{:.0f}"))
    name = label if len(sp_w) == len(corners_) else f"{label} ({len(sp_w)}/4 trim)"
    return (f"| {name} | {_span(sp_w, '{:.2f}')} | {_span(sp_z, '{:.2f}')} | "
            f"{_span(cap, '{:.2f}')} | {_span(ph_t, '{:.0f}')} | {_span(ph_z, '{:.3f}')} | "
            f"{_span(dr_w, '{:.2f}')} | {_span(dr_z, '{:.2f}')} | {_span(roll, '{:.2f}')} | "
            f"{spiral_txt} | {'yes' if ok else 'NO'} |")


def doublet_rows(af: Airframe) -> list[str]:
    out = _head("regime", "turbulence", "AoA range deg", "max bank deg", "KCAS range",
                "stabilizer travel deg", "controlled")
    cases = []
    for reg in af.regimes:
        cases.append((reg, reg.name, _mid_condition(reg, reg.altitude_ft.hi)))
        cases += [(reg, f"{reg.name} (cruise M 0.76)", c) for c in cruise_mid(reg, True)]
    for reg, label, c in cases:
        for turb in ("light", "moderate"):
            d = ch.fly_doublets(af, reg.name, c, turb, seed=7)
            out.append(
                f"| {label} | {turb} | {d.alpha_min_deg:.1f} .. {d.alpha_max_deg:.1f} | "
                f"{d.bank_max_deg:.1f} | {d.kcas_min:.0f} .. {d.kcas_max:.0f} | "
                f"{d.stabilizer_span_deg:.2f} | {'yes' if d.controlled else 'NO: ' + d.reason} |")
    return out


def table(af: Airframe) -> str:
    parts = [
        f"Figures of `{af.name}` produced by `aircraft/characterise.py {af.name}` "
        "(do not edit by hand).",
        "", f"Static lift curve at M {LOW_SPEED_MACH:g} (trimmed stabilizer, elevator neutral, "
        "mid weight/CG; min speed: the slowest flown at that weight, VREF / V2 where the "
        "description gives CLmax):", "",
        *static_rows(af),
        "", "Trim at the envelope corners (light/heavy x fore/aft CG x slowest flown at that "
        "weight/fastest; cruise: the band's floor at the fastest Mach and the weight's ceiling "
        "at the slowest), regime flight-path angle:", "", *trim_rows(af),
        *(["", "Crew speeds (aoa_vs/flightgen/conditions.py): trimmed AoA and pitch attitude "
           "at light/mid/heavy x fore/aft CG, lowest altitude of the regime:", "",
           *crew_rows] if (crew_rows := crew_speed_rows(af))[2:] else []),
        *(["", "Compressibility, clean configuration (static sweeps at the cruise band's mid "
           "altitude; Cm shift: the airframe's, stabilizer and elevator moments left out, so "
           "without the Mach trim, against M 0.2 at the same CL):", "",
           *mach_rows(af)] if af.regime("clean").cruise is not None else []),
        *(["", "Clean AoA limit by Mach (the flight generator rejects a flight whose AoA, "
           "filtered, passes it): the description's schedule against the AoA of the same "
           "share of each Mach's CLmax as the low-speed limit:", "",
           *alpha_limit_rows(af), "", "Flap regimes' AoA limits (M 0.2) against the AoA of "
           "the clean low-speed limit's share of their CLmax:", "",
           *flap_alpha_limit_rows(af)] if af.regime("clean").limits.scheduled else []),
        "", "Dynamic modes at the four weight/CG corners, mid speed, level flight (auto-trim "
        "off, yaw damper on), fitted to the free response after a 1 s pulse:", "",
        *mode_rows(af),
        "", "100 s of stick, wheel and pedal doublets (attitude-hold pilot, fixed throttle, "
        "Dryden/MIL-F-8785C turbulence, seed 7, mid weight/CG/speed):", "",
        *doublet_rows(af),
    ]
    return "\n".join(parts)


def replace_block(text: str, name: str, block: str) -> str:
    begin, end = f"<!-- characterise:{name}:begin -->", f"<!-- characterise:{name}:end -->"
    pattern = re.compile(re.escape(begin) + ".*?" + re.escape(end), re.S)
    new = f"{begin}\n{block}\n{end}"
    if not pattern.search(text):
        raise SystemExit(f"{README}: no '{begin}' ... '{end}' block to replace")
    return pattern.sub(lambda _m: new, text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("aircraft", nargs="?", default="rj90")
    ap.add_argument("--print", action="store_true", help="print the table, do not edit README")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    block = table(load_airframe(args.aircraft))
    if args.print:
        print(block)
    else:
        write_text_atomic(README, replace_block(README.read_text(encoding="utf-8"),
                                                args.aircraft, block))
        print(f"updated {README} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
