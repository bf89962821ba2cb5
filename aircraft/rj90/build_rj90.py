"""Write the rj90 JSBSim files (``rj90.xml``, ``Engines/rj90_tf14k.xml``) from the parameters below.

The aerodynamic tables are computed from a small parametric model, one set of numbers per
flap/slat configuration (lift-curve slope, zero-AoA lift, CLmax, rounding, negative-stall
onset, drag polar, pitching moment); every number is explained in ``aircraft/README.md``.
Run ``python aircraft/rj90/build_rj90.py`` after changing a parameter; a test checks that the
committed XML equals what this script writes, so the tables never drift from their source.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, replace
from pathlib import Path

HERE = Path(__file__).resolve().parent

# --- geometry (ft, in) and mass ----------------------------------------------------------------
S_FT2, B_FT, CBAR_FT = 783.0, 85.3, 10.0           # E175-class wing: 72.7 m^2, 26.0 m span
LEMAC_IN, MAC_IN = 540.0, 120.0
XREF_IN = LEMAC_IN + 0.25 * MAC_IN                 # AERORP at the quarter chord (570 in)
HTAIL_FT2, HTAIL_ARM_FT = 196.0, 48.0
VTAIL_FT2, VTAIL_ARM_FT = 170.0, 45.0
EMPTY_LBS, EMPTY_CG_X_IN = 47000.0, LEMAC_IN + 0.22 * MAC_IN
INERTIA_EMPTY = {"ixx": 170000.0, "iyy": 520000.0, "izz": 660000.0, "ixz": 8000.0}

# --- aerodynamic derivatives (per rad unless said) -------------------------------------------
A_TAIL, ETA_TAIL = 4.2, 0.9                        # tail lift slope, dynamic-pressure ratio
VH = HTAIL_FT2 * HTAIL_ARM_FT / (S_FT2 * CBAR_FT)  # tail volume (1.20)
CM_IH = -A_TAIL * ETA_TAIL * VH                    # stabilizer effectiveness (-4.54)
CL_IH = A_TAIL * ETA_TAIL * HTAIL_FT2 / S_FT2      # (0.95)
TAU_ELEV = 0.45                                    # elevator effectiveness vs all-moving tail
CM_DE, CL_DE = TAU_ELEV * CM_IH, TAU_ELEV * CL_IH
CMQ, CMADOT, CLQ, CLADOT = -48.0, -16.0, 4.5, 1.5
X_NP_MAC = 0.50                                    # stick-fixed neutral point, fraction of MAC
CYB, CYDR = -0.90, 0.20
CLB, CLP, CLR, CLDA, CLDR = -0.10, -0.45, 0.15, 0.12, 0.010
CNB, CNP, CNR, CNDR, CNDA = 0.13, -0.04, -0.22, -0.090, -0.006
CD_GEAR = 0.022
ASPECT = B_FT**2 / S_FT2

# --- surfaces --------------------------------------------------------------------------------
ELEV_UP_DEG, ELEV_DN_DEG = -25.0, 20.0
STAB_NOSE_UP_DEG, STAB_NOSE_DN_DEG = -12.0, 4.0    # THS travel; positive = trailing edge down
AIL_DEG, RUD_DEG = 20.0, 25.0
FLAP_DETENTS = ((0.0, 0.0), (20.0, 10.0), (40.0, 8.0))   # (deg, seconds from previous)
SLAT_DETENTS = ((0.0, 0.0), (25.0, 8.0))
AUTOTRIM_GAIN, AUTOTRIM_RATE_DPS, AUTOTRIM_DEADBAND_DEG = 0.08, 0.3, 0.4
AUTOTRIM_AUTHORITY_DEG, AUTOTRIM_MIN_AGL_FT = 6.0, 50.0
STAB_RATE_DPS, ELEV_RATE_DPS = 0.5, 40.0


@dataclass(frozen=True)
class Config:
    """Aerodynamics of one flap/slat setting at low speed (M_REF; lift per deg, AoA in deg)."""

    flap_deg: float
    slat_deg: float
    cl0: float          # CL at AoA 0 (body axis; includes wing incidence)
    a_per_deg: float    # lift-curve slope at the foot of the curve (below the bend)
    clmax: float
    round_deg: float    # width of the rounding below stall
    neg_lin_deg: float  # end of the linear range at negative AoA
    cd0: float
    k_ind: float        # induced-drag factor 1/(pi A e)
    cl_md: float        # CL of minimum drag
    cm0: float          # pitching moment at AoA 0 about the quarter chord
    post_drop: float    # CL lost just past stall

    @property
    def alpha_zero_lift_deg(self) -> float:
        return -self.cl0 / self.a_per_deg

    @property
    def alpha_lin_deg(self) -> float:
        """End of the (bending) linear range, where the rounding to CLmax starts.

        CL(alpha_s) = CLmax with the bend (slope falling to 1 - BEND_DROP over the bend) and the
        rounding (slope falling linearly to 0 over ``round_deg``) solved in closed form.
        """
        c = BEND_DROP * BEND_FRACTION / 3.0
        x = (self.clmax - self.cl0 - (1 - BEND_DROP) * self.a_per_deg * self.round_deg / 2
             ) / self.a_per_deg
        return (x - c * self.alpha_zero_lift_deg) / (1.0 - c)

    @property
    def alpha_bend_deg(self) -> float:
        """Where the slope starts to fall (BEND_FRACTION of the way from zero lift)."""
        a0, al = self.alpha_zero_lift_deg, self.alpha_lin_deg
        return al - BEND_FRACTION * (al - a0)

    @property
    def alpha_stall_deg(self) -> float:
        return self.alpha_lin_deg + self.round_deg


def _k(e: float) -> float:
    return 1.0 / (math.pi * ASPECT * e)


#: The lift-curve bend (aircraft/README.md, "Lift curve"): over the upper BEND_FRACTION of the
#: AoA range from zero lift to the end of the linear range the slope falls quadratically, to
#: 1 - BEND_DROP of its foot value; the rounding then takes it to zero at CLmax. Gives about
#: -10 % at 8 deg and -20 % at the end of the linear range in every configuration.
BEND_FRACTION, BEND_DROP = 0.74, 0.20

CONFIGS = (
    Config(0, 0, 0.25, 0.094, 1.45, 2.5, -14.0, 0.0255, _k(0.78), 0.15, -0.11, 0.30),
    Config(20, 0, 0.78, 0.100, 1.90, 3.0, -12.0, 0.0555, _k(0.72), 0.45, -0.21, 0.35),
    Config(40, 0, 1.09, 0.108, 2.20, 3.0, -11.0, 0.1105, _k(0.68), 0.95, -0.33, 0.40),
    Config(0, 25, 0.22, 0.096, 2.05, 4.0, -14.0, 0.0350, _k(0.78), 0.15, -0.09, 0.35),
    Config(20, 25, 0.75, 0.108, 2.35, 3.5, -12.0, 0.0635, _k(0.70), 0.45, -0.19, 0.40),
    Config(40, 25, 1.05, 0.112, 2.62, 3.0, -12.0, 0.1185, _k(0.68), 0.95, -0.31, 0.45),
)
CMA_PER_DEG = -(X_NP_MAC - 0.25) * 5.6 / 57.29578   # -SM_ref * CL_alpha(aircraft)

ALPHAS = ([-90, -60, -45, -35, -30, -25] + list(range(-22, 31)) + [32, 35, 40, 45, 50, 60, 75, 90])

# --- compressibility (clean wing; flaps and slats are never out above M 0.35) -------------------
#: False builds the model without compressibility of lift and moment (the tables hold the
#: low-speed values at every Mach; the drag rise stays): kept for before/after studies.
MACH_EFFECTS = True
M_REF = 0.20                       # the low-speed tables hold at this Mach (approach)
SWEEP_HALF_CHORD_DEG = 22.0        # E175-class wing: ~25 deg at the quarter chord
KAPPA = 0.95                       # section lift slope / 2 pi (DATCOM)
CM0_WING = -0.05                   # camber moment of the clean wing (x K(M) with Mach)
MACHS = (0.0, 0.2, 0.3, 0.4, 0.5, 0.55, 0.6, 0.65, 0.7, 0.74, 0.78, 0.8, 0.82, 0.85, 0.9, 1.0)
M_SHOCK = 0.82                     # above it the lift slope falls (shock-induced separation)
#: Clean 1-g CLmax (the peak of the lift curve) against Mach: the low-speed value to M 0.25,
#: then falling with the shock-induced separation that bounds transport buffet boundaries.
CLMAX_CLEAN_MACH = ((0.25, 1.45), (0.4, 1.40), (0.5, 1.31), (0.6, 1.19), (0.7, 1.06),
                    (0.75, 0.98), (0.8, 0.90), (0.85, 0.80), (0.9, 0.70), (1.0, 0.60))
#: Korn's drag-divergence Mach (technology factor, thickness) and Lock's fourth-power rise.
KORN_KAPPA, THICKNESS = 0.90, 0.11
SWEEP_QUARTER_CHORD_DEG = 25.0
#: Aft shift of the wing's aerodynamic centre with Mach (fraction of MAC): Mach tuck.
AC_SHIFT_MACH = ((0.0, 0.0), (0.68, 0.0), (0.72, 0.003), (0.76, 0.008), (0.78, 0.012),
                 (0.8, 0.018), (0.82, 0.026), (0.85, 0.042), (0.9, 0.07), (1.0, 0.10))


#: Mach trim: from this Mach, at this (cruise) CL, the stabilizer cancels the tuck.
MACH_TRIM_FROM, MACH_TRIM_CL = 0.60, 0.50


def _interp(pts, x: float) -> float:
    if x <= pts[0][0]:
        return pts[0][1]
    for (x0, y0), (x1, y1) in zip(pts, pts[1:], strict=False):
        if x <= x1:
            return y0 + (y1 - y0) * (x - x0) / (x1 - x0)
    return pts[-1][1]


def lift_slope_per_rad(mach: float) -> float:
    """Wing lift-curve slope, DATCOM 4.1.3.2 (Helmbold-Diederich with Prandtl-Glauert beta)."""
    m = min(mach, M_SHOCK)
    b2 = 1.0 - m * m
    t2 = math.tan(math.radians(SWEEP_HALF_CHORD_DEG)) ** 2
    a = 2 * math.pi * ASPECT / (2 + math.sqrt(4 + ASPECT**2 * b2 / KAPPA**2 * (1 + t2 / b2)))
    if mach > M_SHOCK:  # past the shock onset the slope falls (plausible, not data)
        a *= max(0.6, 1.0 - 2.0 * (mach - M_SHOCK))
    return a


def mach_factor(mach: float) -> float:
    """Lift-slope ratio to the low-speed tables' Mach (1 at and below M_REF)."""
    if not MACH_EFFECTS:
        return 1.0
    return lift_slope_per_rad(max(mach, M_REF)) / lift_slope_per_rad(M_REF)


