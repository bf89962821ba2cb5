"""Dryden turbulence: JSBSim's Milspec model (``atmosphere/turb-type`` 3) and its intensities.

:func:`enable_turbulence` is called after the trim (trim and ``run_ic`` run the model with
dt = 0 and consume random numbers), with a seed derived per flight (never 0 or 1: JSBSim treats
them alike). :func:`dryden_sigmas` gives the MIL-F-8785C standard deviations JSBSim aims at,
so tests and reports can compare what was flown with what was asked for:

* below 1000 ft: sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4;
* above 2000 ft: sigma_u = sigma_v = sigma_w from the probability-of-exceedance table
  (MIL-F-8785C fig. 7 / MIL-HDBK-1797), severity index 1..7 = POE 1e-1, 2e-2, 1e-2 (light),
  1e-3 (moderate), 1e-4, 1e-5 (severe), 1e-6;
* in between: linear in altitude from the low-altitude model at 1000 ft to the table at
  2000 ft.

The altitude is above sea level (JSBSim uses it so), in ft; speeds in ft/s. Flown with
rj90 (4 flights x 150 s each, no mean wind), JSBSim's measured sigma_u and sigma_v come out
7-10 % below these values and sigma_w 0-8 % above (light 800 ft, moderate 10,000 ft, light
3000 ft, severe 800 ft), see ``tests/flightgen/test_turbulence.py``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .scenario import TurbulenceSpec

MILSPEC = 3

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


def enable_turbulence(fdm: Any, spec: TurbulenceSpec, seed: int) -> None:
    """Seed and switch on Milspec Dryden turbulence on a trimmed ``fdm`` (no-op for 'none')."""
    if seed in (0, 1):
        raise ValueError("JSBSim seeds 0 and 1 give the same sequence; derive another")
    if not spec.enabled:
        fdm["atmosphere/turb-type"] = 0
        return
    fdm["atmosphere/randomseed"] = seed
    fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_AGL-fps"] = spec.windspeed_at_20ft_fps
    fdm["atmosphere/turbulence/milspec/severity"] = spec.severity
    fdm["atmosphere/turb-type"] = MILSPEC


def settings_record(spec: TurbulenceSpec, seed: int) -> dict[str, Any]:
    """What the flight metadata records about its turbulence."""
    return {"model": "milspec-dryden" if spec.enabled else "none", "turb_type": MILSPEC
            if spec.enabled else 0, "level": spec.level,
            "windspeed_at_20ft_fps": spec.windspeed_at_20ft_fps, "severity": spec.severity,
            "seed": seed}
