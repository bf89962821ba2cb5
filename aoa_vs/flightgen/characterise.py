"""Flight-worthiness figures of an aircraft model: lift curve, stall, dynamic modes, doublets.

What an engineer checks before trusting data from a simulation model:

* :func:`lift_curve` - static CL, CD, Cm against AoA in a regime's configuration (trimmed
  stabilizer, elevator neutral, no rates), hence stall AoA, CLmax and the 1-g stall speed;
* :func:`longitudinal_modes`, :func:`lateral_modes` - short period, phugoid, Dutch roll, roll
  and spiral from the free response to a small control pulse (a linear model fitted to the
  response, :func:`fit_modes`), with the MIL-F-8785C Level 1 bounds in :data:`LEVEL1`;
* :func:`fly_doublets` - 100 s of stick, wheel and pedal doublets under a simple attitude-hold
  pilot in Dryden turbulence, and whether the flight stayed controlled.

All of it runs real JSBSim through :mod:`aoa_vs.flightgen.trim`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .airframe import Airframe
from .conditions import stall_speed_kcas
from .flight import ALPHA_CHECK_TAU_S, check_filter_gain
from .trim import Condition, Trimmed, trim_flight

__all__ = ["LEVEL1", "LiftCurve", "Mode", "fit_modes", "fly_doublets", "lateral_modes",
           "lift_curve", "longitudinal_modes", "stall_speed_kcas"]

#: MIL-F-8785C Level 1, Class III (large transports): flight phase -> limits.
#: Category C (terminal: landing, take-off) and B (cruise: clean).
LEVEL1 = {
    "landing": {"sp_zeta": (0.35, 1.30), "cap": (0.16, 3.6), "ph_zeta_min": 0.04,
                "dr_zeta_min": 0.08, "dr_zeta_omega_min": 0.10, "dr_omega_min": 0.4,
                "roll_tau_max_s": 1.4, "spiral_t2_min_s": 20.0},
    "takeoff": {"sp_zeta": (0.35, 1.30), "cap": (0.16, 3.6), "ph_zeta_min": 0.04,
                "dr_zeta_min": 0.08, "dr_zeta_omega_min": 0.10, "dr_omega_min": 0.4,
                "roll_tau_max_s": 1.4, "spiral_t2_min_s": 20.0},
    "clean": {"sp_zeta": (0.30, 2.0), "cap": (0.085, 3.6), "ph_zeta_min": 0.04,
              "dr_zeta_min": 0.08, "dr_zeta_omega_min": 0.15, "dr_omega_min": 0.4,
              "roll_tau_max_s": 1.4, "spiral_t2_min_s": 20.0},
}


# --- static aerodynamics --------------------------------------------------------------------

@dataclass(frozen=True)
class LiftCurve:
    """Static coefficients against AoA in one configuration."""

    alpha_deg: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray

    @property
    def i_max(self) -> int:
        return int(np.argmax(self.cl))

    @property
    def alpha_stall_deg(self) -> float:
        return float(self.alpha_deg[self.i_max])

    @property
    def cl_max(self) -> float:
        return float(self.cl[self.i_max])

    def cl_alpha_per_rad(self, alpha_deg: float) -> float:
        """Lift-curve slope at ``alpha_deg`` (central difference on the sweep)."""
        slope = np.gradient(self.cl, np.radians(self.alpha_deg))
        return float(np.interp(alpha_deg, self.alpha_deg, slope))

    def monotonic_between(self, lo_deg: float, hi_deg: float) -> bool:
        """True if CL strictly rises from ``lo_deg`` to ``hi_deg``."""
        sel = (self.alpha_deg >= lo_deg) & (self.alpha_deg <= hi_deg)
        return bool(np.all(np.diff(self.cl[sel]) > 0))


def lift_curve(airframe: Airframe, regime: str, condition: Condition,
               alphas_deg: np.ndarray | None = None, mach: float | None = None,
               moment_without: tuple[str, ...] = ()) -> LiftCurve:
    """Static sweep: at each AoA re-initialise JSBSim (q = 0) and read the aero forces.

    The controls stay at their trimmed values for ``condition`` (flaps, slats, gear,
    stabilizer/pitch trim) with the elevator at the trim position. The sweep flies at the
    condition's speed, or at ``mach`` (same altitude) when given: the coefficients depend on
    AoA and Mach, so a low-speed curve can be read from a trim at any speed. JSBSim's
    alpha-dot at an initial condition follows from the non-equilibrium accelerations (lift
    far from weight at most AoA): the model's alpha-dot terms (``aero/coefficient/CLadot``,
    ``Cmadot``, where they exist) are taken out, so the curves are static. ``moment_without``
    names pitch coefficients (``aero/coefficient/<name>``) left out of Cm, e.g. the stabilizer's
    and elevator's when a Mach sweep must not see the Mach trim move the stabilizer.
    """
    if alphas_deg is None:
        alphas_deg = np.arange(-10.0, 26.0 + 1e-9, 0.25)
    tr = trim_flight(airframe, regime, replace(condition, gamma_deg=0.0), 100.0)
    fdm = tr.fdm
    area = fdm["metrics/Sw-sqft"]
    cbar = fdm["metrics/cbarw-ft"]
    pm = fdm.get_property_manager()
    lift_adot, pitch_adot = (pm.get_node(f"aero/coefficient/{n}", False) for n in
                             ("CLadot", "Cmadot"))
    left_out = [pm.get_node(f"aero/coefficient/{n}", False) for n in moment_without]
    if any(node is None for node in left_out):
        raise ValueError(f"moment_without: no such coefficient among {moment_without}")
    cl, cd, cm = [], [], []
    for a in alphas_deg:
        if mach is None:
            fdm["ic/vc-kts"] = condition.kcas
        else:
            fdm["ic/mach"] = mach
        fdm["ic/alpha-deg"] = float(a)
        fdm["ic/gamma-deg"] = 0.0
        fdm["ic/q-rad_sec"] = 0.0
        fdm.run_ic()
        qs = fdm["aero/qbar-psf"] * area
        lift = fdm["forces/fwz-aero-lbs"]
        moment = fdm["moments/m-aero-lbsft"]
        if lift_adot is not None:
            lift -= lift_adot.get_double_value()
        if pitch_adot is not None:
            moment -= pitch_adot.get_double_value()
        for node in left_out:
            moment -= node.get_double_value()
        cl.append(lift / qs)
        cd.append(fdm["forces/fwx-aero-lbs"] / qs)
        cm.append(moment / (qs * cbar))
    return LiftCurve(np.asarray(alphas_deg, float), np.array(cl), np.array(cd), np.array(cm))


# --- dynamic modes --------------------------------------------------------------------------

@dataclass(frozen=True)
class Mode:
    """One mode: an oscillatory pair (omega_n, zeta) or a real root (time constant)."""

    name: str
    eigenvalues: tuple[complex, ...]

    @property
    def omega_rad_s(self) -> float:
        if len(self.eigenvalues) == 2:
            return math.sqrt(abs(self.eigenvalues[0] * self.eigenvalues[1]))
        return abs(self.eigenvalues[0].real)

    @property
    def zeta(self) -> float:
        if len(self.eigenvalues) == 2:
            return -sum(self.eigenvalues).real / (2 * self.omega_rad_s)
        return 1.0 if self.eigenvalues[0].real < 0 else -1.0

    @property
    def time_constant_s(self) -> float:
        return 1.0 / abs(self.eigenvalues[0].real)

    @property
    def period_s(self) -> float:
        return 2 * math.pi / abs(self.eigenvalues[0].imag)


def fit_modes(x: np.ndarray, dt: float) -> np.ndarray:
    """Continuous-time eigenvalues of the linear model ``x[k+1] = A x[k]`` fitted to ``x``.

    ``x`` (samples x states) is a free response about equilibrium; least squares gives A, and
    ``log(eig(A)) / dt`` the continuous eigenvalues. States are scaled to unit RMS first so the
    fit is not dominated by the largest unit.
    """
    scale = np.sqrt(np.mean(x**2, axis=0))
    scale[scale == 0] = 1.0
    z = x / scale
    a, *_ = np.linalg.lstsq(z[:-1], z[1:], rcond=None)
    return np.log(np.linalg.eigvals(a.T).astype(complex)) / dt


def _free_response(tr: Trimmed, control: str, pulse: float, states: list[str],
                   duration_s: float, pulse_s: float = 1.0, sample_hz: float = 10.0
                   ) -> np.ndarray:
    fdm = tr.fdm
    dt = fdm.get_delta_t()
    every = max(1, round(1.0 / (sample_hz * dt)))
    base = [fdm[s] for s in states]
    rows = []
    n_pulse = round(pulse_s / dt)
    n_total = round((pulse_s + 1.0 + duration_s) / dt)
    start = fdm[control]
    for k in range(n_total):
        fdm[control] = start + (pulse if k < n_pulse else 0.0)
        fdm.run()
        if k >= n_pulse + round(1.0 / dt) and k % every == 0:
            rows.append([fdm[s] - b for s, b in zip(states, base, strict=True)])
    return np.array(rows)


def _classify(eigs: np.ndarray, names: tuple[str, str]) -> dict[str, Mode]:
    """Split longitudinal eigenvalues: the fastest pair is the short period, the next the
    phugoid (each may be a complex pair or two real roots)."""
    order = sorted(eigs, key=lambda e: -abs(e))
    fast = _pair(order)
    rest = [e for e in order if not any(np.isclose(e, f) for f in fast)]
    slow = _pair(rest)
    return {names[0]: Mode(names[0], tuple(fast)), names[1]: Mode(names[1], tuple(slow))}


def _pair(order: list[complex]) -> list[complex]:
    first = order[0]
    if abs(first.imag) > 1e-9:
        return [first, first.conjugate()]
    second = next(e for e in order[1:] if abs(e.imag) <= 1e-9)
    return [first, second]


def _has(fdm, name: str) -> bool:
    return bool(fdm.get_property_manager().hasNode(name))


def _level_trim(airframe: Airframe, regime: str, condition: Condition) -> Trimmed:
    tr = trim_flight(airframe, regime, replace(condition, gamma_deg=0.0), 100.0)
    if _has(tr.fdm, "fcs/autotrim-enable"):
        tr.fdm["fcs/autotrim-enable"] = 0.0  # bare-airframe modes; auto-trim is a slow outer loop
    return tr


def longitudinal_modes(airframe: Airframe, regime: str, condition: Condition
                       ) -> dict[str, float | Mode]:
    """Short period and phugoid from the response to a 1 s elevator pulse (level flight).

    Also returns ``cap`` (control anticipation parameter, omega_sp^2 / (n/alpha), 1/(g s^2)).
    """
    tr = _level_trim(airframe, regime, condition)
    states = ["velocities/u-fps", "velocities/w-fps", "velocities/q-rad_sec",
              "attitude/theta-rad", "position/h-sl-ft"]
    x = _free_response(tr, airframe.properties.elevator_cmd, -0.04, states, 240.0)
    modes = _classify(fit_modes(x, 0.1), ("short_period", "phugoid"))
    curve = lift_curve(airframe, regime, condition,
                       np.arange(tr.alpha_deg - 1.0, tr.alpha_deg + 1.01, 0.5))
    n_alpha = (tr.fdm["aero/qbar-psf"] * tr.fdm["metrics/Sw-sqft"]
               * curve.cl_alpha_per_rad(tr.alpha_deg) / tr.gross_weight_lbs)
    sp = modes["short_period"]
    return {**modes, "cap": sp.omega_rad_s**2 / n_alpha, "n_alpha_g_per_rad": n_alpha}


def lateral_modes(airframe: Airframe, regime: str, condition: Condition) -> dict[str, Mode]:
    """Dutch roll, roll subsidence and spiral from the response to a 1 s rudder pulse.

    The aircraft's yaw damper stays on (as flown); the rj90's washout state is part of the fit.
    Modes the fit does not separate (no oscillatory pair, roll and spiral coupled) are absent.
    """
    tr = _level_trim(airframe, regime, condition)
    states = ["velocities/v-fps", "velocities/p-rad_sec", "velocities/r-rad_sec",
              "attitude/phi-rad"]
    if _has(tr.fdm, "fcs/yaw-rate-washout"):
        states.append("fcs/yaw-rate-washout")
    x = _free_response(tr, airframe.properties.rudder_cmd, 0.08, states, 60.0)
    eigs = fit_modes(x, 0.1)
    complex_ = [e for e in eigs if e.imag > 1e-9]
    real = sorted((e for e in eigs if abs(e.imag) <= 1e-9), key=lambda e: e.real)
    out = {}
    if complex_:
        dr = max(complex_, key=lambda e: abs(e))
        out["dutch_roll"] = Mode("dutch_roll", (dr, dr.conjugate()))
    if len(real) >= 2:  # else roll and spiral coupled into an oscillation: left out
        out["roll"] = Mode("roll", (real[0],))
        out["spiral"] = Mode("spiral", (real[-1],))
    return out


# --- doublets in turbulence ---------------------------------------------------------------

#: level -> (W20 ft/s, MIL-F-8785C severity index), as JSBSim's Milspec model defines them.
TURBULENCE = {"none": (0.0, 0), "light": (25.0, 3), "moderate": (50.0, 4),
              "severe": (75.0, 6)}


@dataclass(frozen=True)
class DoubletFlight:
    """Extremes of a 100 s doublet flight and whether it stayed in controlled flight."""

    alpha_min_deg: float
    alpha_max_deg: float
    bank_max_deg: float
    kcas_min: float
    kcas_max: float
    altitude_loss_ft: float
    stabilizer_span_deg: float
    finite: bool
    controlled: bool
    reason: str


def _doublet(t: float, start: float, width: float, amp: float) -> float:
    if start <= t < start + width:
        return amp
    if start + width <= t < start + 2 * width:
        return -amp
    return 0.0


def fly_doublets(airframe: Airframe, regime: str, condition: Condition,
                 turbulence: str = "light", seed: int = 1, duration_s: float = 100.0,
                 rate_hz: float = 100.0) -> DoubletFlight:
    """Stick, wheel and pedal doublets under an attitude-hold pilot in Dryden turbulence.

    Pilot: elevator = pitch-attitude hold with pitch-rate damping, aileron = wing leveller,
    throttle fixed at trim. Doublets: stick at 10 s and 70 s, wheel at 30 s and 85 s, pedal at
    50 s. Controlled flight = AoA inside the regime's limits, bank below its limit, speed below
    the limit speed + 10 kt, finite state throughout; the AoA checked as the flight generator
    checks it for a stall (filtered over :data:`~.flight.ALPHA_CHECK_TAU_S`), so that a gust
    spike shorter than that is not a loss of control; ``alpha_*_deg`` are the raw extremes.
    """
    tr = trim_flight(airframe, regime, condition, rate_hz)
    fdm, p, lim = tr.fdm, airframe.properties, tr.regime.limits
    w20, severity = TURBULENCE[turbulence]
    if w20 > 0:
        fdm["atmosphere/randomseed"] = seed
        fdm["atmosphere/turb-type"] = 3
        fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = w20
        fdm["atmosphere/turbulence/milspec/severity"] = severity
    pm = fdm.get_property_manager()
    node = {k: pm.get_node(v, False) for k, v in {
        "alpha": "aero/alpha-deg", "theta": "attitude/theta-deg", "phi": "attitude/phi-deg",
        "q": "velocities/q-rad_sec", "p": "velocities/p-rad_sec", "kcas": "velocities/vc-kts",
        "h": "position/h-sl-ft", "elev": p.elevator_cmd, "ail": p.aileron_cmd,
        "rud": p.rudder_cmd}.items()}
    stab_prop, stab_scale = airframe.stabilizer_property
    stab = pm.get_node(stab_prop, False)
    theta0, h0 = tr.theta_deg, fdm["position/h-sl-ft"]
    dt = 1.0 / rate_hz
    k_alpha = check_filter_gain(rate_hz, ALPHA_CHECK_TAU_S)
    alpha_f = tr.alpha_deg
    ext = {"a_lo": math.inf, "a_hi": -math.inf, "bank": 0.0, "v_lo": math.inf, "v_hi": 0.0,
           "h_lo": h0, "s_lo": math.inf, "s_hi": -math.inf, "f_lo": math.inf,
           "f_hi": -math.inf}
    for k in range(round(duration_s * rate_hz)):
        t = k * dt
        theta, q = node["theta"].get_double_value(), math.degrees(node["q"].get_double_value())
        phi, pr = node["phi"].get_double_value(), math.degrees(node["p"].get_double_value())
        stick = 0.04 * (theta - theta0) + 0.03 * q
        stick += _doublet(t, 10, 1.5, -0.10) + _doublet(t, 70, 1.0, 0.10)
        wheel = -0.03 * phi - 0.02 * pr
        wheel += _doublet(t, 30, 1.5, 0.25) + _doublet(t, 85, 1.0, -0.25)
        pedal = _doublet(t, 50, 2.0, 0.20)
        node["elev"].set_double_value(max(-1.0, min(1.0, stick)))
        node["ail"].set_double_value(max(-1.0, min(1.0, wheel)))
        node["rud"].set_double_value(pedal)
        fdm.run()
        a, v = node["alpha"].get_double_value(), node["kcas"].get_double_value()
        s = stab.get_double_value() * stab_scale
        ext["a_lo"], ext["a_hi"] = min(ext["a_lo"], a), max(ext["a_hi"], a)
        alpha_f += k_alpha * (a - alpha_f)
        ext["f_lo"], ext["f_hi"] = min(ext["f_lo"], alpha_f), max(ext["f_hi"], alpha_f)
        ext["v_lo"], ext["v_hi"] = min(ext["v_lo"], v), max(ext["v_hi"], v)
        ext["s_lo"], ext["s_hi"] = min(ext["s_lo"], s), max(ext["s_hi"], s)
        ext["bank"] = max(ext["bank"], abs(node["phi"].get_double_value()))
        ext["h_lo"] = min(ext["h_lo"], node["h"].get_double_value())
        if not all(math.isfinite(x) for x in (a, v, s)):
            break
    finite = all(math.isfinite(x) for x in ext.values())
    reasons = []
    if not finite:
        reasons.append("non-finite state")
    if not lim.min_alpha_deg <= ext["f_lo"] <= ext["f_hi"] <= lim.max_alpha_deg:
        reasons.append(f"AoA (filtered) {ext['f_lo']:.1f}..{ext['f_hi']:.1f} deg outside limits")
    if ext["bank"] > lim.max_bank_deg:
        reasons.append(f"bank {ext['bank']:.0f} deg")
    if ext["v_hi"] > lim.max_kcas + 10:
        reasons.append(f"speed {ext['v_hi']:.0f} KCAS")
    return DoubletFlight(
        alpha_min_deg=ext["a_lo"], alpha_max_deg=ext["a_hi"], bank_max_deg=ext["bank"],
        kcas_min=ext["v_lo"], kcas_max=ext["v_hi"], altitude_loss_ft=h0 - ext["h_lo"],
        stabilizer_span_deg=ext["s_hi"] - ext["s_lo"], finite=finite,
        controlled=finite and not reasons, reason="; ".join(reasons) or "ok",
    )
