"""The on-board monitor on synthetic residuals with known statistics and known faults:
false-alarm rate and detection delay against the tests' theory, classification per kind."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.faults import FaultSpec, apply_vane_fault
from aoa_vs.monitor.calibration import NoiseModel, calibrate
from aoa_vs.monitor.detector import (
    EXPECTED_CLASS,
    MonitorConfig,
    VaneMonitor,
    classify_window,
    design_thresholds,
)
from aoa_vs.monitor.evaluate import run_series
from aoa_vs.monitor.theory import siegmund_arl, two_sided_arl

from ._synth import RATE, ar1, flight

#: On a Gaussian AR(1) residual the theory holds, so the sensitive design is the right one.
CFG = MonitorConfig(bias_deg=1.0, variance_ratio=2.0)


def _noise(phi=0.0, sigma_e=1.0, sigma_dv=1.0) -> NoiseModel:
    return NoiseModel(rate_hz=RATE, phi=phi, mean_deg=0.0, sigma_e_deg=sigma_e,
                      sigma_r_deg=sigma_e / math.sqrt(1 - phi**2), sigma_dvane_deg=sigma_dv,
                      n_flights=1, n_samples=1)


@pytest.fixture(scope="module")
def calibrated() -> NoiseModel:
    res, van = {}, {}
    for s in range(20):
        t, a, v, vs = flight(s)
        res[str(s)], van[str(s)] = v - vs, v
    return calibrate(res, van, RATE)


def _arl_of(test: str, phi: float, far_per_hour: float, n: int, seed: int) -> tuple[float, float]:
    """Empirical in-control ARL of one test of the monitor (restart after each alarm)."""
    # bias_deg such that the mean test's reference value is k = 0.5
    cfg = MonitorConfig(far_per_hour=far_per_hour, tests=(test,), bias_deg=0.1 / (1 - phi),
                        classify_window_s=0.0, buffer_s=1.0)
    rng = np.random.default_rng(seed)
    nm = _noise(phi=phi, sigma_e=0.1, sigma_dv=0.1)
    r = ar1(n, phi, 0.1 / math.sqrt(1 - phi**2), rng)
    vane = np.cumsum(rng.normal(0, 0.1, n))  # vane changes N(0, sigma_dvane)
    t = np.arange(n) / RATE
    run = run_series(t, vane, vane - r, nm, cfg)
    alarms = [e for e in run.events if e.detector == "cusum"]
    return n / max(len(alarms), 1), design_thresholds(nm, cfg).arl0_samples


@pytest.mark.parametrize("test, phi", [("mean", 0.9), ("variance", 0.6), ("stuck", 0.0)])
def test_false_alarm_rate_matches_design(test, phi):
    # ARL0 of 2000 samples per test: ~150 alarms in 300,000 samples (standard error 8 %)
    arl, target = _arl_of(test, phi, far_per_hour=3600 * RATE / 2000, n=300_000, seed=5)
    assert target == pytest.approx(2000)
    assert abs(arl - target) < 0.25 * target, (arl, target)


def test_thresholds_for_real_false_alarm_targets(calibrated):
    th = design_thresholds(calibrated, MonitorConfig(far_per_hour=1e-3))
    # 1e-3 per hour over three tests: 5.4e8 samples per test
    assert th.arl0_samples == pytest.approx(3 * 3600 * 50 / 1e-3)
    assert two_sided_arl(th.h_mean, th.k_mean) == pytest.approx(th.arl0_samples, rel=1e-6)
    assert 10 < th.h_variance < math.log(th.arl0_samples)


def test_step_delay_matches_siegmund_in_white_noise():
    # white residual (phi = 0): a step of b = 1.5 sigma is a mean shift of 1.5 for the CUSUM
    nm = _noise(phi=0.0, sigma_e=0.2)
    cfg = MonitorConfig(far_per_hour=100.0, bias_deg=0.3, tests=("mean",),
                        classify_window_s=0.0, buffer_s=1.0)
    th = design_thresholds(nm, cfg)
    rng = np.random.default_rng(9)
    delays = []
    for _ in range(400):
        mon = VaneMonitor(nm, cfg)
        for i in range(10_000):
            if mon.update(0.3 + rng.normal(0, 0.2), 0.0).alarm:
                delays.append(i + 1)
                break
    mu = 0.3 / 0.2
    pred = 1.0 / (1.0 / siegmund_arl(th.h_mean, th.k_mean, mu)
                  + 1.0 / siegmund_arl(th.h_mean, th.k_mean, -mu))
    assert abs(np.mean(delays) - pred) < 0.08 * pred, (np.mean(delays), pred)
    assert th.predicted_mean_delay_s(0.3, nm) == pytest.approx(
        siegmund_arl(th.h_mean, th.k_mean, mu) / RATE)


def _mean_only(bias_deg: float, far_per_hour: float = 1e-3) -> MonitorConfig:
    return MonitorConfig(far_per_hour=far_per_hour, bias_deg=bias_deg, tests=("mean",),
                         classify_window_s=0.0, buffer_s=1.0)


def _first_alarm(r: np.ndarray, nm: NoiseModel, cfg: MonitorConfig) -> int | None:
    mon = VaneMonitor(nm, cfg)
    return next((i for i, x in enumerate(r) if mon.update(x, 0.0).alarm), None)


@pytest.mark.parametrize("phi, sigma_e, bias_deg, rate_dps",
                         [(0.75, 0.2, 2.0, 1.0), (0.78, 0.26, 3.0, 1.0), (0.78, 0.26, 2.0, 1.0),
                          (0.5, 0.1, 1.0, -0.5), (0.0, 0.3, 2.0, 2.0)])
def test_noise_free_drift_alarms_at_the_computed_sample(phi, sigma_e, bias_deg, rate_dps):
    """A residual ramp r = v (t - t0): the mean test crosses h at the sample the ramp's
    closed form gives (Thresholds.predicted_drift_delay_s), within one sample."""
    nm, cfg = _noise(phi=phi, sigma_e=sigma_e), _mean_only(bias_deg)
    n0, n = 500, 2000
    ramp = np.r_[np.zeros(n0), rate_dps * np.arange(n - n0) / RATE]
    k = _first_alarm(ramp, nm, cfg)
    pred = design_thresholds(nm, cfg).predicted_drift_delay_s(rate_dps, nm)
    assert k is not None and abs((k - n0) / RATE - pred) <= 1.0 / RATE, ((k - n0) / RATE, pred)


def test_drift_delay_in_ar1_noise_and_the_design_shift_that_speeds_it():
    """With the design's AR(1) noise the CUSUM's reflection at 0 lets noise only advance the
    crossing on average: the median delay is at most the noise-free one, and within 15 %
    of it. The smaller design shift is faster for the 1 deg/s target drift (the landing
    residual's phi and deviation), as the closed form says."""
    phi, sigma_e, n0, n = 0.78, 0.26, 500, 1000
    rng = np.random.default_rng(21)
    nm = _noise(phi=phi, sigma_e=sigma_e)
    ramp = np.r_[np.zeros(n0), np.arange(n - n0) / RATE]
    median = {}
    for b in (3.0, 2.0):
        cfg = _mean_only(b)
        pred = design_thresholds(nm, cfg).predicted_drift_delay_s(1.0, nm)
        d = [(_first_alarm(ramp + ar1(n, phi, sigma_e / math.sqrt(1 - phi**2), rng), nm, cfg)
              - n0) / RATE for _ in range(150)]
        median[b] = float(np.median(d))
        assert 0.85 * pred <= median[b] <= pred, (b, median[b], pred)
    assert median[2.0] < median[3.0] - 0.2
    p = {b: design_thresholds(nm, _mean_only(b)).predicted_drift_delay_s(1.0, nm)
         for b in (3.0, 2.0)}
    assert p[2.0] < 2.0 < p[3.0]


def test_calibrated_phase_takes_the_smaller_shift_from_its_sample_on():
    """``calibrated_after_s``: the mean test's (k, h) switch at that sample; a ramp starting
    after it alarms at the calibrated reference's computed delay, one before it (and the
    same ramp without a calibration phase) at the uncalibrated one's."""
    from dataclasses import replace

    nm = _noise(phi=0.78, sigma_e=0.26)
    plain = _mean_only(3.0)
    # the switch alone (the window's centring: test_centred_window_...)
    cfg = replace(plain, bias_calibrated_deg=2.0, calibrated_after_s=30.0, centre_window=False)
    th = design_thresholds(nm, cfg)
    mon = VaneMonitor(nm, cfg)
    assert mon.calibrated_from == 1500
    assert mon.mean_reference(1499) == (th.k_mean, th.h_mean)
    assert mon.mean_reference(1500) == (th.k_mean_calibrated, th.h_mean_calibrated)
    assert th.k_mean_calibrated == pytest.approx(th.k_mean * 2.0 / 3.0)
    assert th.h_mean_calibrated > th.h_mean  # a smaller reference needs a higher threshold
    fast = th.predicted_drift_delay_s(1.0, nm, calibrated=True)
    slow = th.predicted_drift_delay_s(1.0, nm)
    assert fast < 1.8 < 2.0 < slow
    for n0, c, expect in ((2000, cfg, fast), (200, cfg, slow), (2000, plain, slow)):
        n = n0 + 200
        ramp = np.r_[np.zeros(n0), np.arange(n - n0) / RATE]
        k = _first_alarm(ramp, nm, c)
        assert abs((k - n0) / RATE - expect) <= 1.0 / RATE, (n0, c, (k - n0) / RATE, expect)


def test_centred_window_removes_an_offset_and_follows_its_closed_form_on_a_ramp():
    """``centre_window``: before ``calibrated_after_s`` the mean test sees the residual less
    its running mean. A constant offset (the uncalibrated sensor's per-flight error) leaves
    the statistics at exactly 0 in the window, where the uncentred test alarms on it; on a
    ramp starting in the window the statistic is the CUSUM of the closed-form centred ramp
    r_c[i] = r[i] - (sum_{j<=i} r[j]) / (i + 1), whitened, sample for sample; from the
    calibrated phase on the residual is the monitor's own again."""
    from dataclasses import replace

    from aoa_vs.monitor.theory import cusum_path

    nm = _noise(phi=0.78, sigma_e=0.26)
    cfg = replace(_mean_only(3.0), bias_calibrated_deg=2.0, calibrated_after_s=30.0)
    assert cfg.centre_window
    offset = np.full(1400, 2.0)  # > b / 2: the uncentred window test alarms on it
    mon = VaneMonitor(nm, cfg)
    states = [mon.update(x, 0.0) for x in offset]
    assert all(st.mean_up == 0.0 and st.mean_down == 0.0 and not st.alarm for st in states)
    assert _first_alarm(offset, nm, replace(cfg, centre_window=False)) is not None
    n0, n = 1000, 1800
    r = np.r_[np.zeros(n0), np.arange(n - n0) / RATE] + 0.3
    i = np.arange(n)
    rc = np.where(i < 1500, r - np.cumsum(r) / (i + 1), r)
    e = np.r_[rc[0] * math.sqrt(1 - nm.phi**2), rc[1:] - nm.phi * rc[:-1]]
    x = e / nm.sigma_e_deg
    th = design_thresholds(nm, cfg)
    k = np.where(i < 1500, th.k_mean, th.k_mean_calibrated)
    h = np.where(i < 1500, th.h_mean, th.h_mean_calibrated)
    up = cusum_path(x - k)
    mon = VaneMonitor(nm, cfg)
    got = np.array([mon.update(v, 0.0).mean_up for v in r])
    np.testing.assert_allclose(got, up, rtol=1e-12, atol=1e-12)
    first = int(np.argmax(up > h))
    assert up[first] > h[first] and _first_alarm(r, nm, cfg) == first
    # the window's running mean takes little of a ramp 20 s in: within 0.1 s of the
    # uncentred window test on the same ramp without the offset
    plain = _first_alarm(r - 0.3, nm, replace(cfg, centre_window=False))
    assert 0 <= first - plain <= 0.1 * RATE, (first, plain)


def test_offset_below_half_the_design_shift_never_alarms_above_it_at_the_computed_sample():
    """A constant residual offset D seen through the AR(1) whitening: one innovation D at its
    onset, then (1 - phi) D per sample. Below half the design shift the increment stays
    under the reference and the statistic at 0 (no alarm in an hour); above it the alarm
    comes at the first N with (D / s - k) + (N - 1) ((1 - phi) D / s - k) > h."""
    nm, cfg = _noise(phi=0.7, sigma_e=0.2), _mean_only(2.0)
    th = design_thresholds(nm, cfg)
    n0 = 100
    below = np.r_[np.zeros(n0), np.full(int(3600 * RATE), 0.95)]
    mon = VaneMonitor(nm, cfg)
    assert not any(mon.update(x, 0.0).alarm for x in below)
    assert mon.update(0.95, 0.0).mean_up == 0.0
    d = 1.2
    x = (1 - nm.phi) * d / nm.sigma_e_deg - th.k_mean
    first = d / nm.sigma_e_deg - th.k_mean
    expect = math.floor((th.h_mean - first) / x) + 1  # samples after the onset one
    k = _first_alarm(np.r_[np.zeros(n0), np.full(5000, d)], nm, cfg)
    assert k == n0 + expect


def test_default_design_is_silent_on_fault_free_ar1_residuals():
    """The default monitor on 20 fault-free synthetic flights (100 s, its noise model's
    own Gaussian AR(1) residual, 0.56 h: 6e-4 false alarms expected at 1e-3 per hour): no
    alarm, every statistic below its threshold."""
    nm = _noise(phi=0.78, sigma_e=0.26, sigma_dv=0.1)
    cfg = MonitorConfig()
    th = design_thresholds(nm, cfg)
    rng = np.random.default_rng(33)
    for _ in range(20):
        n = int(100 * RATE)
        vane = np.cumsum(rng.normal(0, 0.1, n))
        r = ar1(n, nm.phi, nm.sigma_e_deg / math.sqrt(1 - nm.phi**2), rng)
        mon = VaneMonitor(nm, cfg)
        for v, y in zip(vane, vane - r, strict=True):
            s = mon.update(v, y)
            assert not s.alarm
            assert max(s.mean_up, s.mean_down) <= th.h_mean and s.variance <= th.h_variance


def test_stuck_delay_is_threshold_over_llr_per_sample(calibrated):
    cfg = CFG
    th = design_thresholds(calibrated, cfg)
    t, a, v, vs = flight(50)
    spec = FaultSpec("stuck", onset_s=40.0)  # frozen at its current value
    run = run_series(t, apply_vane_fault(t, v, spec), vs, calibrated, cfg, fault=spec)
    first = next(e for e in run.events if e.detector == "cusum" and not e.false_alarm)
    # a frozen vane adds -ln(stuck_ratio) per sample; the statistic starts at or above 0
    n_max = math.ceil(th.h_stuck / -math.log(cfg.stuck_ratio)) + 1
    assert 0 <= first.alarm_time_s - 40.0 <= n_max / RATE
    assert first.fault_class == "stuck"


@pytest.mark.parametrize(
    "spec, max_delay_s",
    [
        (FaultSpec("stuck", onset_s=30.0, size=2.0), 0.1),
        (FaultSpec("stuck", onset_s=30.0, value_deg=12.0), 0.1),
        (FaultSpec("bias", onset_s=30.0, size=-1.0), 0.5),
        (FaultSpec("drift", onset_s=30.0, size=1.0), 2.0),
        (FaultSpec("drift", onset_s=30.0, size=-0.3), 5.0),
        (FaultSpec("noise", onset_s=30.0, size=0.6, duration_s=5.0, seed=3), 1.0),
        (FaultSpec("lag", onset_s=30.0, size=0.5), 1.0),
        (FaultSpec("oscillation", onset_s=30.0, size=1.0, frequency_hz=4.0), 1.0),
    ],
    ids=lambda x: x if isinstance(x, float) else f"{x.kind}{x.size:g}",
)
def test_each_fault_kind_detected_and_classified(calibrated, spec, max_delay_s):
    n_ok = 0
    for seed in range(60, 65):
        t, a, v, vs = flight(seed)
        run = run_series(t, apply_vane_fault(t, v, spec), vs, calibrated, CFG,
                         fault=spec)
        cusum = [e for e in run.events if e.detector == "cusum"]
        assert not any(e.false_alarm for e in cusum)
        first = cusum[0]
        assert 0 <= first.alarm_time_s - spec.onset_s <= max_delay_s
        n_ok += first.fault_class == EXPECTED_CLASS[spec.kind]
    assert n_ok >= 4


def test_no_false_alarm_on_fault_free_flights(calibrated):
    for seed in range(100, 115):
        t, a, v, vs = flight(seed)
        run = run_series(t, v, vs, calibrated, CFG)
        assert [e for e in run.events if e.detector == "cusum"] == []


def test_online_object_equals_batch_and_latches(calibrated):
    t, a, v, vs = flight(3)
    spec = FaultSpec("bias", onset_s=20.0, size=2.0)
    vf = apply_vane_fault(t, v, spec)
    mon = VaneMonitor(calibrated, CFG)
    states = [mon.update(x, y) for x, y in zip(vf, vs, strict=True)]
    first = next(s for s in states if s.alarm)
    assert all(s.alarm for s in states[first.index:])  # latched
    assert states[-1].fault_class == "bias"
    run = run_series(t, vf, vs, calibrated, CFG, fault=spec)
    ev = next(e for e in run.events if e.detector == "cusum")
    assert ev.alarm_time_s == t[first.index]
    np.testing.assert_allclose(run.stats["mean_up"].to_numpy()[: first.index + 1],
                               [s.mean_up for s in states[: first.index + 1]])
    mon.reset()
    assert not mon.update(v[0], vs[0]).alarm


def test_classify_window_shapes():
    nm = _noise(phi=0.5, sigma_e=0.1, sigma_dv=0.1)
    rng = np.random.default_rng(0)
    t = np.arange(100.0)
    dv = rng.normal(0, 0.1, 100)
    noise = rng.normal(0, 0.05, 100)
    assert classify_window(1.0 + noise, dv, nm) == "bias"
    assert classify_window(0.02 * t + noise, dv, nm) == "drift"
    assert classify_window(rng.normal(0, 0.5, 100), dv, nm) == "noise"
    assert classify_window(1.0 + noise, np.zeros(100), nm) == "stuck"
    assert classify_window(noise, dv, nm, stuck_alarm=True) == "stuck"


@pytest.mark.parametrize("kw", [{"far_per_hour": 0}, {"bias_deg": -1}, {"variance_ratio": 1.0},
                                {"bias_calibrated_deg": 0.0}, {"calibrated_after_s": -1.0},
                                {"stuck_ratio": 1.5}, {"tests": ("mean", "icing")},
                                {"buffer_s": 1.0, "classify_window_s": 2.0}])
def test_bad_monitor_config(kw):
    with pytest.raises(ConfigError, match="monitor config"):
        MonitorConfig(**kw)


def test_non_finite_sample_is_refused(calibrated):
    mon = VaneMonitor(calibrated, CFG)
    with pytest.raises(ValueError, match="not finite"):
        mon.update(float("nan"), 1.0)


def test_held_vane_stuck_test_steps_over_the_hold():
    """A vane through a 3-sample hold: the one-sample stuck test reads the repeats as a frozen
    vane; stepping over the hold keeps the design's false-alarm rate and still catches a
    vane frozen at its current value."""
    from dataclasses import replace

    rng = np.random.default_rng(11)
    n, hold = 60_000, 3
    vane = np.repeat(np.cumsum(rng.normal(0, 0.1, n // hold + 1)), hold)[:n]
    cfg = MonitorConfig(far_per_hour=3600 * RATE / 20_000, tests=("stuck",),
                        classify_window_s=0.0, buffer_s=1.0)
    t = np.arange(n) / RATE
    one = _noise(sigma_dv=0.1 * math.sqrt(2 / 3))  # the held vane's one-sample RMS change
    stepped = replace(_noise(sigma_dv=0.1), dvane_step=hold)
    alarms = {name: sum(e.detector == "cusum" for e in
                        run_series(t, vane, vane, nm, cfg).events)
              for name, nm in (("one", one), ("stepped", stepped))}
    assert alarms["one"] > 200  # the repeats alone: an alarm every few seconds
    # design ARL0 20,000 samples: ~3 alarms expected in 60,000
    assert alarms["stepped"] <= 10, alarms
    fault = FaultSpec(kind="stuck", onset_s=20.0)
    stuck = apply_vane_fault(t[:2000], vane[:2000], fault)
    run = run_series(t[:2000], stuck, stuck, stepped, MonitorConfig(tests=("stuck",)),
                     fault=fault)
    got = [e for e in run.events if e.detector == "cusum" and not e.false_alarm]
    assert got and got[0].alarm_time_s - 20.0 < 2.0