def clean_at_mach(mach: float) -> Config:
    """The clean configuration at ``mach``: slope and zero-AoA lift x K(M), CLmax(M)."""
    c = CONFIGS[0]
    k = mach_factor(mach)
    if not MACH_EFFECTS:
        return c
    return replace(c, cl0=c.cl0 * k, a_per_deg=c.a_per_deg * k,
                   clmax=min(c.clmax * k, _interp(CLMAX_CLEAN_MACH, mach)))


def drag_divergence_mach(cl: float) -> float:
    """Korn's equation (Malone and Mason) for a swept wing."""
    cs = math.cos(math.radians(SWEEP_QUARTER_CHORD_DEG))
    return KORN_KAPPA / cs - THICKNESS / cs**2 - cl / (10 * cs**3)


def wave_drag(mach: float, cl: float) -> float:
    """Lock's fourth-power law from the critical Mach (dCD/dM = 0.1 at M_DD)."""
    m_crit = drag_divergence_mach(max(cl, 0.0)) - (0.1 / 80) ** (1 / 3)
    return 20.0 * max(0.0, mach - m_crit) ** 4


def _smooth(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * (3 - 2 * x)


def lift(c: Config, alpha: float) -> float:
    """CL(alpha) of one configuration: linear foot, bend, rounding to CLmax, post-stall."""
    a, rnd = c.a_per_deg, c.round_deg
    a_s, a_lin, a_b = c.alpha_stall_deg, c.alpha_lin_deg, c.alpha_bend_deg
    bend = a_lin - a_b
    n_lin, n_rnd = c.neg_lin_deg, 4.0
    a_ns = n_lin - n_rnd
    cl_nmin = c.cl0 + a * n_lin - a * n_rnd / 2.0
    cl_lin = c.cl0 + a * (a_lin - BEND_DROP * bend / 3.0)
    if n_lin <= alpha <= a_b:
        cl = c.cl0 + a * alpha
    elif a_b < alpha <= a_lin:
        cl = c.cl0 + a * (alpha - BEND_DROP * (alpha - a_b) ** 3 / (3 * bend**2))
    elif a_lin < alpha <= a_s:
        x = alpha - a_lin
        cl = cl_lin + (1 - BEND_DROP) * a * (x - x * x / (2 * rnd))
    elif alpha > a_s:
        cl = c.clmax - c.post_drop * (1 - math.exp(-(((alpha - a_s) / 3.0) ** 2)))
    elif a_ns <= alpha < n_lin:
        cl = c.cl0 + a * n_lin + a * (alpha - n_lin) + a / (2 * n_rnd) * (alpha - n_lin) ** 2
    else:
        cl = cl_nmin + 0.3 * (1 - math.exp(-(((a_ns - alpha) / 3.0) ** 2)))
    flat = 1.1 * math.sin(2 * math.radians(alpha))
    w = _smooth((abs(alpha) - 25.0) / 15.0)
    return (1 - w) * cl + w * flat


def profile_drag(c: Config, alpha: float) -> float:
    """CD0 plus separation drag 1.8 (sin^2 alpha - sin^2 alpha_stall) past either stall.

    The induced part k (CL - CL_md)^2 is a separate term on the lift of the moment (Mach
    included), so that compressible lift carries its own induced drag.
    """
    a_s = c.alpha_stall_deg
    a_ns = c.neg_lin_deg - 4.0
    sep = 0.0
    s2 = math.sin(math.radians(alpha)) ** 2
    if alpha > a_s:
        sep = 1.8 * (s2 - math.sin(math.radians(a_s)) ** 2)
    elif alpha < a_ns:
        sep = 1.8 * (s2 - math.sin(math.radians(a_ns)) ** 2)
    return c.cd0 + sep


def drag(c: Config, alpha: float) -> float:
    """Low-speed CD(alpha): profile and separation drag plus the parabolic induced drag."""
    return profile_drag(c, alpha) + c.k_ind * (lift(c, alpha) - c.cl_md) ** 2


def moment(c: Config, alpha: float) -> float:
    """Cm about the quarter chord: static margin slope, nose-down break past stall."""
    a_s = c.alpha_stall_deg
    cm = c.cm0 + CMA_PER_DEG * alpha
    if alpha > a_s:
        cm -= 0.15 * (1 - math.exp(-(((alpha - a_s) / 4.0) ** 2)))
    return cm


def lift_mach_increment(alpha: float, mach: float) -> float:
    """CL(alpha, M) - CL(alpha, M_REF) of the clean wing (added in every configuration)."""
    return lift(clean_at_mach(mach), alpha) - lift(CONFIGS[0], alpha)


def moment_mach_increment(alpha: float, mach: float) -> float:
    """Cm(alpha, M) - Cm(alpha, M_REF): the extra lift at the neutral point, the camber moment
    x K(M), and Mach tuck (the aerodynamic centre moving aft, x the clean CL)."""
    if not MACH_EFFECTS:
        return 0.0
    k = mach_factor(mach)
    d_cl = lift_mach_increment(alpha, mach)
    cl = lift(clean_at_mach(mach), alpha)
    return (-(X_NP_MAC - 0.25) * d_cl + CM0_WING * (k - 1.0)
            - _interp(AC_SHIFT_MACH, mach) * cl)


# --- XML writers ---------------------------------------------------------------------------

def _config(flap: float, slat: float) -> Config:
    return next(c for c in CONFIGS if c.flap_deg == flap and c.slat_deg == slat)


def _table3(fn, name: str) -> str:
    flaps = sorted({c.flap_deg for c in CONFIGS})
    slats = sorted({c.slat_deg for c in CONFIGS})
    out = [f'    <function name="aero/table/{name}">', "     <table>",
           '      <independentVar lookup="row">aero/alpha-deg</independentVar>',
           '      <independentVar lookup="column">fcs/flap-pos-deg</independentVar>',
           '      <independentVar lookup="table">fcs/slat-pos-deg</independentVar>']
    for s in slats:
        out.append(f'      <tableData breakPoint="{s:g}">')
        out.append("              " + "".join(f"{f:>10g}" for f in flaps))
        for a in ALPHAS:
            row = "".join(f"{fn(_config(f, s), a):10.5f}" for f in flaps)
            out.append(f"        {a:6g}{row}")
        out.append("      </tableData>")
    out += ["     </table>", "    </function>"]
    return "\n".join(out)


def _ground_effect() -> str:
    """Induced drag x McCormick's (16h/b)^2/(1+(16h/b)^2); lift x 1 + 0.15 exp(-(h/b)/0.18).

    The lift gain is an exponential fit to the classical flapped-wing increments (about +9 %
    at h/b = 0.1, +5 % at 0.2, nil above 0.6).
    """
    rows_cl, rows_cd = [], []
    for hb in (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 1.5):
        x = (16 * hb) ** 2
        phi = x / (1 + x)
        rows_cl.append(f"        {hb:5.2f} {1 + 0.15 * math.exp(-hb / 0.18):.4f}")
        rows_cd.append(f"        {hb:5.2f} {1 - phi:.4f}")
    return (
        '    <function name="aero/function/kCLge">\n     <table>\n'
        "      <independentVar>aero/h_b-mac-ft</independentVar>\n      <tableData>\n"
        + "\n".join(rows_cl) + "\n      </tableData>\n     </table>\n    </function>\n"
        '    <function name="aero/function/kCDi-ge-loss">\n'
        "     <description>fraction of induced drag removed by the ground</description>\n"
        "     <table>\n      <independentVar>aero/h_b-mac-ft</independentVar>\n"
        "      <tableData>\n" + "\n".join(rows_cd)
        + "\n      </tableData>\n     </table>\n    </function>")


def _coef(name: str, desc: str, factors: list[str], value: float | None = None,
          extra: str = "") -> str:
    props = "".join(f"      <property>{f}</property>\n" for f in factors)
    val = f"      <value>{value:.6g}</value>\n" if value is not None else ""
    return (f'   <function name="aero/coefficient/{name}">\n'
            f"    <description>{desc}</description>\n"
            f"    <product>\n{props}{val}{extra}    </product>\n   </function>")


QS = ["aero/qbar-psf", "metrics/Sw-sqft"]
QSC = QS + ["metrics/cbarw-ft"]
QSB = QS + ["metrics/bw-ft"]


#: CL breakpoints of the wave-drag table.
WAVE_CLS = (0.0, 0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0)


def _table2(name: str, desc: str, row_var: str, rows, col_var: str, cols, fn,
            fmt: str = "10.5f") -> str:
    """A 2-D table function (row x column breakpoints)."""
    out = [f'    <function name="{name}">', f"     <description>{desc}</description>",
           "     <table>", f'      <independentVar lookup="row">{row_var}</independentVar>',
           f'      <independentVar lookup="column">{col_var}</independentVar>',
           "      <tableData>", "              " + "".join(f"{c:>10g}" for c in cols)]
    for r in rows:
        out.append(f"        {r:6g}" + "".join(f"{fn(r, c):{fmt}}" for c in cols))
    out += ["      </tableData>", "     </table>", "    </function>"]
    return "\n".join(out)


def _config_table(name: str, desc: str, attr: str) -> str:
    """A flap x slat table of one configuration parameter."""
    flaps = sorted({c.flap_deg for c in CONFIGS})
    slats = sorted({c.slat_deg for c in CONFIGS})
    return _table2(name, desc, "fcs/flap-pos-deg", flaps, "fcs/slat-pos-deg", slats,
                   lambda f, s: getattr(_config(f, s), attr), "10.6f")


def mach_tables() -> str:
    """The compressibility increments (alpha x Mach) and the wave drag (Mach x CL)."""
    alphas = [a for a in ALPHAS if -25 <= a <= 30]
    return "\n".join([
        _table2("aero/table/dCL-mach", "lift: clean-wing compressibility, CL(alpha, M) - "
                "CL(alpha, M_REF)", "aero/alpha-deg", alphas, "velocities/mach", MACHS,
                lift_mach_increment),
        _table2("aero/table/dCm-mach", "pitch: compressibility and Mach tuck, Cm(alpha, M) - "
                "Cm(alpha, M_REF)", "aero/alpha-deg", alphas, "velocities/mach", MACHS,
                moment_mach_increment),
        '    <function name="aero/function/CL-wing">\n'
        "     <description>lift coefficient of the wing-body, Mach included (out of ground "
        "effect)</description>\n"
        "     <sum><property>aero/table/CL</property><property>aero/table/dCL-mach</property>"
        "</sum>\n    </function>",
        _table2("aero/table/CDwave", "wave drag: Korn drag-divergence Mach, Lock 4th-power rise",
                "velocities/mach", MACHS, "aero/function/CL-wing", WAVE_CLS,
                lambda m, cl: wave_drag(m, cl), "10.6f"),
        _config_table("aero/table/k-induced", "induced-drag factor 1/(pi A e)", "k_ind"),
        _config_table("aero/table/CL-min-drag", "CL of minimum drag", "cl_md"),
    ])


def aerodynamics() -> str:
    kcl = "      <property>aero/function/kCLge</property>\n"
    lift_axis = "\n".join([
        _coef("CLbasic", "lift, alpha x flap x slat table + Mach increment, times ground "
              "effect", QS + ["aero/function/CL-wing"], extra=kcl),
        _coef("CLde", "lift due to elevator", QS + ["fcs/elevator-pos-rad"], CL_DE),
        _coef("CLih", "lift due to stabilizer", QS + ["fcs/stabilizer-pos-rad"], CL_IH),
        _coef("CLq", "lift due to pitch rate", QS + ["aero/ci2vel", "velocities/q-aero-rad_sec"],
              CLQ),
        _coef("CLadot", "lift due to alpha rate", QS + ["aero/ci2vel", "aero/alphadot-rad_sec"],
              CLADOT),
    ])
    drag_axis = "\n".join([
        _coef("CDbasic", "profile + separation drag, alpha x flap x slat table",
              QS + ["aero/table/CD"]),
        '   <function name="aero/coefficient/CDi">\n'
        "    <description>induced drag k (CL - CL_md)^2 on the lift with Mach</description>\n"
        "    <product>\n" + "".join(f"      <property>{f}</property>\n" for f in QS)
        + "      <property>aero/table/k-induced</property>\n"
        "      <pow><difference><property>aero/function/CL-wing</property>"
        "<property>aero/table/CL-min-drag</property></difference><value>2</value></pow>\n"
        "    </product>\n   </function>",
        '   <function name="aero/coefficient/CDge">\n'
        "    <description>induced drag removed in ground effect</description>\n"
        "    <product>\n" + "".join(f"      <property>{f}</property>\n" for f in QS)
        + "      <value>-1</value>\n      <property>aero/function/kCDi-ge-loss</property>\n"
        f"      <value>{_k(0.75):.6g}</value>\n"
        "      <pow><property>aero/table/CL</property><value>2</value></pow>\n"
        "    </product>\n   </function>",
        _coef("CDgear", "drag due to gear", QS + ["gear/gear-pos-norm"], CD_GEAR),
        _coef("CDwave", "wave drag", QS + ["aero/table/CDwave"]),
        _coef("CDde", "drag due to elevator", QS,
              extra="      <abs><property>fcs/elevator-pos-rad</property></abs>\n"
                    "      <value>0.03</value>\n"),
        _coef("CDbeta", "drag due to sideslip", QS,
              extra="      <abs><property>aero/beta-rad</property></abs>\n"
                    "      <value>0.15</value>\n"),
    ])
    side_axis = "\n".join([
        _coef("CYb", "side force due to sideslip", QS + ["aero/beta-rad"], CYB),
        _coef("CYdr", "side force due to rudder", QS + ["fcs/rudder-pos-rad"], CYDR),
    ])
    roll_axis = "\n".join([
        _coef("Clb", "roll due to sideslip (dihedral, sweep)", QSB + ["aero/beta-rad"], CLB),
        _coef("Clp", "roll damping", QSB + ["aero/bi2vel", "velocities/p-aero-rad_sec"], CLP),
        _coef("Clr", "roll due to yaw rate", QSB + ["aero/bi2vel", "velocities/r-aero-rad_sec"],
              CLR),
        _coef("Clda", "roll due to aileron", QSB + ["fcs/left-aileron-pos-rad"], CLDA),
        _coef("Cldr", "roll due to rudder", QSB + ["fcs/rudder-pos-rad"], CLDR),
    ])
    pitch_axis = "\n".join([
        _coef("Cmbasic", "pitching moment about AERORP, alpha x flap x slat table",
              QSC + ["aero/table/Cm"]),
        _coef("Cmmach", "pitch: compressibility and Mach tuck", QSC + ["aero/table/dCm-mach"]),
        _coef("Cmde", "pitch due to elevator", QSC + ["fcs/elevator-pos-rad"], CM_DE),
        _coef("Cmih", "pitch due to stabilizer", QSC + ["fcs/stabilizer-pos-rad"], CM_IH),
        _coef("Cmq", "pitch damping", QSC + ["aero/ci2vel", "velocities/q-aero-rad_sec"], CMQ),
        _coef("Cmadot", "pitch due to alpha rate", QSC + ["aero/ci2vel", "aero/alphadot-rad_sec"],
              CMADOT),
    ])
    yaw_axis = "\n".join([
        _coef("Cnb", "weathercock stability", QSB + ["aero/beta-rad"], CNB),
        _coef("Cnp", "yaw due to roll rate", QSB + ["aero/bi2vel", "velocities/p-aero-rad_sec"],
              CNP),
        _coef("Cnr", "yaw damping", QSB + ["aero/bi2vel", "velocities/r-aero-rad_sec"], CNR),
        _coef("Cndr", "yaw due to rudder", QSB + ["fcs/rudder-pos-rad"], CNDR),
        _coef("Cnda", "adverse yaw", QSB + ["fcs/left-aileron-pos-rad"], CNDA),
    ])
    return f""" <aerodynamics>
  <alphalimits unit="DEG"><min>-14</min><max>22</max></alphalimits>
{_ground_effect()}
{_table3(lift, "CL")}
{_table3(profile_drag, "CD")}
{_table3(moment, "Cm")}
{mach_tables()}
  <axis name="LIFT">
{lift_axis}
  </axis>
  <axis name="DRAG">
{drag_axis}
  </axis>
  <axis name="SIDE">
{side_axis}
  </axis>
  <axis name="ROLL">
{roll_axis}
  </axis>
  <axis name="PITCH">
{pitch_axis}
  </axis>
  <axis name="YAW">
{yaw_axis}
  </axis>
 </aerodynamics>"""


def _out(name: str, out: str | None) -> str:
    """An <output> element unless the component's own name already is that property."""
    return f"   <output>{out}</output>\n" if out and out != name else ""


def _kinematic(name: str, inp: str, out: str, detents) -> str:
    sets = "".join(f"     <setting><position>{p:g}</position><time>{t:g}</time></setting>\n"
                   for p, t in detents)
    return (f'  <kinematic name="{name}">\n   <input>{inp}</input>\n   <traverse>\n{sets}'
            f"   </traverse>\n   <output>{out}</output>\n  </kinematic>\n")


def _scale(name: str, inp: str, out: str, lo: float, hi: float) -> str:
    return (f'  <aerosurface_scale name="{name}">\n   <input>{inp}</input>\n'
            f"   <range><min>{lo:g}</min><max>{hi:g}</max></range>\n"
            f"{_out(name, out)}  </aerosurface_scale>\n")


def _gain(name: str, inp: str, gain: float, out: str | None = None) -> str:
    return (f'  <pure_gain name="{name}">\n   <input>{inp}</input>\n'
            f"   <gain>{gain:.10g}</gain>\n{_out(name, out)}  </pure_gain>\n")


def _actuator(name: str, inp: str, rate: float, lo: float, hi: float, out: str) -> str:
    return (f'  <actuator name="{name}">\n   <input>{inp}</input>\n'
            f"   <rate_limit>{rate:g}</rate_limit>\n"
            f"   <clipto><min>{lo:g}</min><max>{hi:g}</max></clipto>\n"
            f"   <output>{out}</output>\n  </actuator>\n")


def _alpha_at_cl(c: Config, cl: float) -> float:
    """AoA (deg) of the lift coefficient ``cl`` below stall (bisection on the monotonic part)."""
    lo, hi = c.neg_lin_deg, c.alpha_stall_deg
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if lift(c, mid) < cl else (lo, mid)
    return 0.5 * (lo + hi)


def tuck_cm(mach: float, cl: float = MACH_TRIM_CL) -> float:
    """Clean-configuration Cm about the quarter chord at ``cl``, at ``mach`` minus at M_REF."""
    c = CONFIGS[0]
    a_m, a_0 = _alpha_at_cl(clean_at_mach(mach), cl), _alpha_at_cl(c, cl)
    return moment(c, a_m) + moment_mach_increment(a_m, mach) - moment(c, a_0)


def mach_trim_deg(mach: float) -> float:
    """Stabilizer offset of the Mach trim: cancels the tuck beyond MACH_TRIM_FROM at cruise CL."""
    if not MACH_EFFECTS or mach <= MACH_TRIM_FROM:
        return 0.0
    return -math.degrees((tuck_cm(mach) - tuck_cm(MACH_TRIM_FROM)) / CM_IH)


def _mach_trim() -> str:
    rows = "\n".join(f"       {m:5.2f} {mach_trim_deg(m):8.4f}" for m in MACHS)
    return ("  <!-- Mach trim (as on transports): the stabilizer cancels the tuck above "
            f"M {MACH_TRIM_FROM:g} -->\n"
            '  <fcs_function name="fcs/mach-trim-deg">\n   <function>\n    <table>\n'
            "     <independentVar>velocities/mach</independentVar>\n     <tableData>\n"
            f"{rows}\n     </tableData>\n    </table>\n   </function>\n  </fcs_function>\n")


def flight_control() -> str:
    d2r = math.pi / 180.0
    ratio = CM_IH / CM_DE  # elevator degrees that one stabilizer degree replaces
    pitch = (
        _scale("fcs/elevator-cmd-deg", "fcs/elevator-cmd-norm", "fcs/elevator-cmd-deg",
               ELEV_UP_DEG, ELEV_DN_DEG)
        + "  <!-- FBW-style auto-trim: the stabilizer slowly takes over the elevator's load;\n"
          "       the elevator gives back the same moment: the pitch moment is unchanged -->\n"
        + '  <deadband name="fcs/autotrim-error-deg">\n   <input>fcs/elevator-pos-deg</input>\n'
          f"   <width>{AUTOTRIM_DEADBAND_DEG:g}</width>\n  </deadband>\n"
        + '  <pure_gain name="fcs/autotrim-rate-dps">\n   <input>fcs/autotrim-error-deg</input>\n'
          f"   <gain>{AUTOTRIM_GAIN:g}</gain>\n"
          f"   <clipto><min>{-AUTOTRIM_RATE_DPS:g}</min><max>{AUTOTRIM_RATE_DPS:g}</max></clipto>\n"
          "  </pure_gain>\n"
        + '  <switch name="fcs/autotrim-active-rate-dps">\n   <default value="0"/>\n'
          '   <test logic="AND" value="fcs/autotrim-rate-dps">\n'
          "    fcs/autotrim-enable GT 0.5\n"
          f"    position/h-agl-ft GT {AUTOTRIM_MIN_AGL_FT:g}\n   </test>\n  </switch>\n"
        + '  <integrator name="fcs/autotrim-deg">\n   <input>fcs/autotrim-active-rate-dps</input>\n'
          "   <c1>1</c1>\n"
          f"   <clipto><min>{-AUTOTRIM_AUTHORITY_DEG:g}</min>"
          f"<max>{AUTOTRIM_AUTHORITY_DEG:g}</max></clipto>\n  </integrator>\n"
        + '  <summer name="fcs/elevator-demand-deg">\n   <input>fcs/elevator-cmd-deg</input>\n'
          "   <input>fcs/autotrim-elevator-offset-deg</input>\n  </summer>\n"
        + _gain("fcs/autotrim-elevator-offset-deg", "fcs/autotrim-deg", -ratio)
        + _actuator("fcs/elevator-actuator", "fcs/elevator-demand-deg", ELEV_RATE_DPS,
                    ELEV_UP_DEG, ELEV_DN_DEG, "fcs/elevator-pos-deg")
        + _gain("fcs/elevator-pos-rad-gain", "fcs/elevator-pos-deg", d2r, "fcs/elevator-pos-rad")
        + _scale("fcs/stabilizer-trim-deg", "fcs/pitch-trim-cmd-norm", "fcs/stabilizer-trim-deg",
                 STAB_NOSE_UP_DEG, STAB_NOSE_DN_DEG)
        + _mach_trim()
        + '  <summer name="fcs/stabilizer-demand-deg">\n   <input>fcs/stabilizer-trim-deg</input>\n'
          "   <input>fcs/autotrim-deg</input>\n   <input>fcs/mach-trim-deg</input>\n"
          f"   <clipto><min>{STAB_NOSE_UP_DEG:g}</min><max>{STAB_NOSE_DN_DEG:g}</max></clipto>\n"
          "  </summer>\n"
        + _actuator("fcs/stabilizer-actuator", "fcs/stabilizer-demand-deg", STAB_RATE_DPS,
                    STAB_NOSE_UP_DEG, STAB_NOSE_DN_DEG, "fcs/stabilizer-pos-deg")
        + _gain("fcs/stabilizer-rad", "fcs/stabilizer-pos-deg", d2r, "fcs/stabilizer-pos-rad")
    )
    roll = (
        '  <summer name="fcs/roll-trim-sum">\n   <input>fcs/aileron-cmd-norm</input>\n'
        "   <input>fcs/roll-trim-cmd-norm</input>\n   <clipto><min>-1</min><max>1</max></clipto>\n"
        "  </summer>\n"
        + _scale("fcs/aileron-demand-deg", "fcs/roll-trim-sum", "fcs/aileron-demand-deg",
                 -AIL_DEG, AIL_DEG)
        + _actuator("fcs/aileron-actuator", "fcs/aileron-demand-deg", 60, -AIL_DEG, AIL_DEG,
                    "fcs/left-aileron-pos-deg")
        + _gain("fcs/left-aileron-rad", "fcs/left-aileron-pos-deg", d2r,
                "fcs/left-aileron-pos-rad")
        + _gain("fcs/right-aileron-rad", "fcs/left-aileron-pos-deg", -d2r,
                "fcs/right-aileron-pos-rad")
    )
    yaw = (
        '  <summer name="fcs/rudder-command-sum">\n   <input>fcs/rudder-cmd-norm</input>\n'
        "   <input>fcs/yaw-trim-cmd-norm</input>\n   <clipto><min>-1</min><max>1</max></clipto>\n"
        "  </summer>\n"
        + _scale("fcs/rudder-pilot-deg", "fcs/rudder-command-sum", "fcs/rudder-pilot-deg",
                 -RUD_DEG, RUD_DEG)
        + "  <!-- yaw damper: washed-out yaw rate to rudder, 3 s washout, 5 deg authority -->\n"
        + '  <washout_filter name="fcs/yaw-rate-washout">\n'
          "   <input>velocities/r-aero-rad_sec</input>\n   <c1>0.333</c1>\n  </washout_filter>\n"
        + '  <pure_gain name="fcs/yaw-damper-deg">\n   <input>fcs/yaw-rate-washout</input>\n'
          "   <gain>80</gain>\n   <clipto><min>-5</min><max>5</max></clipto>\n  </pure_gain>\n"
        + '  <switch name="fcs/yaw-damper-active-deg">\n   <default value="0"/>\n'
          '   <test value="fcs/yaw-damper-deg">\n    fcs/yaw-damper-enable GT 0.5\n   </test>\n'
          "  </switch>\n"
        + '  <summer name="fcs/rudder-demand-deg">\n   <input>fcs/rudder-pilot-deg</input>\n'
          "   <input>fcs/yaw-damper-active-deg</input>\n  </summer>\n"
        + _actuator("fcs/rudder-actuator", "fcs/rudder-demand-deg", 50, -RUD_DEG, RUD_DEG,
                    "fcs/rudder-pos-deg")
        + _gain("fcs/rudder-rad", "fcs/rudder-pos-deg", d2r, "fcs/rudder-pos-rad")
    )
    hi_lift = (
        _kinematic("fcs/flap-control", "fcs/flap-cmd-norm", "fcs/flap-pos-deg", FLAP_DETENTS)
        + _gain("fcs/flap-norm", "fcs/flap-pos-deg", 1 / FLAP_DETENTS[-1][0],
                "fcs/flap-pos-norm")
        + _kinematic("fcs/slat-control", "fcs/slat-cmd-norm", "fcs/slat-pos-deg", SLAT_DETENTS)
        + _kinematic("fcs/gear-control", "gear/gear-cmd-norm", "gear/gear-pos-norm",
                     ((0, 0), (1, 8)))
    )
    return (' <flight_control name="FCS: rj90">\n'
            '  <property value="1">fcs/autotrim-enable</property>\n'
            '  <property value="1">fcs/yaw-damper-enable</property>\n'
            '  <property value="0">fcs/slat-cmd-norm</property>\n'
            f' <channel name="Pitch">\n{pitch} </channel>\n'
            f' <channel name="Roll">\n{roll} </channel>\n'
            f' <channel name="Yaw">\n{yaw} </channel>\n'
            f' <channel name="High lift and gear">\n{hi_lift} </channel>\n'
            " </flight_control>")


def _contact(name: str, x: float, y: float, z: float, k: float, c: float, steer: float,
             brake: str) -> str:
    return f"""  <contact type="BOGEY" name="{name}">
   <location unit="IN"><x>{x:g}</x><y>{y:g}</y><z>{z:g}</z></location>
   <static_friction>0.80</static_friction>
   <dynamic_friction>0.50</dynamic_friction>
   <rolling_friction>0.02</rolling_friction>
   <spring_coeff unit="LBS/FT">{k:g}</spring_coeff>
   <damping_coeff unit="LBS/FT/SEC">{c:g}</damping_coeff>
   <max_steer unit="DEG">{steer:g}</max_steer>
   <brake_group>{brake}</brake_group>
   <retractable>1</retractable>
  </contact>
"""


def _gear() -> str:
    return (_contact("NOSE", 160, 0, -105, 60000, 6000, 60, "NONE")
            + _contact("LEFT_MAIN", 640, -100, -105, 150000, 15000, 0, "LEFT")
            + _contact("RIGHT_MAIN", 640, 100, -105, 150000, 15000, 0, "RIGHT"))


def _engine(y: float, tank: int) -> str:
    return f"""  <engine file="rj90_tf14k">
   <feed>{tank}</feed>
   <thruster file="direct">
    <location unit="IN"><x>530</x><y>{y:g}</y><z>-40</z></location>
    <orient unit="DEG"><roll>0</roll><pitch>0</pitch><yaw>0</yaw></orient>
   </thruster>
  </engine>
"""


def _tank(y: float) -> str:
    return f"""  <tank type="FUEL">
   <location unit="IN"><x>585</x><y>{y:g}</y><z>-20</z></location>
   <capacity unit="LBS">10000</capacity>
   <contents unit="LBS">4000</contents>
  </tank>
"""


def aircraft_xml() -> str:
    inertia = "\n".join(f'  <{k} unit="SLUG*FT2">{v:g}</{k}>' for k, v in INERTIA_EMPTY.items())
    return f"""<?xml version="1.0"?>
<!-- GENERATED by aircraft/rj90/build_rj90.py: edit the parameters there, not this file. -->
<fdm_config name="rj90" version="2.0" release="BETA">
 <fileheader>
  <author>aoa-vs project</author>
  <description>Generic ~90-seat twin-turbofan regional jet (E175/CRJ900 class), fly-by-wire
   pitch with auto-trim, flaps 0/20/40, slats 0/25, trimmable horizontal stabilizer.
   See aircraft/README.md for every figure's source and the model's limits.</description>
 </fileheader>
 <metrics>
  <wingarea unit="FT2">{S_FT2:g}</wingarea>
  <wingspan unit="FT">{B_FT:g}</wingspan>
  <chord unit="FT">{CBAR_FT:g}</chord>
  <htailarea unit="FT2">{HTAIL_FT2:g}</htailarea>
  <htailarm unit="FT">{HTAIL_ARM_FT:g}</htailarm>
  <vtailarea unit="FT2">{VTAIL_FT2:g}</vtailarea>
  <vtailarm unit="FT">{VTAIL_ARM_FT:g}</vtailarm>
  <location name="AERORP" unit="IN"><x>{XREF_IN:g}</x><y>0</y><z>-10</z></location>
  <location name="EYEPOINT" unit="IN"><x>90</x><y>-20</y><z>30</z></location>
  <location name="VRP" unit="IN"><x>0</x><y>0</y><z>0</z></location>
 </metrics>
 <mass_balance>
{inertia}
  <emptywt unit="LBS">{EMPTY_LBS:g}</emptywt>
  <location name="CG" unit="IN"><x>{EMPTY_CG_X_IN:g}</x><y>0</y><z>-5</z></location>
  <pointmass name="payload">
   <form shape="tube">
    <radius unit="IN">50</radius>
    <length unit="IN">800</length>
   </form>
   <weight unit="LBS">0</weight>
   <location unit="IN"><x>{XREF_IN:g}</x><y>0</y><z>5</z></location>
  </pointmass>
 </mass_balance>
 <ground_reactions>
{_gear()} </ground_reactions>
 <propulsion>
{_engine(-170, 0)}{_engine(170, 1)}{_tank(-140)}{_tank(140)} </propulsion>
{flight_control()}
{aerodynamics()}
</fdm_config>
"""


def engine_xml() -> str:
    """Generic 14,500 lbf class high-bypass turbofan; lapse sigma^0.8 (1 - 0.75 M + 0.45 M^2)."""
    alts = (-10000, 0, 10000, 20000, 30000, 40000, 50000)
    machs = (0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 1.0)

    def sigma(h: float) -> float:
        t = 1 - 6.8756e-6 * h
        return t**4.2559 if h <= 36089 else 0.2971 * math.exp(-(h - 36089) / 20806)

    def mil(m: float, h: float) -> float:
        return sigma(h) ** 0.8 * (1 - 0.75 * m + 0.45 * m * m)

    def idle(m: float, h: float) -> float:
        return max(0.0, 0.045 * sigma(h) ** 0.5 * (1 - 1.2 * m))

    def table(fn) -> str:
        head = "           " + "".join(f"{h:>9d}" for h in alts)
        rows = "\n".join(f"     {m:4.2f}  " + "".join(f"{fn(m, h):9.4f}" for h in alts)
                         for m in machs)
        return (f"   <table>\n    <independentVar lookup=\"row\">velocities/mach</independentVar>\n"
                f"    <independentVar lookup=\"column\">atmosphere/density-altitude"
                f"</independentVar>\n    <tableData>\n{head}\n{rows}\n    </tableData>\n"
                "   </table>\n")

    return f"""<?xml version="1.0"?>
<!-- GENERATED by aircraft/rj90/build_rj90.py. Generic 14,500 lbf high-bypass turbofan
     (CF34-8E class, public type-certificate thrust); lapse sigma^0.8 (1 - 0.75 M + 0.45 M^2). -->
<turbine_engine name="rj90_tf14k">
 <milthrust>14500</milthrust>
 <bypassratio>5.0</bypassratio>
 <tsfc>0.38</tsfc>
 <bleed>0.03</bleed>
 <idlen1>25</idlen1>
 <idlen2>60</idlen2>
 <maxn1>100</maxn1>
 <maxn2>100</maxn2>
 <augmented>0</augmented>
 <injected>0</injected>
 <function name="IdleThrust">
{table(idle)} </function>
 <function name="MilThrust">
{table(mil)} </function>
</turbine_engine>
"""


def outputs() -> dict[Path, str]:
    """Every generated file and its content."""
    return {HERE / "rj90.xml": aircraft_xml(), HERE / "Engines" / "rj90_tf14k.xml": engine_xml()}


def main() -> int:
    for path, text in outputs().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        print(f"wrote {path.relative_to(HERE.parent.parent)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
