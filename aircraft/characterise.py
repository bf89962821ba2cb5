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

from aoa_vs.errors import AoaVsError
from aoa_vs.fileio import write_text_atomic
from aoa_vs.flightgen import characterise as ch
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


def _corners(reg: Regime, speeds: bool) -> list[Condition]:
    w = (reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi)
    cg = (reg.cg_pct_mac.lo, reg.cg_pct_mac.hi)
    v = (reg.kcas.lo, reg.kcas.hi) if speeds else (_mid(reg.kcas),)
    alt = _mid(reg.altitude_ft)
    return [Condition(a, b, alt, c) for a, b, c in itertools.product(w, cg, v)]


def static_rows(af: Airframe) -> list[str]:
    out = _head("regime", "flap/slat deg", "stall AoA deg", "CLmax", "Vs1g KCAS (light/heavy)",
                "speed range KCAS", "min speed / Vs1g", "CL monotonic -6 deg..stall")
    for reg in af.regimes:
        c = _mid_condition(reg, _mid(reg.altitude_ft))
        lc = ch.lift_curve(af, reg.name, c)
        area = trim_flight(af, reg.name, c, 100.0).fdm["metrics/Sw-sqft"]
        vs = [ch.stall_speed_kcas(area, w, lc.cl_max)
              for w in (reg.gross_weight_lbs.lo, reg.gross_weight_lbs.hi)]
        out.append(
            f"| {reg.name} | {reg.flap_deg:g}/{reg.slat_deg:g} | {lc.alpha_stall_deg:.2f} | "
            f"{lc.cl_max:.2f} | {vs[0]:.0f} / {vs[1]:.0f} | {reg.kcas.lo:g} .. {reg.kcas.hi:g} | "
            f"{reg.kcas.lo / vs[1]:.2f} (heavy) .. {reg.kcas.lo / vs[0]:.2f} (light) | "
            f"{'yes' if lc.monotonic_between(-6, lc.alpha_stall_deg) else 'NO'} |")
    return out


def trim_rows(af: Airframe) -> list[str]:
    out = _head("regime", "trims", "AoA deg", "stabilizer deg", "elevator deg", "throttle",
                "gamma deg")
    for reg in af.regimes:
        res, fails = [], []
        for c in _corners(reg, speeds=True):
            try:
                res.append(trim_flight(af, reg.name, c, 100.0))
            except AoaVsError as exc:
                fails.append(str(exc))
        if not res:
            out.append(f"| {reg.name} | 0/{len(fails)} | | | | | |")
            continue
        out.append(
            f"| {reg.name} | {len(res)}/{len(res) + len(fails)} | "
            f"{_span([t.alpha_deg for t in res])} | {_span([t.stabilizer_deg for t in res])} | "
            f"{_span([t.elevator_deg for t in res])} | "
            f"{_span([t.throttle_norm for t in res], '{:.2f}')} | "
            f"{_span([t.gamma_deg for t in res])} |")
    return out


def mode_rows(af: Airframe) -> list[str]:
    out = _head("regime", "SP omega rad/s", "SP zeta", "CAP", "phugoid period s", "phugoid zeta",
                "Dutch roll omega rad/s", "DR zeta", "roll tau s", "spiral T2 s", "Level 1")
    for reg in af.regimes:
        lv = ch.LEVEL1[reg.name]
        sp_w, sp_z, cap, ph_t, ph_z, dr_w, dr_z, roll, spiral = ([] for _ in range(9))
        corners = _corners(reg, speeds=False)
        for c in corners:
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
                      and z * w >= lv["dr_zeta_omega_min"] for z, w in zip(dr_z, dr_w,
                                                                          strict=True))
              and all(t <= lv["roll_tau_max_s"] for t in roll)
              and all(t >= lv["spiral_t2_min_s"] for t in spiral))
        if not sp_w:
            out.append(f"| {reg.name} | no corner trims in level flight |" + " |" * 9)
            continue
        ok = ok and len(sp_w) == len(corners)
        spiral_txt = ("stable" if all(math.isinf(t) for t in spiral)
                      else _span([t for t in spiral if math.isfinite(t)], "{:.0f}"))
        name = reg.name if len(sp_w) == len(corners) else f"{reg.name} ({len(sp_w)}/4 trim)"
        out.append(
            f"| {name} | {_span(sp_w, '{:.2f}')} | {_span(sp_z, '{:.2f}')} | "
            f"{_span(cap, '{:.2f}')} | {_span(ph_t, '{:.0f}')} | {_span(ph_z, '{:.3f}')} | "
            f"{_span(dr_w, '{:.2f}')} | {_span(dr_z, '{:.2f}')} | {_span(roll, '{:.2f}')} | "
            f"{spiral_txt} | {'yes' if ok else 'NO'} |")
    return out


def doublet_rows(af: Airframe) -> list[str]:
    out = _head("regime", "turbulence", "AoA range deg", "max bank deg", "KCAS range",
                "stabilizer travel deg", "controlled")
    for reg in af.regimes:
        c = _mid_condition(reg, reg.altitude_ft.hi)
        for turb in ("light", "moderate"):
            d = ch.fly_doublets(af, reg.name, c, turb, seed=7)
            out.append(
                f"| {reg.name} | {turb} | {d.alpha_min_deg:.1f} .. {d.alpha_max_deg:.1f} | "
                f"{d.bank_max_deg:.1f} | {d.kcas_min:.0f} .. {d.kcas_max:.0f} | "
                f"{d.stabilizer_span_deg:.2f} | {'yes' if d.controlled else 'NO: ' + d.reason} |")
    return out


def table(af: Airframe) -> str:
    parts = [
        f"Figures of `{af.name}` produced by `aircraft/characterise.py {af.name}` "
        "(do not edit by hand).",
        "", "Static lift curve (trimmed stabilizer, elevator neutral, mid weight/CG):", "",
        *static_rows(af),
        "", "Trim at the envelope corners (light/heavy x fore/aft CG x slowest/fastest), "
        "regime flight-path angle:", "", *trim_rows(af),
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
