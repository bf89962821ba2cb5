"""A fresh JSBSim instance per flight, its mass set-up, and the trim in one regime.

:func:`new_fdm` builds an ``FGFDMExec`` with output off, the description's presets applied, the
model loaded and the engines running. :func:`trim_flight` sets weight, CG, configuration and the
flight condition and trims (JSBSim full trim: alpha, throttle, pitch trim). The returned
:class:`Trimmed` holds the live instance, ready for the flight loop, with turbulence OFF: the
trim runs the model with dt = 0 and would consume turbulence random numbers (and Tustin
turbulence enabled before trim yields NaN), so the loop seeds and enables it afterwards.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import jsbsim

from ..errors import ConfigError, TrimError
from .airframe import Airframe, Regime

#: Accelerations left after a successful trim must be below these (ft/s^2, rad/s^2).
_MAX_RESIDUAL_LIN = 0.1
_MAX_RESIDUAL_ANG = 0.01
#: Achieved gross weight / CG must match the request to this (lbs, %MAC).
_MASS_TOL_LBS = 1.0
_CG_TOL_PCT = 0.05


@dataclass(frozen=True)
class Condition:
    """One flight condition. ``gamma_deg=None`` takes the regime's flight-path angle."""

    gross_weight_lbs: float
    cg_pct_mac: float
    altitude_ft: float
    kcas: float
    isa_dev_degc: float = 0.0
    wind_north_fps: float = 0.0
    wind_east_fps: float = 0.0
    gamma_deg: float | None = None

    def describe(self) -> str:
        """Short text naming the condition, for error messages."""
        gamma = "" if self.gamma_deg is None else f", gamma {self.gamma_deg:g} deg"
        return (f"{self.gross_weight_lbs:.0f} lbs, CG {self.cg_pct_mac:.1f} %MAC, "
                f"{self.altitude_ft:.0f} ft, {self.kcas:.1f} KCAS, ISA{self.isa_dev_degc:+g} C"
                f"{gamma}")


@dataclass(frozen=True)
class Trimmed:
    """A trimmed aircraft: the live JSBSim instance and what the trim found.

    ``gamma_deg`` is the air-relative flight-path angle (theta - alpha, wings level); with wind
    the ground-relative one differs. ``stabilizer_deg`` is what the logs carry under that name
    (the pitch-trim position for aircraft without a stabilizer).
    """

    fdm: jsbsim.FGFDMExec = field(repr=False, compare=False)
    airframe: Airframe = field(repr=False)
    regime: Regime = field(repr=False)
    condition: Condition
    alpha_deg: float
    theta_deg: float
    gamma_deg: float
    elevator_deg: float
    stabilizer_deg: float
    pitch_trim_norm: float
    throttle_norm: float
    kcas: float
    tas_kt: float
    gross_weight_lbs: float
    cg_pct_mac: float
    payload_lbs: float


def aircraft_path(airframe: Airframe) -> Path:
    """The directory JSBSim loads ``airframe.model`` from (a derived copy if one is needed)."""
    if airframe.source == "project":
        return airframe.path.parent
    stock = Path(jsbsim.get_default_root_dir()) / "aircraft"
    if not (airframe.derive.strip_io or airframe.derive.payload_pointmass_at):
        return stock
    return _derive_model(airframe, stock)


