"""Apply a measurement chain to one recorded flight: station truth, sensor errors, buses.

Order per signal (each step a pure function of :mod:`.imu`, :mod:`.vane`, :mod:`.airdata`,
:mod:`.bus` or ``sensors.py``):

1. the error-free value at the sensor's station (the ``_true`` columns): accelerometers moved
   from the CG to the IMU (lever-arm terms), the vane's local flow angle with the gust it meets;
2. the sensor: IMU boresight residual, vane mechanics and calibration residual, then the
   channel's lag, per-flight bias, white noise and word resolution (``sensors.measure``); air
   data either per channel (ideal) or derived from measured pressures and TAT (pitot-static);
3. the bus: refresh, latency and the recorder's sample-and-hold at 50 Hz.

Random streams: every column keeps its own generator keyed by (sensor seed, column name) as
in ``sensors.py``; the pressures, TAT and each bus's phase have their own keys, so the ideal
chain draws exactly what the generator drew before the chain existed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigError
from .. import sensors as sens
from . import airdata, bus, imu, vane
from .installation import Installation
from .spec import BUS_OF, ChainSpec

#: JSBSim's weight/mass ratio (inertia/weight-lbs = mass-slugs * 32.174049): 1 g in ft/s^2.
G_FPS2 = 32.174049
_ACCEL = ("ax_g", "ay_g", "az_g")
#: Columns the pitot-static ADC derives (and their sensors.py channels).
_ADC_COLUMNS = {"qbar_psf": "qbar", "tas_kt": "airspeed", "cas_kt": "airspeed",
                "mach_mach": "mach", "altitude_ft": "altitude"}


@dataclass(frozen=True)
class Record:
    """What the chain needs of one flight, at the 50 Hz log rate unless said otherwise.

    ``true_cg`` maps each measured column name to its error-free value at the CG (the gyro
    columns hold inertial rates, as the gyros read them). ``signals`` holds the JSBSim
    signals by the flight loop's keys (``alpha``, ``q``, ``qidot``, ``u_aero``, ``p_static``,
    ...). ``turbulence_ned`` is the turbulence velocity (n x 3, ft/s) on the integration grid
    from the first logged sample on, ``fine_rate_hz`` its rate (it may run past the log end).
    """

    true_cg: Mapping[str, np.ndarray]
    signals: Mapping[str, np.ndarray]
    vane_arm_ft: float
    rate_hz: float
    turbulence_ned: np.ndarray | None = None
    fine_rate_hz: float = 0.0
    #: The vane's natural frequency for the flight; ``None``: from the record's mean EAS (a
    #: live flight, whose record is not complete yet, fixes it beforehand).
    vane_natural_hz: float | None = None


@dataclass(frozen=True)
class Measured:
    """The chain's output: measured and station-true columns, extra truth, metadata."""

    measured: dict[str, np.ndarray]
    true: dict[str, np.ndarray]
    vane: np.ndarray
    vane_true: np.ndarray
    extra_true: dict[str, np.ndarray]
    meta: dict[str, Any]


def check_overrides(spec: ChainSpec, sensors: sens.SensorSpec, source: str) -> None:
    """Refuse sensor figures the chain would ignore (derived air data in pitot-static mode)."""
    if spec.airdata != "pitot-static":
        return
    for ch in sens.AIRDATA_CHANNELS:
        ignored = sorted(set(sensors.overrides.get(ch, {})) - {"resolution"})
        if ignored:
            raise ConfigError(
                f"{source}: key 'sensors.{ch}.{ignored[0]}': has no effect with "
                "chain.airdata = 'pitot-static' (qbar, airspeed, Mach and altitude are derived "
                "from [sensors.static], [sensors.pitot] and [sensors.tat]; only their "
                "resolution applies)")


