"""The AoA vane at its station: local flow angle, gust lead, calibration residual, dynamics.

Local flow angle. The vane sits ``l`` ft ahead of the CG (structural x from the aircraft
description ``vane = {x_in, ...}``; ``alpha_vane_deg`` is the mean of the two fuselage-side
vanes, so roll-rate and sideslip terms cancel to first order). Its air-relative velocity is
the CG's plus ``omega x r`` minus the difference between the gust at the vane and at the CG:

    alpha_vane = atan2(w_a - q l - dw_g, u_a - du_g)

with ``(u_a, w_a)`` the CG's body-axis air-relative velocity and ``(du_g, dw_g)`` the body-axis
gust the vane meets minus the one the CG meets. Frozen field (Taylor's hypothesis, as the
Dryden model itself assumes): the vane meets now the gust the CG meets ``l / V`` later. The
whole flight is recorded before the sensors are applied, so the look-ahead is exact; the
turbulence is recorded at the integration rate and interpolated linearly there. Without the
gust lead the model is the small-angle ``alpha - q l / V`` of the ideal chain.

Upwash and its calibration. A fuselage-side vane reads a local angle amplified by the
fuselage cross-flow and the wing's upwash, ``alpha_local = a(flap) alpha + b(flap)`` with
a of 1.3-1.8 (potential flow round a cylinder gives 2 at the surface; the vane stands partly
out of it). The air-data computer removes a(flap) and b(flap) with the type's calibration,
so what is left is the residual of that calibration on this airframe: a gain residual and an
offset per flap setting, drawn once per airframe (defaults 2 % and 0.2 deg std: the order of
the +-0.25-0.5 deg accuracy to which transport AoA systems are calibrated in flight test).
The per-flight bias, noise and quantisation of the vane channel (sensors.py) come on top.

Dynamics. A vane is a pendulum in the flow: aerodynamic spring ~ qbar, so its natural
frequency scales with equivalent airspeed, with a damping ratio set by its viscous damper and
the aerodynamic damping (the second-order model of flow-direction vanes, e.g. Haering,
*Airdata Measurement and Calibration*, NASA TM-104316, 1995). No public datasheet of a
production transmitter's response was at hand: the defaults (8 Hz at 150 KEAS, damping 0.3)
are engineering estimates of the order usually quoted for flow-direction vanes (natural
frequency of order 10 Hz at approach speeds, light damping), placeholders for a transducer's
qualification data. The channel's first-order lag (sensors DEFAULTS, the transducer's output
filter) follows the mechanics.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg, signal

KEAS_PER_FPS_SL = 1.0 / 1.6878098571011957
RHO_SL_SLUG_FT3 = 0.0023768907688269184


def frozen_field_lead(fine: np.ndarray, fine_rate_hz: float, t_s: np.ndarray,
                      lead_s: np.ndarray) -> np.ndarray:
    """Columns of ``fine`` (sampled at ``fine_rate_hz`` from t = 0) at ``t_s + lead_s``.

    Linear interpolation on the fine grid; every requested time must lie inside the record.
    """
    f = np.asarray(fine, dtype=float)
    pos = (np.asarray(t_s, float) + np.asarray(lead_s, float)) * fine_rate_hz
    if pos.min() < 0 or pos.max() > len(f) - 1 + 1e-9:
        raise ValueError(f"look-ahead reaches {pos.max() / fine_rate_hz:.3f} s, the record "
                         f"holds {(len(f) - 1) / fine_rate_hz:.3f} s")
    i = np.minimum(np.floor(pos).astype(np.int64), len(f) - 2)
    w = (pos - i)[:, None]
    return f[i] * (1.0 - w) + f[i + 1] * w


def ned_to_body(v_ned: np.ndarray, phi_deg: np.ndarray, theta_deg: np.ndarray,
                psi_deg: np.ndarray) -> np.ndarray:
    """Rotate n x 3 NED vectors into body axes (3-2-1 Euler angles, per sample)."""
    ph, th, ps = (np.radians(a) for a in (phi_deg, theta_deg, psi_deg))
    cph, sph, cth, sth, cps, sps = (np.cos(ph), np.sin(ph), np.cos(th), np.sin(th),
                                    np.cos(ps), np.sin(ps))
    n, e, d = v_ned[:, 0], v_ned[:, 1], v_ned[:, 2]
    x = cth * cps * n + cth * sps * e - sth * d
    y = ((sph * sth * cps - cph * sps) * n + (sph * sth * sps + cph * cps) * e
         + sph * cth * d)
    z = ((cph * sth * cps + sph * sps) * n + (cph * sth * sps - sph * cps) * e
         + cph * cth * d)
    return np.column_stack([x, y, z])


def small_angle_alpha(alpha_deg: np.ndarray, q_rad_s: np.ndarray, tas_fps: np.ndarray,
                      arm_ft: float) -> np.ndarray:
    """The ideal chain's vane: ``alpha - q l / V`` (no gust lead, small angles)."""
    return alpha_deg - np.degrees(q_rad_s * arm_ft / np.maximum(tas_fps, 1.0))


def local_alpha(u_air_fps: np.ndarray, w_air_fps: np.ndarray, q_rad_s: np.ndarray,
                arm_ft: float, gust_diff_body_fps: np.ndarray) -> np.ndarray:
    """Flow angle at the vane station with the gust it meets (module docstring), deg.

    ``gust_diff_body_fps``: body-axis gust at the vane minus at the CG (n x 3, ft/s). The
    gust is the wind's, so it subtracts from the aircraft's air-relative velocity.
    """
    u = u_air_fps - gust_diff_body_fps[:, 0]
    w = w_air_fps - q_rad_s * arm_ft - gust_diff_body_fps[:, 2]
    return np.degrees(np.arctan2(w, u))


def calibration_residual(alpha_deg: np.ndarray, gain: float, offset_deg: float) -> np.ndarray:
    """What the ADC's calibration leaves: ``(1 + gain) alpha + offset``."""
    return (1.0 + gain) * alpha_deg + offset_deg


def natural_frequency_hz(f_ref_hz: float, keas_ref: float, keas: float) -> float:
    """Vane natural frequency at ``keas``: proportional to equivalent airspeed."""
    return f_ref_hz * max(keas, 1.0) / keas_ref


def second_order(x: np.ndarray, natural_hz: float, damping: float,
                 rate_hz: float) -> np.ndarray:
    """Unit-gain second-order lag, exact for a piecewise-constant input, at rest at ``x[0]``."""
    x = np.asarray(x, dtype=float)
    wn = 2.0 * math.pi * natural_hz
    a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * damping * wn]])
    b = np.array([[0.0], [wn * wn]])
    # Zero-order-hold discretisation through the augmented matrix exponential.
    m = np.zeros((3, 3))
    m[:2, :2], m[:2, 2:] = a, b
    em = linalg.expm(m / rate_hz)
    ad, bd = em[:2, :2], em[:2, 2:]
    num, den = signal.ss2tf(ad, bd, np.array([[1.0, 0.0]]), np.zeros((1, 1)))
    num = num[0]
    zi = signal.lfilter_zi(num, den) * x[0]  # at rest: the steady state of the first value
    y, _ = signal.lfilter(num, den, x, zi=zi)
    return y