def _derive_model(airframe: Airframe, stock: Path) -> Path:
    """A copy of a stock model with sockets/outputs removed or a payload point mass added.

    Stock files are never edited. The copy lives in the temporary directory under a name
    hashed from the stock file and the changes, so every process (and every campaign worker)
    reuses the same bytes and nothing accumulates; it is built in a sibling and renamed.
    """
    src_dir = stock / airframe.model
    src = src_dir / f"{airframe.model}.xml"
    if not src.is_file():
        raise ConfigError(f"{airframe.path}: model: no JSBSim aircraft {src}")
    # The copy's folders (Systems/, Engines/, ...) come from the same wheel: its version
    # covers them, the main file's bytes alone would not.
    digest = hashlib.sha256(src.read_bytes() + repr(airframe.derive).encode()
                            + jsbsim.__version__.encode()).hexdigest()[:16]
    out_root = Path(tempfile.gettempdir()) / f"aoa_vs_{airframe.model}_{digest}"
    if (out_root / airframe.model / f"{airframe.model}.xml").is_file():
        return out_root
    tree = ET.parse(src)
    root = tree.getroot()
    if airframe.derive.strip_io:
        for tag in ("input", "output"):
            for el in root.findall(tag):
                root.remove(el)
    at = airframe.derive.payload_pointmass_at
    if at is not None:
        mb = root.find("mass_balance")
        if mb is None:
            raise ConfigError(f"{airframe.path}: derive: {src} has no <mass_balance>")
        pm = ET.SubElement(mb, "pointmass", name="aoa_vs_payload")
        ET.SubElement(pm, "weight", unit="LBS").text = "0"
        loc = ET.SubElement(pm, "location", unit="IN")
        for axis, val in zip("xyz", (at.x_in, at.y_in, at.z_in), strict=True):
            ET.SubElement(loc, axis).text = repr(val)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_root.name}.", dir=out_root.parent))
    try:
        (staging / airframe.model).mkdir()
        tree.write(staging / airframe.model / f"{airframe.model}.xml", encoding="utf-8",
                   xml_declaration=True)
        for sub in ("Systems", "Engines"):
            if (src_dir / sub).is_dir():
                shutil.copytree(src_dir / sub, staging / airframe.model / sub)
        try:
            os.replace(staging, out_root)
        except OSError:  # another process won the race: its copy has the same bytes
            if not out_root.is_dir():
                raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out_root


def new_fdm(airframe: Airframe, rate_hz: float) -> jsbsim.FGFDMExec:
    """A fresh ``FGFDMExec``: output off, presets applied, model loaded, engines running."""
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"rate_hz: must be a positive number, got {rate_hz!r}")
    fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
    fdm.set_debug_level(0)
    fdm.disable_output()
    fdm.set_aircraft_path(str(aircraft_path(airframe)))
    for prop, value in airframe.presets:
        fdm[prop] = value
    # FCS components (actuators, kinematics, integrators, filters) take dt when they are
    # built: set it before loading, or they run at the default 120 Hz while time runs at ours.
    fdm.set_dt(1.0 / rate_hz)
    if not fdm.load_model(airframe.model):
        raise ConfigError(f"{airframe.path}: model: JSBSim could not load {airframe.model!r}")
    fdm["atmosphere/turb-type"] = 0
    fdm["propulsion/set-running"] = -1
    return fdm


def set_mass(fdm: jsbsim.FGFDMExec, airframe: Airframe, gross_weight_lbs: float,
             cg_pct_mac: float) -> float:
    """Set fuel and the payload point mass for the gross weight and CG; return payload lbs.

    The payload weight closes the weight balance, its station closes the moment balance. Needs
    the initial conditions already set (calls ``run_ic`` to let JSBSim compute the mass
    properties). Infeasible requests raise :class:`ConfigError`.
    """
    m = airframe.mass
    i = m.payload_pointmass
    per_tank = m.fuel_lbs / len(m.fuel_tanks)
    for t in m.fuel_tanks:
        fdm[f"propulsion/tank[{t}]/contents-lbs"] = per_tank
    fdm[f"inertia/pointmass-weight-lbs[{i}]"] = 0.0
    fdm.run_ic()
    w0, x0 = fdm["inertia/weight-lbs"], fdm["inertia/cg-x-in"]
    payload = gross_weight_lbs - w0
    if payload < 0:
        raise ConfigError(
            f"{airframe.path}: gross weight {gross_weight_lbs:.0f} lbs is below empty weight "
            f"plus fuel ({w0:.0f} lbs)")
    x_target = airframe.cg_x_in(cg_pct_mac)
    if payload < 1.0:
        x_pay = x0
        if abs(x0 - x_target) > _CG_TOL_PCT / 100 * airframe.mac_in:
            raise ConfigError(
                f"{airframe.path}: CG {cg_pct_mac:.1f} %MAC unreachable with no payload "
                f"(CG is {airframe.cg_pct_mac(x0):.1f} %MAC)")
    else:
        x_pay = (gross_weight_lbs * x_target - w0 * x0) / payload
    if not m.payload_x_range_in.contains(x_pay):
        raise ConfigError(
            f"{airframe.path}: CG {cg_pct_mac:.1f} %MAC at {gross_weight_lbs:.0f} lbs needs the "
            f"payload at x = {x_pay:.0f} in, outside mass.payload_x_range_in "
            f"[{m.payload_x_range_in.lo:g}, {m.payload_x_range_in.hi:g}]")
    fdm[f"inertia/pointmass-weight-lbs[{i}]"] = payload
    fdm[f"inertia/pointmass-location-X-inches[{i}]"] = x_pay
    return payload


