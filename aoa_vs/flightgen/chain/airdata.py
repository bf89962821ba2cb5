"""The air-data computer: qbar, CAS, TAS, Mach and altitude from one set of measured pressures.

A real ADC measures the total (pitot) pressure ``p_t``, the static pressure ``p_s`` and the
total air temperature, and derives everything else from them, so one pressure error shows in
every output at once (a static-source error moves altitude, Mach, CAS, TAS and qbar together,
which is what an in-flight calibration of the lift scale sees). Subsonic relations (ISA,
gamma = 1.4)::

    p_t = p_s (1 + 0.2 M^2)^3.5,  q_c = p_t - p_s
    M   = sqrt(5 ((q_c / p_s + 1)^(2/7) - 1))
    CAS = a_0 sqrt(5 ((q_c / p_0 + 1)^(2/7) - 1))
    T_s = TAT / (1 + 0.2 M^2)           (recovery removed by the probe calibration)
    TAS = M sqrt(gamma R T_s),  qbar = 0.7 p_s M^2
    h   = h_true + h_p(p_s measured) - h_p(p_s true)   (ISA pressure-altitude error)

To stay exact where nothing errs, CAS and TAS are formed as ratios to the simulation's own
values (JSBSim's sea-level constants and gas constant then cancel): with error-free pressures
and temperature every output equals its ``_true`` column to rounding.

Measured inputs (sensors.py channels ``static``, ``pitot``, ``tat``): per-flight bias, white
noise and pneumatic/thermal lag; the static port also carries the airframe's residual
position error ``k q_c`` (:mod:`.installation`). Defaults: 0.2 psf bias and 0.15 psf noise on
each pressure (0.1 hPa class transducers of RVSM air-data computers; qc then errs by 0.28 psf
bias and 0.21 psf noise, the independent-channel figures of qbar), 0.05 s pneumatic lag;
TAT 0.5 K bias, 0.1 K noise, 1 s probe time constant; static position-error residual 0.3 % of
qc per airframe (an RVSM altimetry-system-error budget of 80 ft mean at FL290, about 0.7 % of
qc there, is the upper end).
"""

from __future__ import annotations

import numpy as np

#: ISA troposphere: sea-level temperature (R), lapse rate (R/ft), exponent R L / g.
_T0_R = 518.67
_LAPSE_R_FT = 0.00356616
_EXP = 0.190263
_P0_PSF = 2116.22
#: ISA tropopause: height (ft), pressure (psf), R T_11 / g (ft).
_H11_FT = 36089.24
_P11_PSF = 472.68
_SCALE11_FT = 20805.8


def total_pressure(p_s_psf: np.ndarray, mach: np.ndarray) -> np.ndarray:
    """Isentropic pitot pressure (subsonic), psf."""
    return p_s_psf * (1.0 + 0.2 * mach**2) ** 3.5


def mach_from(q_c_psf: np.ndarray, p_s_psf: np.ndarray) -> np.ndarray:
    return np.sqrt(5.0 * ((np.maximum(q_c_psf, 0.0) / p_s_psf + 1.0) ** (2.0 / 7.0) - 1.0))


def _cas_shape(q_c_psf: np.ndarray) -> np.ndarray:
    return np.sqrt((np.maximum(q_c_psf, 0.0) / _P0_PSF + 1.0) ** (2.0 / 7.0) - 1.0)


def pressure_altitude_ft(p_s_psf: np.ndarray) -> np.ndarray:
    """ISA pressure altitude (troposphere and lower stratosphere), ft."""
    p = np.asarray(p_s_psf, dtype=float)
    tropo = _T0_R / _LAPSE_R_FT * (1.0 - (p / _P0_PSF) ** _EXP)
    strato = _H11_FT - np.log(p / _P11_PSF) * _SCALE11_FT
    return np.where(p >= _P11_PSF, tropo, strato)


def total_temperature(t_s: np.ndarray, mach: np.ndarray) -> np.ndarray:
    return t_s * (1.0 + 0.2 * mach**2)


def adc_outputs(p_t_psf: np.ndarray, p_s_psf: np.ndarray, tat: np.ndarray,
                truth: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ADC's outputs from measured pressures and TAT (any absolute unit, same as truth's).

    ``truth`` holds the simulation's ``p_s_psf``, ``t_s`` (same unit as ``tat``), ``mach``,
    ``cas_kt``, ``tas_kt`` and ``altitude_ft``; the outputs are keyed by the log's column names.
    """
    q_c = p_t_psf - p_s_psf
    mach = mach_from(q_c, p_s_psf)
    t_s = tat / (1.0 + 0.2 * mach**2)
    q_c_true = total_pressure(truth["p_s_psf"], truth["mach"]) - truth["p_s_psf"]
    cas = truth["cas_kt"] * _cas_shape(q_c) / np.maximum(_cas_shape(q_c_true), 1e-12)
    a_true = truth["tas_kt"] / np.maximum(truth["mach"], 1e-12)  # speed of sound, kt
    tas = mach * a_true * np.sqrt(t_s / truth["t_s"])
    return {
        "qbar_psf": 0.7 * p_s_psf * mach**2,
        "mach_mach": mach,
        "cas_kt": cas,
        "tas_kt": tas,
        "altitude_ft": truth["altitude_ft"] + pressure_altitude_ft(p_s_psf)
        - pressure_altitude_ft(truth["p_s_psf"]),
    }
