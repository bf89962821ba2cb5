"""The in-flight calibration on board: :class:`~.calibration.Calibrator` in plain floats.

:mod:`.calibration` (the accuracy stage) defines the calibration: a Bayesian linear regression
of the vane residual on ``theta = (kappa, g, b, beta)`` with a three-hypothesis Gaussian-mixture
prior (ordinary flight, gross weight-entry error, vane offset), learned figures in the model
file's ``calibration`` entry, decisions (weight check, stop rule, freeze on alarm, refusal).
Its :class:`~.calibration.Calibrator` evaluates the posterior per sample with numpy (a batch of
one: 4x4 solves, inverses and determinants through LAPACK), about a millisecond per sample.

:class:`OnboardCalibrator` computes the same numbers with scalar arithmetic and is what the C
export (:mod:`aoa_vs.export.c_calibration`) writes operation for operation:

* the six running sums and the lagged signals as in :class:`~.calibration.Calibrator`;
* per hypothesis ``h``, ``Lambda_h = Sigma_h^-1 + F / sigma^2`` by an unrolled 4x4 Cholesky
  factorisation ``L L'``: ``log|Lambda_h| = 2 log prod L_ii``, ``u = L^-1 eta_h``,
  ``theta_h = L'^-1 u``, ``eta_h' theta_h = u' u`` and ``(Lambda_h^-1)_00 = |L^-1 e_0|^2``;
* the mixture weights, mean, the standard deviation of ``kappa`` and the residual RMS in the
  order of :func:`~.calibration._posterior`; the decisions by the same rules. The refusal
  reason is built by :mod:`.calibration` itself (:func:`~.calibration._frozen`) at the freeze.

So it equals :func:`~.calibration.calibrate_flight` to rounding (3.5e-14 deg on the demo
flights, tests/runtime/test_onboard_calibration.py). Its per-sample state after each
:meth:`OnboardCalibrator.update` is in plain attributes (what ``aoa-vs stream`` prints);
:meth:`OnboardCalibrator.state` gives the :class:`~.calibration.CalibrationState`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..calibration import (
    CALIBRATED,
    CALIBRATING,
    REFUSED,
    AirframeRecord,
    CalibrationSpec,
    CalibrationState,
    frozen_state,
    lag_coefficient,
    prior_of,
    window_samples,
)

#: Status codes of :attr:`OnboardCalibrator.status` (the C export's enum, in this order).
STATUS_CODES = (CALIBRATING, CALIBRATED, REFUSED)
#: What froze the calibration (``frozen_by``), codes 1..3 of the C export (0: not frozen).
FROZEN_BY = ("window", "stop rule", "monitor alarm")


def _spec(calibration: CalibrationSpec | Mapping[str, Any]) -> CalibrationSpec:
    return calibration if isinstance(calibration, CalibrationSpec) else \
        CalibrationSpec.from_dict(calibration)


class OnboardCalibrator:
    """Per-sample in-flight calibration (the numbers of :class:`~.calibration.Calibrator`).

    :meth:`update` takes every sample from the sensor's start (a non-finite estimate, vane,
    pitch rate or airspeed is skipped, time still advances); :meth:`correct` is the chain's
    estimate (calibrated once frozen, raw while calibrating and after a refusal). After each
    update the attributes hold the state: ``status`` (``"calibrating"``, ``"calibrated"``,
    ``"refused"``), ``samples``, ``kappa``, ``slope``, ``offset_deg``, ``vane_offset_deg``,
    ``correction_scale``, ``correction_deg``, ``weight_error``, ``weight_error_std``,
    ``p_entry``, ``p_vane``, ``residual_rms_deg``, ``weight_flag`` (and its time and error),
    ``calibrated_deg`` (this sample's calibrated estimate; NaN up to and including the freeze).
    """

    def __init__(self, calibration: CalibrationSpec | Mapping[str, Any],
                 airframe: AirframeRecord | None = None):
        cal = _spec(calibration)
        self.calibration = cal
        self.airframe = airframe
        d = cal.design
        pr = prior_of(cal, airframe)
        # per hypothesis: the 10 distinct entries of Sigma^-1 (row-major upper triangle),
        # Sigma^-1 mu, log|Sigma| + mu' Sigma^-1 mu (summed as _posterior sums them) and log pi
        self._hyp = tuple(
            (tuple(float(pr.prec[h, i, j]) for i in range(4) for j in range(i, 4)),
             tuple(float(v) for v in pr.prec_mu[h]), float(pr.logdet[h]), float(pr.quad[h]),
             float(pr.log_pi[h]))
            for h in range(3))
        self._gain, self._iv = cal.vane.gain, pr.inv_var
        self._q_coef = cal.vane.q_coef
        self._a = lag_coefficient(cal.vane.lag_s, cal.rate_hz)
        self._n_window = window_samples(cal)
        self._n_min = max(1, round(d.min_window_s * cal.rate_hz))
        self._flag_error, self._entry_max = d.flag_error, d.entry_error_max
        self._flag_p, self._refuse_p = d.flag_probability, d.refuse_probability
        # the z-test (flag_z > 0): the ordinary prior's mean and variance of kappa
        self._flag_z, self._kappa_mean, self._kappa_var = d.flag_z, pr.kappa_mean, pr.kappa_var
        self._stop_std, self._limit = d.stop_weight_std, cal.residual_limit_deg
        self.reset()

    @property
    def window_sums(self) -> tuple[float, ...]:
        """The running sums of the samples used, in ``calibration.N_SUMS`` order
        (``calibration.airframe_update``)."""
        return (self._sn, self._ss, self._sss, self._sr, self._ssr, self._srr, self._sv,
                self._svv)

    def reset(self) -> None:
        """Start again (a new flight on the same airframe record)."""
        self._k = 0
        self._sn = self._ss = self._sss = self._sr = self._ssr = self._srr = 0.0
        self._sv = self._svv = 0.0
        self._ly = self._ls = self._lq = 0.0
        self._started = False  # lagged signals initialised (first valid sample)
        self._post = False  # a posterior exists
        self._kstd = math.nan
        self._kappa_entry = self._kappa_entry_var = math.nan
        self.frozen: CalibrationState | None = None
        self.frozen_index = -1  # sample of the freeze
        self.status = CALIBRATING
        self.time_s = 0.0
        self.samples = 0
        self.kappa = self.slope = self.offset_deg = self.vane_offset_deg = 0.0
        self.correction_scale = self.correction_deg = 0.0
        self.weight_error, self.weight_error_std = 0.0, math.nan
        self.p_entry = self.p_vane = self.residual_rms_deg = self.vane_std_deg = 0.0
        self.weight_flag = False
        self.weight_flag_time_s = self.weight_flag_error = math.nan
        self.calibrated_deg = math.nan

    # ------------------------------------------------------------------ the chain's stage
    def correct(self, raw_deg: float, dalpha_dlnw_deg: float) -> float:
        """The estimate the chain puts out: calibrated once frozen, raw while calibrating and
        after a refusal."""
        if self.status == CALIBRATED:
            return raw_deg - self.correction_scale * dalpha_dlnw_deg - self.correction_deg
        return raw_deg

    def observe(self, raw_deg: float, dalpha_dlnw_deg: float, vane_deg: float, alarm: bool,
                q_dps: float = math.nan, tas_kt: float = math.nan) -> None:
        """:meth:`update` in the argument order of :meth:`.calibration.Calibrator.observe`
        (a vane model without a pitch-rate term does without ``q_dps`` and ``tas_kt``)."""
        if self._q_coef == 0.0 and not (math.isfinite(q_dps) and math.isfinite(tas_kt)):
            q_dps, tas_kt = 0.0, 1.0
        self.update(raw_deg, dalpha_dlnw_deg, vane_deg, q_dps, tas_kt, alarm)

    # ------------------------------------------------------------------ one sample
    def update(self, estimate: float, sensitivity: float, vane: float, q_dps: float,
               tas_kt: float, alarm: bool = False) -> None:
        k = self._k
        self._k = k + 1
        t_s = k / self.calibration.rate_hz
        self.time_s = t_s
        if self.frozen is not None:
            self.calibrated_deg = self.correct(estimate, sensitivity)
            return
        if alarm:  # freeze on what was known before this sample
            self._freeze(t_s, "monitor alarm", k)
            return
        qv = q_dps / tas_kt if tas_kt else math.nan
        isfinite = math.isfinite
        if isfinite(estimate) and isfinite(sensitivity) and isfinite(qv) and isfinite(vane):
            a = self._a
            if self._started:
                b = 1.0 - a
                self._ly = a * self._ly + b * estimate
                self._ls = a * self._ls + b * sensitivity
                self._lq = a * self._lq + b * qv
            else:
                self._ly, self._ls, self._lq = estimate, sensitivity, qv
                self._started = True
            ls = self._ls
            r = vane - self._gain * self._ly - self._q_coef * self._lq
            self._sn += 1.0
            self._ss += ls
            self._sss += ls * ls
            self._sr += r
            self._ssr += ls * r
            self._srr += r * r
            self._sv += vane
            self._svv += vane * vane
            self._posterior()
        stop = False
        if self._post:
            enough = self.samples >= self._n_min
            if self._flag_z > 0:  # z-test of E's estimate against the ordinary spread
                kap = self._kappa_entry
                fires = (abs(kap - self._kappa_mean)
                         / math.sqrt(self._kappa_var + self._kappa_entry_var) >= self._flag_z)
            else:
                kap = self.kappa
                fires = self.p_entry >= self._flag_p
            eps = abs(kap / (1.0 - kap)) if kap < 1.0 else math.inf
            if (not self.weight_flag and enough and self._flag_error <= eps <= self._entry_max
                    and fires and self.p_vane < self._refuse_p
                    and self.residual_rms_deg <= self._limit
                    and self.vane_std_deg >= self.residual_rms_deg):
                ke = self._kappa_entry
                self.weight_flag = True
                self.weight_flag_time_s = t_s
                self.weight_flag_error = ke / (1.0 - ke) if ke < 1.0 else math.inf
            stop = (self._stop_std > 0 and enough and self._kstd <= self._stop_std
                    and k < self._n_window - 1)
        if stop or k >= self._n_window - 1:
            self._freeze(t_s, "stop rule" if stop else "window", k)

    def _posterior(self) -> None:
        """The mixture posterior of the running sums (see the module docstring)."""
        kg, iv = self._gain, self._iv
        n, s, ss, r, sr = self._sn, self._ss, self._sss, self._sr, self._ssr
        m = s / max(n, 1.0)
        css = ss - m * s
        kk = kg * kg
        # F = sum phi phi' (upper triangle; F12 = F13 = 0: the centred regressor is
        # orthogonal to the constant) and g = sum phi r
        f00, f01, f02, f03 = kk * ss, kk * css, kk * s, -kg * s
        f11, f22, f23, f33 = kk * css, kk * n, -kg * n, n
        g0, g1, g2, g3 = -kg * sr, -kg * (sr - m * r), -kg * r, r
        h00, h01, h02, h03, h11, h22, h23, h33 = (f00 * iv, f01 * iv, f02 * iv, f03 * iv,
                                                  f11 * iv, f22 * iv, f23 * iv, f33 * iv)
        k0, k1, k2, k3 = g0 * iv, g1 * iv, g2 * iv, g3 * iv
        sqrt = math.sqrt
        res = []
        for prec, pmu, logdet, quad, log_pi in self._hyp:
            # Lambda = Sigma^-1 + F / sigma^2 (F12 = F13 = 0), eta = Sigma^-1 mu + g / sigma^2
            a00, a01, a02, a03 = prec[0] + h00, prec[1] + h01, prec[2] + h02, prec[3] + h03
            a11, a12, a13 = prec[4] + h11, prec[5] + 0.0, prec[6] + 0.0
            a22, a23, a33 = prec[7] + h22, prec[8] + h23, prec[9] + h33
            e0, e1, e2, e3 = pmu[0] + k0, pmu[1] + k1, pmu[2] + k2, pmu[3] + k3
            # Cholesky Lambda = L L'
            l00 = sqrt(a00)
            l10, l20, l30 = a01 / l00, a02 / l00, a03 / l00
            l11 = sqrt(a11 - l10 * l10)
            l21 = (a12 - l20 * l10) / l11
            l31 = (a13 - l30 * l10) / l11
            l22 = sqrt(a22 - l20 * l20 - l21 * l21)
            l32 = (a23 - l30 * l20 - l31 * l21) / l22
            l33 = sqrt(a33 - l30 * l30 - l31 * l31 - l32 * l32)
            # u = L^-1 eta, theta = L'^-1 u
            u0 = e0 / l00
            u1 = (e1 - l10 * u0) / l11
            u2 = (e2 - l20 * u0 - l21 * u1) / l22
            u3 = (e3 - l30 * u0 - l31 * u1 - l32 * u2) / l33
            t3 = u3 / l33
            t2 = (u2 - l32 * t3) / l22
            t1 = (u1 - l21 * t2 - l31 * t3) / l11
            t0 = (u0 - l10 * t1 - l20 * t2 - l30 * t3) / l00
            # (Lambda^-1)_00 = |L^-1 e_0|^2
            v0 = 1.0 / l00
            v1 = -l10 * v0 / l11
            v2 = -(l20 * v0 + l21 * v1) / l22
            v3 = -(l30 * v0 + l31 * v1 + l32 * v2) / l33
            var_k = v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3
            ld = 2.0 * math.log(l00 * l11 * l22 * l33)
            et = u0 * u0 + u1 * u1 + u2 * u2 + u3 * u3
            res.append((-0.5 * (logdet + ld + quad - et) + log_pi, t0, t1, t2, t3, var_k))
        (za, a0, a1, a2, a3, va), (zb, b0, b1, b2, b3, vb), (zc, c0, c1, c2, c3, vc) = res
        top = max(za, zb, zc)
        w0, w1, w2 = math.exp(za - top), math.exp(zb - top), math.exp(zc - top)
        tot = w0 + w1 + w2
        w0, w1, w2 = w0 / tot, w1 / tot, w2 / tot
        kap = w0 * a0 + w1 * b0 + w2 * c0
        g = w0 * a1 + w1 * b1 + w2 * c1
        b = w0 * a2 + w1 * b2 + w2 * c2
        beta = w0 * a3 + w1 * b3 + w2 * c3
        second = w0 * (va + a0 * a0) + w1 * (vb + b0 * b0) + w2 * (vc + c0 * c0)
        kstd = math.sqrt(max(second - kap * kap, 0.0))
        tg = kap * g0 + g * g1 + b * g2 + beta * g3
        tft = (kap * (f00 * kap + f01 * g + f02 * b + f03 * beta)
               + g * (f01 * kap + f11 * g)
               + b * (f02 * kap + f22 * b + f23 * beta)
               + beta * (f03 * kap + f23 * b + f33 * beta))
        resid = self._srr - 2.0 * tg + tft
        self.residual_rms_deg = math.sqrt(max(resid, 0.0) / max(n, 1.0)) if n > 0 else 0.0
        vm = self._sv / max(n, 1.0)
        self.vane_std_deg = math.sqrt(max(self._svv / max(n, 1.0) - vm * vm, 0.0))
        self._post = True
        self._kstd, self._kappa_entry, self._kappa_entry_var = kstd, b0, vb
        self.samples = int(n)
        self.kappa, self.slope, self.offset_deg, self.vane_offset_deg = kap, g, b, beta
        self.correction_scale, self.correction_deg = kap + g, b - g * m
        self.weight_error = kap / (1.0 - kap) if kap < 1.0 else math.inf
        self.weight_error_std = kstd / max((1.0 - kap) ** 2, 1e-300)
        self.p_entry, self.p_vane = w1, w2

    def _freeze(self, t_s: float, by: str, k: int) -> None:
        st = frozen_state(self._snapshot(t_s), t_s, by, self.calibration)
        self.frozen, self.frozen_index, self.status = st, k, st.status
        self.calibrated_deg = math.nan

    def _snapshot(self, t_s: float) -> CalibrationState:
        return CalibrationState(
            time_s=t_s, samples=self.samples, kappa=self.kappa, slope=self.slope,
            offset_deg=self.offset_deg, vane_offset_deg=self.vane_offset_deg,
            correction_scale=self.correction_scale, correction_deg=self.correction_deg,
            weight_error=self.weight_error, weight_error_std=self.weight_error_std,
            p_entry=self.p_entry, p_vane=self.p_vane, residual_rms_deg=self.residual_rms_deg,
            vane_std_deg=self.vane_std_deg,
            weight_flag=self.weight_flag, weight_flag_time_s=self.weight_flag_time_s,
            weight_flag_error=self.weight_flag_error)

    def state(self) -> CalibrationState:
        """The state after the last sample, as :meth:`.calibration.Calibrator.update` returns
        it."""
        if self.frozen is not None:
            if self._k - 1 == self.frozen_index:
                return self.frozen
            return replace(self.frozen, time_s=self.time_s, calibrated_deg=self.calibrated_deg)
        return self._snapshot(self.time_s)

    @property
    def status_code(self) -> int:
        """0 calibrating, 1 calibrated, 2 refused (:data:`STATUS_CODES`)."""
        return STATUS_CODES.index(self.status)


__all__ = ["FROZEN_BY", "OnboardCalibrator", "STATUS_CODES"]