def apply_chain(rec: Record, spec: ChainSpec, channels: Mapping[str, sens.ChannelSpec],
                inst: Installation, seed: int) -> Measured:
    """Measured columns of one flight through the chain ``spec`` (module docstring)."""
    s = rec.signals
    rate = rec.rate_hz
    true = {c: np.asarray(v, dtype=float) for c, v in rec.true_cg.items()}
    extra = {c.replace("_g", "_cg_true_g"): true[c] for c in _ACCEL}
    omega = np.column_stack([s["pi"], s["qi"], s["ri"]])
    omega_dot = np.column_stack([s["pidot"], s["qidot"], s["ridot"]])
    true["ax_g"], true["ay_g"], true["az_g"] = imu.accelerometers_at(
        true["ax_g"], true["ay_g"], true["az_g"], omega, omega_dot, spec.imu_arm_ft, G_FPS2)

    # The unit's boresight residual is an error of what it reads, not of the station truth.
    sensed = dict(true)
    sensed["ax_g"], sensed["az_g"], sensed["theta_deg"] = imu.misaligned(
        true["ax_g"], true["az_g"], true["theta_deg"], inst.imu_pitch_deg)
    independent = {c: x for c, x in sensed.items()
                   if not (spec.airdata == "pitot-static" and c in _ADC_COLUMNS)}
    measured = sens.measure_all(independent, channels, seed, rate)
    if spec.airdata == "pitot-static":
        measured.update(_pitot_static(s, true, channels, inst, seed, rate))

    vane_true, vane_meta = _vane_station(rec, spec)
    x = vane_true
    if spec.vane_order == 2:
        x = vane.second_order(x, vane_meta["natural_hz"], spec.vane_damping, rate)
    x = vane.calibration_residual(x, inst.vane_gain, inst.vane_offset_deg)
    vane_measured = sens.measure(x, channels["vane"], sens.column_rng(seed, "alpha_vane_deg"),
                                 rate)

    phases = {b: bus.draw_phase(sens.column_rng(seed, f"bus:{b}"), spec.buses[b].refresh_hz)
              for b in sorted(spec.buses)}
    held: dict[str, np.ndarray] = {}
    for b, bs in sorted(spec.buses.items()):
        if not bs.synchronous:
            held[b] = bus.hold_indices(len(vane_true), rate, bs.refresh_hz, bs.latency_s,
                                       phases[b])
    for c in list(measured):
        b = BUS_OF.get(sens.CHANNEL_OF[c])
        if b in held:
            measured[c] = bus.sample_and_hold(measured[c], held[b])
    if "adc" in held:
        vane_measured = bus.sample_and_hold(vane_measured, held["adc"])

    meta = {"preset": spec.preset, "settings": spec.to_dict(),
            "installation": inst.to_dict(), "bus_phase_s": phases,
            "imu_arm_ft": list(spec.imu_arm_ft), **vane_meta}
    return Measured(measured=measured, true=true, vane=vane_measured, vane_true=vane_true,
                    extra_true=extra, meta=meta)


def _vane_station(rec: Record, spec: ChainSpec) -> tuple[np.ndarray, dict[str, Any]]:
    """Error-free local flow angle at the vane, and what the metadata records about it."""
    s = rec.signals
    arm = rec.vane_arm_ft
    meta: dict[str, Any] = {"vane_gust_lead": spec.vane_gust_lead}
    if spec.vane_order == 2 and rec.vane_natural_hz is not None:
        meta["natural_hz"] = rec.vane_natural_hz
    elif spec.vane_order == 2:
        eas = s["vt_fps"] * np.sqrt((s["p_static"] / 2116.22) / (s["t_static"] / 518.67))
        keas = float(np.mean(eas)) * vane.KEAS_PER_FPS_SL
        meta["natural_hz"] = vane.natural_frequency_hz(spec.vane_natural_hz,
                                                       spec.vane_reference_keas, keas)
    if not spec.vane_gust_lead:
        return vane.small_angle_alpha(s["alpha"], s["q"], s["vt_fps"], arm), meta
    if rec.turbulence_ned is None:
        raise ValueError("the vane's gust lead needs the turbulence record")
    t = np.arange(len(s["alpha"])) / rec.rate_hz
    lead = arm / np.maximum(s["vt_fps"], 1.0)
    room = (len(rec.turbulence_ned) - 1) / rec.fine_rate_hz - t[-1]
    if lead.max() > room:
        raise ConfigError(f"vane gust lead l/V up to {lead.max():.2f} s ({arm:.0f} ft ahead "
                          f"of the CG) exceeds the {room:.2f} s flown past the log")
    ahead = vane.frozen_field_lead(rec.turbulence_ned, rec.fine_rate_hz, t, lead)
    here = vane.frozen_field_lead(rec.turbulence_ned, rec.fine_rate_hz, t, np.zeros_like(t))
    diff = vane.ned_to_body(ahead - here, s["phi"], s["theta"], s["psi"])
    meta["vane_lead_s"] = [float(lead.min()), float(lead.max())]
    return vane.local_alpha(s["u_aero"], s["w_aero"], s["q"], arm, diff), meta


def _pitot_static(s: Mapping[str, np.ndarray], true: Mapping[str, np.ndarray],
                  channels: Mapping[str, sens.ChannelSpec], inst: Installation, seed: int,
                  rate: float) -> dict[str, np.ndarray]:
    """qbar, CAS, TAS, Mach and altitude of the ADC from measured p_s, p_t and TAT."""
    p_s = np.asarray(s["p_static"], dtype=float)
    mach = np.asarray(true["mach_mach"], dtype=float)
    p_t = airdata.total_pressure(p_s, mach)
    t_s_k = np.asarray(s["t_static"], dtype=float) / 1.8
    port = p_s + inst.static_position_error * (p_t - p_s)
    ps_m = sens.measure(port, channels["static"], sens.column_rng(seed, "p_static_psf"), rate)
    pt_m = sens.measure(p_t, channels["pitot"], sens.column_rng(seed, "p_total_psf"), rate)
    tat_m = sens.measure(airdata.total_temperature(t_s_k, mach), channels["tat"],
                         sens.column_rng(seed, "tat_k"), rate)
    out = airdata.adc_outputs(pt_m, ps_m, tat_m, {
        "p_s_psf": p_s, "t_s": t_s_k, "mach": mach, "cas_kt": true["cas_kt"],
        "tas_kt": true["tas_kt"], "altitude_ft": true["altitude_ft"]})
    return {c: sens.quantise(out[c], channels[ch].resolution) for c, ch in _ADC_COLUMNS.items()}