def _set_condition(fdm: jsbsim.FGFDMExec, airframe: Airframe, regime: Regime, c: Condition,
                   gamma_deg: float) -> None:
    p, s = airframe.properties, airframe.scaling
    fdm["ic/h-sl-ft"] = c.altitude_ft
    fdm["ic/psi-true-deg"] = 0.0
    fdm["ic/phi-deg"] = 0.0
    fdm["ic/beta-deg"] = 0.0
    fdm["atmosphere/delta-T"] = 1.8 * c.isa_dev_degc  # JSBSim takes the bias in Rankine
    fdm["ic/vc-kts"] = c.kcas
    fdm["ic/gamma-deg"] = gamma_deg
    fdm[p.flap_cmd] = regime.flap_deg * s.flap_cmd_per_deg
    if airframe.has_slats:
        fdm[p.slat_cmd] = regime.slat_deg * s.slat_cmd_per_deg
    fdm[p.gear_cmd] = 1.0 if regime.gear_down else 0.0
    fdm["atmosphere/turb-type"] = 0


def trim_flight(airframe: Airframe, regime: str, condition: Condition,
                rate_hz: float) -> Trimmed:
    """Trim ``airframe`` in ``regime`` at ``condition`` (steady wings-level flight).

    Raises :class:`TrimError` naming the condition and the reason when JSBSim's trim fails,
    lands outside the regime's AoA limits (e.g. on the post-stall root), leaves residual
    accelerations or non-finite values; never returns NaN.
    """
    reg = airframe.regime(regime)
    c = condition
    gamma = reg.gamma_deg if c.gamma_deg is None else c.gamma_deg
    values = (c.gross_weight_lbs, c.cg_pct_mac, c.altitude_ft, c.kcas, c.isa_dev_degc,
              c.wind_north_fps, c.wind_east_fps, gamma)
    if not all(math.isfinite(v) for v in values) or c.kcas <= 0 or c.gross_weight_lbs <= 0:
        raise ConfigError(f"condition: non-finite or non-positive value in {c!r}")
    where = f"{airframe.name} {regime} at {c.describe()}"
    if c.kcas > reg.limits.max_kcas:
        raise TrimError(f"trim failed for {where}: above the limit speed "
                        f"{reg.limits.max_kcas:g} KCAS")

    fdm = new_fdm(airframe, rate_hz)
    _set_condition(fdm, airframe, reg, c, gamma)
    payload = set_mass(fdm, airframe, c.gross_weight_lbs, c.cg_pct_mac)
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    try:
        fdm.do_trim(1)
    except Exception as exc:  # jsbsim.TrimFailureError, or RuntimeError on odd states
        raise TrimError(f"trim failed for {where}: JSBSim: {str(exc).strip() or 'no solution'}"
                        ) from exc
    if c.wind_north_fps or c.wind_east_fps:
        _add_wind(fdm, c)
    return _check_trim(fdm, airframe, reg, c, gamma, payload, where)


