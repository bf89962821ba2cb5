"""The pitot-static air-data computer: known answers and consistency."""

from __future__ import annotations

import numpy as np

from aoa_vs.flightgen.chain import airdata


def _truth(h_ps_psf: float, t_s: float, mach: float, cas: float, tas: float, h: float):
    one = np.ones(3)
    return {"p_s_psf": h_ps_psf * one, "t_s": t_s * one, "mach": mach * one,
            "cas_kt": cas * one, "tas_kt": tas * one, "altitude_ft": h * one}


def test_known_answers():
    # Pressure altitude: ISA 10,000 ft 1455.33 psf, tropopause 472.68 psf, FL390 411.05 psf.
    h = airdata.pressure_altitude_ft(np.array([2116.22, 1455.33, 472.68, 411.05]))
    assert np.allclose(h, [0.0, 10000.0, 36089.0, 39000.0], atol=15.0)
    # M 0.8: p_t / p_s = 1.524.
    assert np.isclose(airdata.total_pressure(1.0, 0.8), 1.5243, atol=1e-4)
    assert np.isclose(airdata.mach_from(np.array([0.5243]), np.array([1.0]))[0], 0.8, atol=1e-4)


def test_error_free_pressures_give_the_truth():
    tr = _truth(1455.33, 483.0 / 1.8, 0.45, 250.0, 290.0, 10000.0)
    p_t = airdata.total_pressure(tr["p_s_psf"], tr["mach"])
    tat = airdata.total_temperature(tr["t_s"], tr["mach"])
    out = airdata.adc_outputs(p_t, tr["p_s_psf"], tat, tr)
    assert np.allclose(out["mach_mach"], 0.45, rtol=1e-12)
    assert np.allclose(out["cas_kt"], 250.0, rtol=1e-12)
    assert np.allclose(out["tas_kt"], 290.0, rtol=1e-12)
    assert np.allclose(out["altitude_ft"], 10000.0, rtol=1e-12)
    assert np.allclose(out["qbar_psf"], 0.7 * 1455.33 * 0.45**2, rtol=1e-12)


def test_one_static_error_moves_every_output_consistently():
    tr = _truth(1455.33, 483.0 / 1.8, 0.45, 250.0, 290.0, 10000.0)
    p_t = airdata.total_pressure(tr["p_s_psf"], tr["mach"])
    tat = airdata.total_temperature(tr["t_s"], tr["mach"])
    base = airdata.adc_outputs(p_t, tr["p_s_psf"], tat, tr)
    low = airdata.adc_outputs(p_t, tr["p_s_psf"] - 1.0, tat, tr)  # static reads 1 psf low
    # Altitude reads high by 1 psf / (rho g): rho(10,000 ft) = 0.0017556 slug/ft^3.
    assert np.isclose(low["altitude_ft"][0] - base["altitude_ft"][0], 1 / (0.0017556 * 32.174),
                      rtol=0.01)
    # qc reads high by 1 psf: CAS, Mach, TAS and qbar all read high together.
    for c in ("cas_kt", "mach_mach", "tas_kt", "qbar_psf"):
        assert low[c][0] > base[c][0]
    q_c = p_t[0] - tr["p_s_psf"][0]
    # d CAS / CAS = d qc / qc * dlnCAS/dlnqc; at low Mach the exponent is about 1/2.
    assert 0.4 < (low["cas_kt"][0] / 250.0 - 1) / (1.0 / q_c) < 0.55
