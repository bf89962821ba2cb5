"""One flight: fresh JSBSim, mass and trim, turbulence, pilot loop, 50 Hz log, sensors, checks.

The loop runs JSBSim at ``rate_hz`` (a multiple of 50) and samples every ``rate_hz / 50``
steps. Everything logged in a sample belongs to the same instant: JSBSim's
``accelerations/Nz``/``Nx`` hold the forces of the *previous* integration step, so the
specific forces are computed from ``forces/fb{x,y,z}-total-lbs / inertia/weight-lbs``, which
the same ``run()`` computed from the same state as ``aero/alpha-deg`` (checked in the tests).

The angular accelerations ``accelerations/{p,q,r}idot-rad_sec2`` read after ``run()`` are
those of the same state (the next step integrates them: q[k+1] = q[k] + dt qidot[k], checked in
``tests/flightgen/test_flight.py``), as are the turbulence velocities and the air-relative
body velocities ``velocities/{u,w}-aero-fps``.

Accelerometer convention (body axes, specific force in g): ``az_g`` is the normal load factor,
+1 in level flight (positive up, JSBSim's Nz); ``ax_g`` is positive forward; ``ay_g`` positive
right. They are read at the inertial unit's station of the measurement chain
(:mod:`aoa_vs.flightgen.chain`); ``a{x,y,z}_cg_true_g`` hold the error-free CG values.

The measured columns are what the sensors report through the chain; each ``_true`` column is
the error-free value AT THE SENSOR'S STATION and instant (lever-arm terms and the vane's gust
lead included; no bias, noise, quantisation, boresight or calibration residual, vane dynamics,
bus hold or latency), so "noise-free inputs" studies swap in what a perfect sensor at the
same place would read. ``alpha_true_deg`` is always the aerodynamic AoA at the CG.

When the vane meets the gust field ahead of the CG, the loop flies :data:`TAIL_S` past the
logged window (not checked against the envelope, not logged) so that the look-ahead has the
field the CG meets after the last sample; the turbulence is recorded at the integration rate.

A flight is rejected (and the campaign draws a replacement) when its trim fails or, while it
is flown, it stalls (AoA above the regime's limit, filtered over :data:`ALPHA_CHECK_TAU_S`),
overspeeds (CAS filtered over :data:`SPEED_CHECK_TAU_S`), exceeds the bank limit, leaves
the regime's speed band by more than :data:`SPEED_MARGIN_KT`, descends below
:data:`MIN_ALTITUDE_FT`, or diverges. The reason names the signal, value and time.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jsbsim
import numpy as np
import pandas as pd

from ..dataset import FlightMeta
from ..errors import ConfigError, TrimError
from . import sensors as sens
from . import turbulence as turb
from .airframe import Airframe, Regime
from .chain import Installation, Record, apply_chain, draw_installation
from .conditions import FlightDraw, condition_ranges
from .pilot import PilotLoop, draw_programme
from .scenario import Scenario, section_appliers
from .trim import Condition, Trimmed, trim_flight

LOG_RATE_HZ = 50
SPEED_MARGIN_KT = 15.0
MIN_ALTITUDE_FT = 300.0
#: The AoA and speed checks look at first-order filtered values, so that a gust spike shorter
#: than these time constants (severe turbulence) does not count as a stall or an overspeed.
ALPHA_CHECK_TAU_S = 0.5
SPEED_CHECK_TAU_S = 1.0
FT_PER_IN = 1.0 / 12.0
#: Flown after the logged window when the vane's gust lead needs the field ahead (s).
TAIL_S = 1.0
KT_PER_FPS = 1.0 / 1.6878098571011957


def check_filter_gain(rate_hz: float, tau_s: float) -> float:
    """Per-sample gain of the first-order filter of the AoA and speed checks at ``rate_hz``."""
    return 1.0 - math.exp(-1.0 / (rate_hz * tau_s))


#: (key, JSBSim property) read at every sample; airframe-specific ones are added per flight.
_COMMON_PROPS = (
    ("alpha", "aero/alpha-deg"),
    ("beta", "aero/beta-deg"),
    ("fbx", "forces/fbx-total-lbs"),
    ("fby", "forces/fby-total-lbs"),
    ("fbz", "forces/fbz-total-lbs"),
    ("weight", "inertia/weight-lbs"),
    ("cg_x", "inertia/cg-x-in"),
    ("qbar", "aero/qbar-psf"),
    ("tas", "velocities/vtrue-kts"),
    ("vt_fps", "velocities/vt-fps"),
    ("cas", "velocities/vc-kts"),
    ("mach", "velocities/mach"),
    ("theta", "attitude/theta-deg"),
    ("phi", "attitude/phi-deg"),
    ("psi", "attitude/psi-deg"),
    ("q", "velocities/q-rad_sec"),
    ("p", "velocities/p-rad_sec"),
    ("r", "velocities/r-rad_sec"),
    ("qi", "velocities/qi-rad_sec"),
    ("pi", "velocities/pi-rad_sec"),
    ("ri", "velocities/ri-rad_sec"),
    ("alt", "position/h-sl-ft"),
    ("gamma", "flight-path/gamma-deg"),
    ("turb_n", "atmosphere/turb-north-fps"),
    ("turb_e", "atmosphere/turb-east-fps"),
    ("turb_d", "atmosphere/turb-down-fps"),
    ("sim_time", "simulation/sim-time-sec"),
    ("pidot", "accelerations/pidot-rad_sec2"),
    ("qidot", "accelerations/qidot-rad_sec2"),
    ("ridot", "accelerations/ridot-rad_sec2"),
    ("u_aero", "velocities/u-aero-fps"),
    ("w_aero", "velocities/w-aero-fps"),
    ("p_static", "atmosphere/P-psf"),
    ("t_static", "atmosphere/T-R"),
)
_TURB_KEYS = ("turb_n", "turb_e", "turb_d")

#: The measured columns, in file order after ``time_s`` and the two AoA columns.
MEASURED = ("az_g", "ax_g", "qbar_psf", "tas_kt", "elevator_deg", "stabilizer_deg", "theta_deg",
            "ay_g", "q_dps", "p_dps", "r_dps", "phi_deg", "psi_deg", "cas_kt", "mach_mach",
            "altitude_ft", "aileron_deg", "rudder_deg", "flap_deg", "slat_deg")


@dataclass(frozen=True)
class FlightResult:
    """A flown (or rejected) attempt; ``frame``/``meta`` are ``None`` when rejected."""

    draw: FlightDraw
    reason: str = ""
    frame: pd.DataFrame | None = field(default=None, repr=False)
    meta: FlightMeta | None = None
    simulated_s: float = 0.0
    wall_s: float = 0.0
    #: What JSBSim produced (``fly(..., keep_record=True)``), for :func:`measure_flight`.
    record: dict[str, Any] | None = field(default=None, repr=False, compare=False)

    @property
    def ok(self) -> bool:
        return not self.reason


def effective_regime(airframe: Airframe, scenario: Scenario) -> Regime:
    """The aircraft's regime with the scenario's ``[configuration]`` overrides and its
    ``[simulation] max_alpha_deg`` applied."""
    reg = airframe.regime(scenario.regime)
    cfg: dict[str, Any] = dict(scenario.configuration)
    top = scenario.simulation.max_alpha_deg
    if top is not None:
        if reg.limits.scheduled:
            raise ConfigError(
                f"{scenario.source}: [simulation] max_alpha_deg: the {reg.name} regime's AoA "
                f"limit falls with Mach ({airframe.path}); change its schedule there")
        cfg["limits"] = dataclasses.replace(reg.limits, max_alpha_deg=top)
    return dataclasses.replace(reg, **cfg) if cfg else reg


def effective_airframe(airframe: Airframe, scenario: Scenario) -> Airframe:
    """``airframe`` whose regime of the scenario carries the overrides (what trim reads)."""
    reg = effective_regime(airframe, scenario)
    regimes = tuple(reg if r.name == reg.name else r for r in airframe.regimes)
    return dataclasses.replace(airframe, regimes=regimes)


def vane_arm_ft(airframe: Airframe, cg_x_in: float) -> float:
    """Distance of the vane station ahead of the CG (structural x points aft)."""
    return (cg_x_in - airframe.vane.x_in) * FT_PER_IN


def _condition(draw: FlightDraw) -> Condition:
    return Condition(gross_weight_lbs=draw.gross_weight_lbs, cg_pct_mac=draw.cg_pct_mac,
                     altitude_ft=draw.altitude_ft, kcas=draw.kcas,
                     isa_dev_degc=draw.isa_dev_degc, wind_north_fps=draw.wind_north_fps,
                     wind_east_fps=draw.wind_east_fps)


#: ``on_step(flown, recorded)``: called by the loop after every log-rate step from the first
#: logged sample on (the tail included), with the number of steps flown since that sample and
#: a function giving the raw record so far (:func:`measure_flight`'s ``record["raw"]``) at its
#: full length, every sample and turbulence row not yet flown holding the last flown value.
#: Live flights (:mod:`.live`) measure and send samples from it as the flight goes.
StepHook = Callable[[int, Callable[[], dict[str, Any]]], None]


def fly(scenario: Scenario, airframe: Airframe, draw: FlightDraw, duration_s: float,
        flight_id: str, *, keep_record: bool = False,
        on_step: StepHook | None = None) -> FlightResult:
    """Fly one attempt; a rejection is a result with a ``reason``, not an exception.

    ``keep_record`` keeps what JSBSim produced (``FlightResult.record``), from which
    :func:`measure_flight` makes the log through another chain or sensor set-up.
    ``on_step``: see :data:`StepHook`.
    """
    t_wall = time.perf_counter()
    af = effective_airframe(airframe, scenario)
    reg = af.regime(scenario.regime)
    sim = scenario.simulation
    try:
        trimmed = trim_flight(af, scenario.regime, _condition(draw), sim.rate_hz)
    except TrimError as exc:
        return FlightResult(draw, reason=f"trim: {exc}", wall_s=time.perf_counter() - t_wall)
    except ConfigError as exc:
        # An infeasible mass set-up is a scenario range the aircraft cannot fly: say so, do
        # not quietly reshape the drawn distribution by rejecting.
        raise ConfigError(f"{scenario.source}: flight {flight_id} "
                          f"(attempt {draw.attempt}): {exc}") from None
    turb.enable_turbulence(trimmed.fdm, scenario.turbulence, draw.turbulence_seed)
    n_settle, n_log = sample_counts(scenario, duration_s)
    speed_band = condition_ranges(scenario, reg)["kcas"]
    trim_record = {"alpha_deg": trimmed.alpha_deg, "theta_deg": trimmed.theta_deg,
                   "elevator_deg": trimmed.elevator_deg,
                   "stabilizer_deg": trimmed.stabilizer_deg,
                   "throttle_norm": trimmed.throttle_norm, "tas_kt": trimmed.tas_kt,
                   "payload_lbs": trimmed.payload_lbs}
    try:
        raw, reason, frames = _loop(trimmed, af, reg, scenario, draw, n_settle, n_log,
                                    speed_band, on_step)
    finally:
        del trimmed
    simulated = frames / LOG_RATE_HZ
    if reason:
        return FlightResult(draw, reason=reason, simulated_s=simulated,
                            wall_s=time.perf_counter() - t_wall)
    record = {"raw": raw, "trim": trim_record}
    frame, meta = measure_flight(scenario, airframe, draw, flight_id, record)
    return FlightResult(draw, frame=frame, meta=meta, simulated_s=simulated,
                        wall_s=time.perf_counter() - t_wall,
                        record=record if keep_record else None)


def measure_flight(scenario: Scenario, airframe: Airframe, draw: FlightDraw, flight_id: str,
                   record: dict[str, Any], *, vane_arm_ft: float | None = None,
                   vane_natural_hz: float | None = None) -> tuple[pd.DataFrame, FlightMeta]:
    """The log and metadata of a flown ``record`` through ``scenario``'s chain and sensors.

    The JSBSim part of a flight does not depend on the chain or the sensor figures, so a
    record flown under another of them gives the log that flying ``scenario`` would give, as
    long as it has the tail the vane's gust lead needs (fly it with ``vane_gust_lead``).
    ``vane_arm_ft`` and ``vane_natural_hz`` fix the two constants the chain otherwise takes
    over the whole record (mean CG, mean EAS), for a record not flown to its end yet.
    """
    af = effective_airframe(airframe, scenario)
    reg = af.regime(scenario.regime)
    raw = record["raw"]
    frame, extra_meta = _columns(raw, af, reg, scenario, draw, vane_arm_ft, vane_natural_hz)
    extra_meta["trim"] = record["trim"]
    extra_meta["summary"] = summary(frame)
    # JSBSim's own clock at the first and last sample (trim leaves it at 0).
    extra_meta["jsbsim_time_s"] = [float(raw["sim_time"][0]), float(raw["sim_time"][-1])]
    return frame, _meta(scenario, af, reg, draw, flight_id, raw, extra_meta)


def sample_counts(scenario: Scenario, duration_s: float) -> tuple[int, int]:
    """(settling, logged) samples at the log rate of a flight of ``duration_s`` logged
    seconds; :func:`tail_steps` more are flown after them."""
    return (round(scenario.simulation.settle_s * LOG_RATE_HZ),
            round(duration_s * LOG_RATE_HZ) + 1)


def tail_steps(scenario: Scenario) -> int:
    """Log-rate steps flown past the logged window (:data:`TAIL_S` for the vane's gust lead)."""
    return round(TAIL_S * LOG_RATE_HZ) if scenario.chain.vane_gust_lead else 0


def logged_properties(af: Airframe) -> list[tuple[str, str]]:
    """(key, JSBSim property) of everything the flight loop reads at every logged sample."""
    p = af.properties
    props = list(_COMMON_PROPS) + [
        ("elevator", p.elevator_pos_deg), ("aileron", p.aileron_pos_deg),
        ("rudder", p.rudder_pos_deg), ("flap", p.flap_pos), ("gear", p.gear_pos_norm),
        ("stab", af.stabilizer_property[0]),
        # The commands in effect during the step that produced this state.
        ("stick", p.elevator_cmd), ("wheel", p.aileron_cmd), ("pedal", p.rudder_cmd),
        ("throttle", f"{p.throttle_cmd}[0]"),
    ]
    if af.has_slats:
        props.append(("slat", p.slat_pos_deg))
    return props


def _loop(tr: Trimmed, af: Airframe, reg: Regime, scenario: Scenario, draw: FlightDraw,
          n_settle: int, n_log: int, speed_band: tuple[float, float],
          on_step: StepHook | None = None) -> tuple[dict[str, np.ndarray], str, int]:
    fdm = tr.fdm
    pm = fdm.get_property_manager()
    p = af.properties
    stab_scale = af.stabilizer_property[1]
    props = logged_properties(af)
    keys = [k for k, _ in props]
    getters = [_node(pm, name).get_double_value for _, name in props]
    ix = {k: i for i, k in enumerate(keys)}
    i_alpha, i_cas, i_phi, i_theta = ix["alpha"], ix["cas"], ix["phi"], ix["theta"]
    i_q, i_p, i_alt = ix["q"], ix["p"], ix["alt"]

    set_elev = _node(pm, p.elevator_cmd).set_double_value
    set_ail = _node(pm, p.aileron_cmd).set_double_value
    set_rud = _node(pm, p.rudder_cmd).set_double_value
    set_thr = [_node(pm, f"{p.throttle_cmd}[{i}]").set_double_value
               for i in range(af.n_engines)]
    get = {n: _node(pm, n).get_double_value
           for n in (p.elevator_cmd, p.aileron_cmd, p.rudder_cmd, f"{p.throttle_cmd}[0]")}

    n_total = n_settle + n_log
    n_tail = tail_steps(scenario)
    programme = draw_programme(scenario.pilot, n_total, LOG_RATE_HZ, n_settle / LOG_RATE_HZ,
                               draw.pilot_seed)
    loop = PilotLoop(gains=scenario.pilot.loop, elevator_trim=get[p.elevator_cmd](),
                     aileron_trim=get[p.aileron_cmd](), rudder_trim=get[p.rudder_cmd](),
                     throttle_trim=get[f"{p.throttle_cmd}[0]"](), theta_ref_deg=tr.theta_deg,
                     kcas_ref=tr.kcas, dt_s=1.0 / LOG_RATE_HZ)
    stick, wheel, pedal = (programme.stick.tolist(), programme.wheel.tolist(),
                           programme.pedal.tolist())
    steps = scenario.simulation.rate_hz // LOG_RATE_HZ
    run = fdm.run
    commands = loop.commands
    call = operator.call  # list(map(call, getters)): the reads without a Python frame
    lim = reg.limits
    lo_kt, hi_kt = speed_band[0] - SPEED_MARGIN_KT, speed_band[1] + SPEED_MARGIN_KT
    # The envelope as one chained comparison (NaN fails it too); _check names what failed.
    a_lo, a_hi, v_max, bank = (lim.min_alpha_deg, lim.max_alpha_deg, lim.max_kcas,
                               lim.max_bank_deg)
    # Where the limit falls with Mach, it is looked up only above its lowest value.
    a_free, a_at, i_mach = lim.lowest_max_alpha_deg, lim.max_alpha_at, ix["mach"]
    # The logged samples go straight into a preallocated array, row by row. Alone, a numpy
    # row assignment costs about what extending a flat list and one np.fromiter at the end
    # do, but between JSBSim steps the loop measured 0.91x the CPU with it: the flat list
    # kept every sample's floats alive (some 225,000 objects, 5-6 MB per 100 s flight), in
    # all likelihood at the cost of JSBSim's data in the caches.
    n_keys = len(keys)
    buf = np.empty((n_log, n_keys))
    # The turbulence on the integration grid from the first logged sample on (the vane's
    # frozen-field look-ahead), flat n x 3; the axes follow the heading with flight-path
    # gust axes.
    fine: list[float] = []
    fine_add = fine.extend
    n_fine = (n_log + n_tail) * steps
    i_tn, i_te, i_td = (ix[k] for k in _TURB_KEYS)
    turb_get = [getters[i] for i in (i_tn, i_te, i_td)]
    i_psi = ix["psi"]
    tu = scenario.turbulence
    set_psiw = (_node(pm, "atmosphere/psiw-rad").set_double_value
                if tu.enabled and tu.axes == "flight-path" else None)
    align = turb.align_axes
    degs = 180.0 / math.pi
    k_alpha = check_filter_gain(LOG_RATE_HZ, ALPHA_CHECK_TAU_S)
    k_cas = check_filter_gain(LOG_RATE_HZ, SPEED_CHECK_TAU_S)
    alpha_f, cas_f = tr.alpha_deg, tr.kcas
    last = n_total - 1
    for k in range(n_total + n_tail):
        row = list(map(call, getters))
        alpha_f += k_alpha * (row[i_alpha] - alpha_f)
        cas_f += k_cas * (row[i_cas] - cas_f)
        phi = row[i_phi]
        if k < n_total:
            if not (a_lo <= alpha_f <= a_hi and cas_f <= v_max and -bank <= phi <= bank
                    and lo_kt <= cas_f <= hi_kt and row[i_alt] >= MIN_ALTITUDE_FT
                    and (alpha_f <= a_free or alpha_f <= a_at(row[i_mach]))):
                reason = _check(row, alpha_f, cas_f, i_phi, i_alt, i_mach, lim, lo_kt, hi_kt)
                if reason:
                    return {}, f"{reason} at t={(k - n_settle) / LOG_RATE_HZ:.2f} s", k
            j = k
        else:
            j = last
        elev, ail, rud, thr = commands(row[i_theta], row[i_q] * degs, phi, row[i_p] * degs,
                                       row[i_cas], stick[j], wheel[j], pedal[j])
        if set_psiw is not None:
            align(set_psiw, row[i_psi])
        set_elev(elev)
        set_ail(ail)
        set_rud(rud)
        for s in set_thr:
            s(thr)
        if k < n_settle:
            for _ in range(steps):
                run()
            continue
        if k < n_total:
            buf[k - n_settle] = row
        fine_add((row[i_tn], row[i_te], row[i_td]))
        for _ in range(steps - 1):
            run()
            fine_add(map(call, turb_get))
        run()
        if on_step is not None:
            flown = k - n_settle + 1
            on_step(flown, functools.partial(_recorded, buf, fine, min(flown, n_log),
                                             flown * steps, n_fine,
                                             (ix, stab_scale, af, programme)))
    fine = np.fromiter(fine, dtype=float, count=3 * n_fine).reshape(n_fine, 3)
    if not np.isfinite(buf).all():
        col = keys[int(np.argwhere(~np.isfinite(buf))[0][1])]
        return {}, f"diverged: non-finite {col}", n_total
    if not np.isfinite(fine).all():
        return {}, "diverged: non-finite turbulence after the logged window", n_total + n_tail
    return _raw(buf, fine, ix, stab_scale, af, programme), "", n_total + n_tail


def _recorded(logged: np.ndarray, fine: list[float], n_rows: int, n_fine: int,
              n_fine_all: int, how: tuple[Any, ...]) -> dict[str, Any]:
    """The raw record of the first ``n_rows`` logged rows and ``n_fine`` turbulence rows, at
    full length (``len(logged)`` samples, ``n_fine_all`` turbulence rows): what is not flown
    yet holds the last flown value (see :data:`StepHook`)."""
    n_log = len(logged)
    buf = logged[:n_rows]
    f = np.fromiter(fine, dtype=float, count=3 * n_fine).reshape(n_fine, 3)
    f = np.concatenate([f, np.repeat(f[-1:], n_fine_all - n_fine, axis=0)])
    raw = _raw(buf, f, *how)
    for key in {*how[0], "slat"}:
        raw[key] = np.concatenate([raw[key], np.full(n_log - n_rows, raw[key][-1])])
    return raw


def _raw(buf: np.ndarray, fine: np.ndarray, ix: dict[str, int], stab_scale: float,
         af: Airframe, programme: Any) -> dict[str, Any]:
    """The loop's buffers as the raw record (one array per key, in the log's units)."""
    raw: dict[str, Any] = {k: buf[:, i].copy() for k, i in ix.items()}
    raw["stab"] = raw["stab"] * stab_scale
    raw["flap"] = raw["flap"] / af.scaling.flap_pos_per_deg
    if not af.has_slats:
        raw["slat"] = np.zeros(len(buf))
    raw["_manoeuvres"] = programme.manoeuvres
    raw["_turbulence_fine"] = fine
    return raw


def _check(row: list[float], alpha: float, cas: float, i_phi: int, i_alt: int, i_mach: int,
           lim: Any, lo_kt: float, hi_kt: float) -> str:
    phi, alt, mach = row[i_phi], row[i_alt], row[i_mach]
    # A NaN anywhere reaches AoA and speed within a step; NaN fails every comparison below.
    top = lim.max_alpha_at(mach) if mach == mach else lim.max_alpha_deg
    if not (lim.min_alpha_deg <= alpha <= top):
        if alpha > top:
            if top < lim.max_alpha_deg:
                return f"stall: AoA (filtered) {alpha:.3f} deg > {top:.3f} deg at M {mach:.3f}"
            return f"stall: AoA (filtered) {alpha:.2f} deg > {top:g} deg"
        if alpha < lim.min_alpha_deg:
            return f"AoA (filtered) {alpha:.2f} deg < {lim.min_alpha_deg:g} deg"
        return "diverged: non-finite AoA"
    if cas > lim.max_kcas:
        return f"overspeed: {cas:.1f} KCAS (filtered) > {lim.max_kcas:g}"
    if abs(phi) > lim.max_bank_deg:
        return f"bank: |phi| {abs(phi):.1f} deg > {lim.max_bank_deg:g} deg"
    if not lo_kt <= cas <= hi_kt:
        if cas != cas:
            return "diverged: non-finite airspeed"
        return f"left regime: {cas:.1f} KCAS (filtered) outside [{lo_kt:g}, {hi_kt:g}]"
    if alt < MIN_ALTITUDE_FT:
        return f"left regime: altitude {alt:.0f} ft < {MIN_ALTITUDE_FT:g} ft"
    return ""


def summary(frame: pd.DataFrame) -> dict[str, float]:
    """Envelope covered by a flight (true values), for the manifest and coverage checks."""
    out: dict[str, float] = {}
    for col in ("alpha_true_deg", "az_true_g", "cas_true_kt", "theta_true_deg", "phi_true_deg"):
        stem, unit = col.rsplit("_", 1)
        x = frame[col].to_numpy()
        out[f"{stem}_min_{unit}"] = float(x.min())
        out[f"{stem}_max_{unit}"] = float(x.max())
    out["altitude_start_ft"] = float(frame["altitude_true_ft"].iloc[0])
    out["altitude_end_ft"] = float(frame["altitude_true_ft"].iloc[-1])
    return out


def _node(pm: Any, name: str) -> Any:
    node = pm.get_node(name, False)
    if node is None:
        raise ConfigError(f"JSBSim property {name!r} (aircraft description) does not exist")
    return node


def installation(scenario: Scenario, reg: Regime) -> Installation:
    """The campaign airframe's fixed residuals in this regime's flap setting (none if the
    sensors are noise-free)."""
    if scenario.sensors.mode == "noise-free":
        return Installation()
    seed = scenario.chain.airframe_seed
    return draw_installation(scenario.chain, scenario.seed if seed is None else seed,
                             reg.flap_deg)


def _columns(raw: dict[str, np.ndarray], af: Airframe, reg: Regime, scenario: Scenario,
             draw: FlightDraw, arm: float | None = None, natural_hz: float | None = None
             ) -> tuple[pd.DataFrame, dict[str, Any]]:
    n = len(raw["alpha"])
    w = raw["weight"]
    true = {
        "az_g": -raw["fbz"] / w,
        "ax_g": raw["fbx"] / w,
        "qbar_psf": raw["qbar"],
        "tas_kt": raw["tas"],
        "elevator_deg": raw["elevator"],
        "stabilizer_deg": raw["stab"],
        "theta_deg": raw["theta"],
        "ay_g": raw["fby"] / w,
        "q_dps": np.degrees(raw["qi"]),
        "p_dps": np.degrees(raw["pi"]),
        "r_dps": np.degrees(raw["ri"]),
        "phi_deg": raw["phi"],
        "psi_deg": raw["psi"],
        "cas_kt": raw["cas"],
        "mach_mach": raw["mach"],
        "altitude_ft": raw["alt"],
        "aileron_deg": raw["aileron"],
        "rudder_deg": raw["rudder"],
        "flap_deg": raw["flap"],
        "slat_deg": raw["slat"],
    }
    channels = sens.resolve(scenario.sensors, scenario.source)
    if arm is None:
        arm = vane_arm_ft(af, float(np.mean(raw["cg_x"])))
    rec = Record(true_cg=true, signals=raw, vane_arm_ft=arm, rate_hz=LOG_RATE_HZ,
                 turbulence_ned=raw["_turbulence_fine"],
                 fine_rate_hz=float(scenario.simulation.rate_hz), vane_natural_hz=natural_hz)
    out = apply_chain(rec, scenario.chain, channels, installation(scenario, reg),
                      draw.sensor_seed)
    measured, true, vane, vane_true = out.measured, out.true, out.vane, out.vane_true
    # Rates: the gyro measures inertial rates; the true columns hold the Earth-relative ones.
    true["q_dps"], true["p_dps"], true["r_dps"] = (np.degrees(raw["q"]), np.degrees(raw["p"]),
                                                   np.degrees(raw["r"]))
    cols: dict[str, np.ndarray] = {
        "time_s": np.arange(n) / LOG_RATE_HZ,
        "alpha_true_deg": raw["alpha"],
        "alpha_vane_deg": vane,
    }
    cols.update({c: measured[c] for c in MEASURED})
    cols["alpha_vane_true_deg"] = vane_true
    cols.update({sens.true_name(c): true[c] for c in MEASURED})
    cols.update({
        "beta_deg": raw["beta"],
        "gamma_deg": raw["gamma"],
        "gear_norm": raw["gear"],
        "throttle_norm": raw["throttle"],
        "stick_norm": raw["stick"],
        "wheel_norm": raw["wheel"],
        "pedal_norm": raw["pedal"],
        "gross_weight_lbs": raw["weight"],
        sens.FMS_WEIGHT_COLUMN: sens.measure_weight(raw["weight"], channels["weight"],
                                                    draw.sensor_seed, LOG_RATE_HZ),
        "cg_x_in": raw["cg_x"],
        "cg_mac_pct": 100.0 * (raw["cg_x"] - af.lemac_in) / af.mac_in,
        "turb_north_fps": raw["turb_n"],
        "turb_east_fps": raw["turb_e"],
        "turb_down_fps": raw["turb_d"],
        **out.extra_true,
    })
    extra_meta: dict[str, Any] = {"vane_arm_ft": arm,
                                  "sensors": sens.settings_record(channels),
                                  "chain": out.meta}
    rng = np.random.default_rng(draw.sections_seed)
    for name, apply in section_appliers(scenario):
        extra_meta[name] = apply(cols, scenario.sections[name], rng, draw.split)
    return pd.DataFrame(cols), extra_meta


def _meta(scenario: Scenario, af: Airframe, reg: Regime, draw: FlightDraw, flight_id: str,
          raw: dict[str, Any], extra_meta: dict[str, Any]) -> FlightMeta:
    conditions = draw.conditions()
    conditions.update({"flap_deg": reg.flap_deg, "slat_deg": reg.slat_deg,
                       "gear_down_bool": reg.gear_down, "gamma_deg": reg.gamma_deg})
    extra = {
        "scenario_hash": scenario.digest,
        # The scenario's digest leaves the aircraft out: a resumed campaign compares this too.
        "aircraft_sha256": af.sha256,
        # The file name only: the same scenario run from another directory gives the same bytes.
        "scenario_file": Path(scenario.source).name,
        "jsbsim_version": jsbsim.__version__,
        "integration_rate_hz": scenario.simulation.rate_hz,
        "settle_s": scenario.simulation.settle_s,
        "index": draw.index,
        "attempt": draw.attempt,
        "seeds": draw.seeds(),
        "turbulence": turb.settings_record(scenario.turbulence, draw.turbulence_seed),
        "pilot": {"loop": dataclasses.asdict(scenario.pilot.loop),
                  "manoeuvres": [m.to_dict() for m in raw["_manoeuvres"]]},
        "accelerometer_convention": "az_g = normal load factor (+1 level flight, up), "
                                    "ax_g forward, ay_g right; specific force at the IMU "
                                    "station (chain.imu_arm_ft from the CG: forward, right, "
                                    "down); a*_cg_true_g at the CG",
        **extra_meta,
    }
    return FlightMeta(flight_id=flight_id, regime=scenario.regime, split=draw.split,
                      sample_rate_hz=float(LOG_RATE_HZ), aircraft=af.name, seed=scenario.seed,
                      scenario=scenario.name, conditions=conditions, extra=extra)