def _add_wind(fdm: jsbsim.FGFDMExec, c: Condition) -> None:
    """Re-initialise the zero-wind trim in a steady wind with the same air-relative state.

    JSBSim's trim in wind drifts off the requested airspeed (it holds ground-relative
    quantities), so the trim runs in still air and the ground velocity then becomes the air
    velocity plus the wind; controls keep their trimmed values.
    """
    theta, alpha = fdm["attitude/theta-deg"], fdm["aero/alpha-deg"]
    vt, gamma_air = fdm["velocities/vt-fps"], math.radians(theta - alpha)
    # ic/vw-north/east are read-only; magnitude + direction (blowing towards) set them.
    fdm["ic/vw-mag-fps"] = math.hypot(c.wind_north_fps, c.wind_east_fps)
    fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(c.wind_east_fps, c.wind_north_fps))
    fdm["ic/theta-deg"] = theta
    fdm["ic/phi-deg"] = 0.0
    fdm["ic/psi-true-deg"] = 0.0
    fdm["ic/vn-fps"] = vt * math.cos(gamma_air) + c.wind_north_fps
    fdm["ic/ve-fps"] = c.wind_east_fps
    fdm["ic/vd-fps"] = -vt * math.sin(gamma_air)
    fdm.run_ic()


def _check_trim(fdm: jsbsim.FGFDMExec, airframe: Airframe, reg: Regime, c: Condition,
                gamma: float, payload: float, where: str) -> Trimmed:
    p = airframe.properties
    stab_prop, stab_scale = airframe.stabilizer_property
    out = Trimmed(
        fdm=fdm, airframe=airframe, regime=reg, condition=c,
        alpha_deg=fdm["aero/alpha-deg"], theta_deg=fdm["attitude/theta-deg"],
        gamma_deg=fdm["attitude/theta-deg"] - fdm["aero/alpha-deg"],
        elevator_deg=fdm[p.elevator_pos_deg],
        stabilizer_deg=fdm[stab_prop] * stab_scale, pitch_trim_norm=fdm[p.pitch_trim_cmd],
        throttle_norm=fdm[f"{p.throttle_cmd}[0]"], kcas=fdm["velocities/vc-kts"],
        tas_kt=fdm["velocities/vtrue-kts"], gross_weight_lbs=fdm["inertia/weight-lbs"],
        cg_pct_mac=airframe.cg_pct_mac(fdm["inertia/cg-x-in"]), payload_lbs=payload,
    )
    numbers = {k: v for k, v in vars(out).items() if isinstance(v, float)}
    bad = [k for k, v in numbers.items() if not math.isfinite(v)]
    if bad:
        raise TrimError(f"trim failed for {where}: non-finite {', '.join(bad)}")
    lim = reg.limits
    top = lim.max_alpha_at(fdm["velocities/mach"])
    if not lim.min_alpha_deg <= out.alpha_deg <= top:
        raise TrimError(f"trim failed for {where}: AoA {out.alpha_deg:.1f} deg outside "
                        f"[{lim.min_alpha_deg:g}, {top:.3g}] (stall or no lift)")
    residual_lin = max(abs(fdm["accelerations/udot-ft_sec2"]),
                       abs(fdm["accelerations/wdot-ft_sec2"]))
    residual_ang = abs(fdm["accelerations/qdot-rad_sec2"])
    if residual_lin > _MAX_RESIDUAL_LIN or residual_ang > _MAX_RESIDUAL_ANG:
        raise TrimError(f"trim failed for {where}: residual accelerations "
                        f"{residual_lin:.3g} ft/s^2, {residual_ang:.3g} rad/s^2")
    if (abs(out.gross_weight_lbs - c.gross_weight_lbs) > _MASS_TOL_LBS
            or abs(out.cg_pct_mac - c.cg_pct_mac) > _CG_TOL_PCT):
        raise TrimError(f"trim failed for {where}: mass set-up gave "
                        f"{out.gross_weight_lbs:.0f} lbs, {out.cg_pct_mac:.2f} %MAC")
    if abs(out.kcas - c.kcas) > 0.5:
        raise TrimError(f"trim failed for {where}: speed drifted to {out.kcas:.1f} KCAS")
    return out
