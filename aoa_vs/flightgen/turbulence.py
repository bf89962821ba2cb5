"""Dryden turbulence: JSBSim's Milspec/Tustin forms, their intensities, and the gust axes.

:func:`enable_turbulence` is called after the trim (trim and ``run_ic`` run the model with
dt = 0 and consume random numbers, and Tustin turbulence enabled before them yields NaN), with
a seed derived per flight (never 0 or 1: JSBSim treats them alike). :func:`dryden_sigmas`
gives the MIL-F-8785C standard deviations JSBSim aims at, so tests and reports can compare
what was flown with what was asked for:

* below 1000 ft: sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4;
* above 2000 ft: sigma_u = sigma_v = sigma_w from the probability-of-exceedance table
  (MIL-F-8785C fig. 7 / MIL-HDBK-1797), severity index 1..7 = POE 1e-1, 2e-2, 1e-2 (light),
  1e-3 (moderate), 1e-4, 1e-5 (severe), 1e-6;
* in between: linear in altitude from the low-altitude model at 1000 ft to the table at
  2000 ft.

The altitude is above sea level (JSBSim uses it so), in ft; speeds in ft/s.

Forms (``[turbulence] model``): ``milspec`` (``atmosphere/turb-type`` 3) shapes u with the
Dryden first-order filter but v and w with first-order filters too (MIL-STD-1797A's
simplified form), ``tustin`` (4) uses the full Dryden forms (second order for v and w),
discretised with Tustin's method; :func:`dryden_psd` is the MIL-F-8785C reference the test
``tests/flightgen/test_turbulence.py`` holds both against.

Gust axes (``[turbulence] axes``). JSBSim (FGWinds, 1.3.3) generates u, v, w and the gust
rates p, q, r along one direction and rotates them by the azimuth ``psiw`` of the MEAN WIND,
not by the aircraft's heading: flights heading north in an east wind then get the lateral
spectrum on their longitudinal axis and the pitch-gust rate on the roll axis. With
``axes = "flight-path"`` the mean wind is moved into JSBSim's steady gust vector
(``atmosphere/gust-*-fps``, added to the same total wind, so nothing else changes) and a
1e-9 ft/s "direction wind" sets ``psiw = pi - psi`` at every logged sample, which puts the
generator's axes on the aircraft's: body u_g = -xi_u, v_g = -xi_v, w_g = xi_w. Of the two
orientations that align the axes (psi + psiw = 0 or pi), this one gives the pitch-gust rate
the sign of MIL-F-8785C / Etkin (the aerodynamic pitch rate is q + dw_g/dx: JSBSim forms
q - q_turb with q_turb = -dw_g/dx here). JSBSim's yaw-gust rate has the same sign convention
as its pitch rate where MIL-F-8785C has the opposite (q_g +, r_g -), so r_g comes out with
the opposite sign: a lateral-directional effect on the AoA sensor, left as JSBSim has it.
``axes = "wind"`` keeps JSBSim's behaviour (the ideal-chain studies).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .scenario import TurbulenceSpec

TURB_TYPE = {"milspec": 3, "tustin": 4}
#: The speed of the wind whose direction orients the gust axes (ft/s): far below anything.
DIRECTION_WIND_FPS = 1e-9

_POE_ALT_FT = np.array([500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0,
                        55000.0, 65000.0, 75000.0, 80000.0])
_POE_SIGMA_FPS = np.array([
    [3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0],
    [8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0],
    [11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1],
    [15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1],
    [18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2],
])


def _low_altitude(h_ft: float, w20_fps: float) -> tuple[float, float, float]:
    h = max(h_ft, 10.0)
    sw = 0.1 * w20_fps
    su = sw / (0.177 + 0.000823 * h) ** 0.4
    return su, su, sw


def _high_altitude(h_ft: float, severity: int) -> float:
    if severity <= 0:
        return 0.0
    row = _POE_SIGMA_FPS[min(severity, 7) - 1]
    return float(np.interp(h_ft, _POE_ALT_FT, row))


def dryden_sigmas(h_ft: float, windspeed_at_20ft_fps: float,
                  severity: int) -> tuple[float, float, float]:
    """MIL-F-8785C (sigma_u, sigma_v, sigma_w) in ft/s at altitude ``h_ft``."""
    if h_ft <= 1000.0:
        return _low_altitude(h_ft, windspeed_at_20ft_fps)
    if h_ft >= 2000.0:
        s_hi = _high_altitude(h_ft, severity)
        return s_hi, s_hi, s_hi
    s_hi = _high_altitude(2000.0, severity)
    lo = _low_altitude(1000.0, windspeed_at_20ft_fps)
    f = (h_ft - 1000.0) / 1000.0
    return tuple(a + f * (s_hi - a) for a in lo)  # type: ignore[return-value]


def dryden_scales(h_ft: float) -> tuple[float, float, float]:
    """MIL-F-8785C scale lengths (L_u, L_v, L_w) in ft as JSBSim uses them (L_v = L_u)."""
    h = max(h_ft, 10.0)
    if h <= 1000.0:
        lu = h / (0.177 + 0.000823 * h) ** 1.2
        return lu, lu, h
    if h <= 2000.0:
        lu = 1000.0 + (h - 1000.0) / 1000.0 * 750.0
        return lu, lu, lu
    return 1750.0, 1750.0, 1750.0


def dryden_psd(f_hz: np.ndarray, sigma_fps: float, scale_ft: float, v_fps: float,
               component: str) -> np.ndarray:
    """One-sided MIL-F-8785C Dryden PSD of a gust component in (ft/s)^2 / Hz at ``f_hz``.

    Spatial forms (Omega in rad/ft, sigma^2 = integral over Omega from 0 to infinity):
    u: sigma^2 2L/pi / (1 + (L Omega)^2); v, w: sigma^2 L/pi (1 + 3 (L Omega)^2) /
    (1 + (L Omega)^2)^2; flown at V, Omega = 2 pi f / V and S(f) = Phi(Omega) 2 pi / V.
    """
    om = 2.0 * np.pi * np.asarray(f_hz, dtype=float) / v_fps
    x = (scale_ft * om) ** 2
    if component == "u":
        phi = sigma_fps**2 * 2.0 * scale_ft / np.pi / (1.0 + x)
    elif component in ("v", "w"):
        phi = sigma_fps**2 * scale_ft / np.pi * (1.0 + 3.0 * x) / (1.0 + x) ** 2
    else:
        raise ValueError(f"component {component!r} is not u, v or w")
    return phi * 2.0 * np.pi / v_fps


def enable_turbulence(fdm: Any, spec: TurbulenceSpec, seed: int) -> None:
    """Seed and switch on Dryden turbulence on a trimmed ``fdm`` (no-op for 'none').

    With flight-path axes the mean wind moves into the steady gust vector first (module
    docstring); :func:`align_axes` then keeps the axes on the heading during the flight.
    """
    if seed in (0, 1):
        raise ValueError("JSBSim seeds 0 and 1 give the same sequence; derive another")
    if not spec.enabled:
        fdm["atmosphere/turb-type"] = 0
        return
    if spec.axes == "flight-path":
        for axis in ("north", "east", "down"):
            fdm[f"atmosphere/gust-{axis}-fps"] = fdm[f"atmosphere/wind-{axis}-fps"]
            fdm[f"atmosphere/wind-{axis}-fps"] = 0.0
        fdm["atmosphere/wind-north-fps"] = DIRECTION_WIND_FPS
        align_axes(fdm.get_property_manager().get_node("atmosphere/psiw-rad", False)
                   .set_double_value, fdm["attitude/psi-deg"])
    fdm["atmosphere/randomseed"] = seed
    fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = spec.windspeed_at_20ft_fps
    fdm["atmosphere/turbulence/milspec/severity"] = spec.severity
    fdm["atmosphere/turb-type"] = TURB_TYPE[spec.model]


def align_axes(set_psiw: Any, psi_deg: float) -> None:
    """Point the generator's axes along the heading: ``psiw = pi - psi`` (module docstring)."""
    set_psiw((math.pi - math.radians(psi_deg)) % (2.0 * math.pi))


def settings_record(spec: TurbulenceSpec, seed: int) -> dict[str, Any]:
    """What the flight metadata records about its turbulence."""
    on = spec.enabled
    return {"model": f"{spec.model}-dryden" if on else "none",
            "turb_type": TURB_TYPE[spec.model] if on else 0, "axes": spec.axes,
            "level": spec.level, "windspeed_at_20ft_fps": spec.windspeed_at_20ft_fps,
            "severity": spec.severity, "seed": seed}
