"""The on-board vane monitor: sequential tests on the vane - virtual-sensor residual.

Three log-likelihood-ratio CUSUMs run side by side, one sample at a time:

* **mean** (two-sided): on the standardised AR(1) innovation x = e / sigma_e of the residual
  (:mod:`.calibration`). A sustained residual shift b shows in the innovation as (1 - phi) b, so
  the reference value is k = (1 - phi) b_design / (2 sigma_e) and the threshold follows from the
  target in-control ARL by Siegmund's approximation (:func:`.theory.siegmund_threshold`).
  A step additionally shows as one innovation of size b at its onset. With an in-flight
  calibrated sensor the design shift drops to ``bias_calibrated_deg`` once the calibration
  window is over (:class:`MonitorConfig`): a ramp is found sooner
  (:meth:`Thresholds.predicted_drift_delay_s`).
* **variance increase**: on min((x - running mean of x)^2, ``variance_clip``), for a standard
  deviation ``variance_ratio`` times the nominal (noise bursts, oscillation), x scaled by the
  variance test's own innovation deviation (``NoiseModel.sigma_e_variance_deg``); the cap keeps one
  outlier of the heavy-tailed model error from raising an alarm alone, the centring keeps a
  mean shift out of it.
* **stuck**: variance *decrease* of the vane's own change d[t] = vane[t] - vane[t-m]: a frozen
  (or sluggish) vane stops moving, whatever the residual does. ``m`` is the noise model's
  ``dvane_step`` (1, or the hold of a vane read through a slower bus,
  :mod:`.calibration`); the test takes one change every ``m`` samples.

The two variance tests' thresholds come from their in-control ARL computed with the
Brook-Evans Markov chain on the chi-square distributed LLR (:func:`.theory.chi2_llr_threshold`).

The false-alarm budget (``far_per_hour``) is split equally among the tests, since false-alarm
rates of tests run together add (at most). After the first alarm the monitor latches it, keeps
watching for ``classify_window_s`` and then names the fault it saw (:func:`classify_window`).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError
from .calibration import NoiseModel
from .theory import chi2_llr_threshold, siegmund_arl, siegmund_threshold

TESTS = ("mean", "variance", "stuck")
#: What the monitor can tell apart. "stuck": the vane stopped following the air (frozen, or so
#: sluggish that its own variation collapsed, as an added lag does); "bias": a step in the
#: residual; "drift": a ramp; "noise": the residual's variance rose without its mean moving
#: (noise bursts, oscillations).
FAULT_CLASSES = ("stuck", "bias", "drift", "noise")
#: The class each injected fault kind should be given.
EXPECTED_CLASS = {
    "stuck": "stuck",
    "bias": "bias",
    "drift": "drift",
    "noise": "noise",
    "oscillation": "noise",
    "lag": "stuck",
}


@dataclass(frozen=True)
class MonitorConfig:
    """Design choices of the monitor.

    ``far_per_hour`` is the target false-alarm rate (alarms per flight hour, all tests
    together); ``bias_deg`` the sustained residual shift the mean test is tuned for;
    ``variance_ratio`` the residual standard-deviation increase and ``stuck_ratio`` the
    vane-change standard-deviation collapse the other two tests are tuned for;
    ``variance_clip`` caps x^2 in the variance test (a single heavy-tailed innovation cannot
    alarm by itself; the threshold accounts for the cap); the variance test sees x less its
    running mean over ``variance_center_s`` (an EWMA), so a flight's own small bias, or a step
    that the mean test is there to catch, does not read as a variance increase.

    ``calibrated_after_s`` (None: never) is the in-flight calibration's window: from that
    many seconds after the monitor's start on, the residual is the frozen calibrated
    sensor's, tighter than the uncalibrated one (no per-flight weight offset), and the mean
    test's design shift becomes ``bias_calibrated_deg``; the two phases do not overlap in
    time, so each has the test's whole share of the false-alarm budget.
    :func:`aoa_vs.monitor.report.monitor_dataset` sets the window from the model's
    calibration design.

    The shift is 2.5 deg in the window, where the residual is centred on its running mean
    (``centre_window``), and 2 deg after it (chosen on development seeds, docs/monitor.md
    "Drifts in the calibration window" and "Stalls at high Mach"): a ramp is found sooner with
    a smaller shift (:meth:`Thresholds.predicted_drift_delay_s`: 1.65 s instead of 1.82 s for
    1 deg/s on the landing residual, whose drifts just after 2 s were the misses at 2.5 deg).
    2 deg in the window alarmed on take-off model-error excursions of 1.1-1.2 deg there; after
    the window the frozen calibrated sensor's residual is tighter. A design shift below about
    twice the largest nominal error excursion turns model error into false alarms.
    """

    far_per_hour: float = 1e-3
    bias_deg: float = 2.5
    bias_calibrated_deg: float = 2.0
    calibrated_after_s: float | None = None
    variance_ratio: float = 3.0
    variance_clip: float = 9.0
    variance_center_s: float = 2.0
    stuck_ratio: float = 0.2
    classify_window_s: float = 2.0
    buffer_s: float = 30.0
    tests: tuple[str, ...] = TESTS
    inflation_confidence: float = 0.0
    centre_window: bool = True

    def __post_init__(self) -> None:
        checks = [
            ("far_per_hour", self.far_per_hour > 0),
            ("bias_deg", self.bias_deg > 0),
            ("bias_calibrated_deg", self.bias_calibrated_deg > 0),
            ("calibrated_after_s", self.calibrated_after_s is None
             or self.calibrated_after_s >= 0),
            ("variance_ratio", self.variance_ratio > 1),
            ("variance_clip", self.variance_clip > 1),
            ("variance_center_s", self.variance_center_s > 0),
            ("stuck_ratio", 0 < self.stuck_ratio < 1),
            ("classify_window_s", self.classify_window_s >= 0),
            ("buffer_s", self.buffer_s > self.classify_window_s),
            ("inflation_confidence", 0.0 <= self.inflation_confidence < 1.0),
        ]
        for key, ok in checks:
            if not ok:
                raise ConfigError(f"monitor config: {key} = {getattr(self, key)!r} out of range")
        bad = [t for t in self.tests if t not in TESTS]
        if bad or not self.tests:
            raise ConfigError(f"monitor config: tests must be a non-empty subset of {TESTS}")


@dataclass(frozen=True)
class Thresholds:
    """The tests' tuning, derived from a :class:`NoiseModel` and a :class:`MonitorConfig`."""

    arl0_samples: float  # per test
    k_mean: float
    h_mean: float
    k_mean_calibrated: float  # after the calibration window (MonitorConfig.calibrated_after_s)
    h_mean_calibrated: float
    h_variance: float
    h_stuck: float
    predicted_far_per_hour: float

    def predicted_mean_delay_s(self, shift_deg: float, noise: NoiseModel) -> float:
        """Siegmund's ARL (as a delay) of the mean test for a sustained residual shift."""
        mu = (1.0 - noise.phi) * abs(shift_deg) / noise.sigma_e_deg
        return siegmund_arl(self.h_mean, self.k_mean, mu) / noise.rate_hz

    def predicted_drift_delay_s(self, rate_dps: float, noise: NoiseModel,
                                calibrated: bool = False) -> float:
        """Delay of the mean test for a noise-free residual ramp of ``rate_dps`` (deg/s),
        with the reference of the uncalibrated phase or (``calibrated``) of the calibrated one.

        n samples after the onset the ramp's standardised innovation is a n + c, with
        a = (1 - phi) v dt / sigma_e and c = phi v dt / sigma_e (r[t] - phi r[t-1]); the
        CUSUM gains from n1 = (k - c) / a on, by a (n - n1) per sample, so it crosses h after
        n1 + sqrt(2 h / a) samples (continuous limit; within a sample of the discrete one).
        The reference trades the two terms: a smaller design shift starts sooner (n1) and
        needs a larger threshold (h grows as k falls, Siegmund's ARL0).
        """
        dt = 1.0 / noise.rate_hz
        v = abs(rate_dps) * dt / noise.sigma_e_deg
        a, c = (1.0 - noise.phi) * v, noise.phi * v
        if a <= 0:
            return math.inf
        k, h = ((self.k_mean_calibrated, self.h_mean_calibrated) if calibrated
                else (self.k_mean, self.h_mean))
        n1 = max((k - c) / a, 0.0)
        return (n1 + math.sqrt(2.0 * h / a)) * dt


def design_thresholds(noise: NoiseModel, config: MonitorConfig) -> Thresholds:
    """Thresholds meeting ``config.far_per_hour`` for the residual described by ``noise``."""
    arl0_total = 3600.0 * noise.rate_hz / config.far_per_hour
    arl0 = arl0_total * len(config.tests)
    k = (1.0 - noise.phi) * config.bias_deg / (2.0 * noise.sigma_e_deg)
    h_mean = siegmund_threshold(arl0, k, two_sided=True)
    k_cal = (1.0 - noise.phi) * config.bias_calibrated_deg / (2.0 * noise.sigma_e_deg)
    v0, v1 = variance_llr(config.variance_ratio)
    s0, s1 = variance_llr(config.stuck_ratio)
    step = max(1, int(noise.dvane_step))  # the stuck test sees one sample in `step`
    return Thresholds(
        arl0_samples=arl0,
        k_mean=k,
        h_mean=h_mean,
        k_mean_calibrated=k_cal,
        h_mean_calibrated=siegmund_threshold(arl0, k_cal, two_sided=True),
        h_variance=(chi2_llr_threshold(arl0, v0, v1, config.variance_clip)
                    if "variance" in config.tests else math.inf),
        h_stuck=chi2_llr_threshold(arl0 / step, s0, s1) if "stuck" in config.tests
        else math.inf,
        predicted_far_per_hour=config.far_per_hour,
    )


def variance_llr(ratio: float) -> tuple[float, float]:
    """(c0, c1) of the LLR c0 + c1 x^2 of N(0, ratio^2) against N(0, 1) for one sample x."""
    return -math.log(ratio), 0.5 * (1.0 - 1.0 / (ratio * ratio))


class MonitorState(NamedTuple):
    """What :meth:`VaneMonitor.update` reports after each sample.

    A named tuple, not a frozen dataclass: one is built per sample on board, and a tuple
    costs a fifth of the frozen dataclass's field-by-field initialisation.
    """

    index: int
    alarm: bool
    test: str | None  # the test that raised the alarm
    alarm_index: int | None
    onset_index: int | None  # the CUSUM's estimate of when the change began
    fault_class: str | None  # set classify_window_s after the alarm
    mean_up: float
    mean_down: float
    variance: float
    stuck: float


class VaneMonitor:
    """Sample-by-sample AoA vane monitor (one vane against the virtual sensor).

    Parameters
    ----------
    noise : NoiseModel
        Nominal residual statistics from fault-free flights (:func:`.calibration.calibrate`).
    config : MonitorConfig, optional
        Design choices; the thresholds follow from both (:func:`design_thresholds`).

    Examples
    --------
    >>> mon = VaneMonitor(noise)                       # doctest: +SKIP
    >>> for vane, vs in stream:                        # doctest: +SKIP
    ...     state = mon.update(vane, vs)
    ...     if state.alarm: ...
    """

    def __init__(self, noise: NoiseModel, config: MonitorConfig | None = None) -> None:
        self.noise = noise
        self.config = config or MonitorConfig()
        self.thresholds_ = design_thresholds(noise, self.config)
        self._n_buf = max(int(round(self.config.buffer_s * noise.rate_hz)), 2)
        self._n_cls = int(round(self.config.classify_window_s * noise.rate_hz))
        self._on = {t: t in self.config.tests for t in TESTS}
        self._var_c0, self._var_c1 = variance_llr(self.config.variance_ratio)
        self._clip = self.config.variance_clip
        self._xm_a = 1.0 - math.exp(-1.0 / (self.config.variance_center_s * noise.rate_hz))
        c0, c1 = variance_llr(self.config.stuck_ratio)
        self._stuck_c0, self._stuck_c1 = c0, c1 / noise.sigma_dvane_deg**2
        self._m = max(1, int(noise.dvane_step))
        self._sigma_v = noise.sigma_e_variance_deg
        after = self.config.calibrated_after_s
        #: first sample of the calibrated phase (counted from the start or the last reset)
        self.calibrated_from = None if after is None else int(round(after * noise.rate_hz))
        self._centre = self.config.centre_window and self.calibrated_from is not None
        self.reset()

    def mean_reference(self, i: int) -> tuple[float, float]:
        """(k, h) of the mean test at sample ``i`` (since the start or the last reset)."""
        th = self.thresholds_
        if self.calibrated_from is not None and i >= self.calibrated_from:
            return th.k_mean_calibrated, th.h_mean_calibrated
        return th.k_mean, th.h_mean

    def reset(self) -> None:
        """Clear the statistics and the latched alarm (e.g. after maintenance)."""
        self._i = -1
        self._r_prev: float | None = None
        self._r_sum = 0.0  # residual sum in the window (centre_window)
        self._v_hist: deque[float] = deque(maxlen=self._m)  # the last m vane samples
        self._s = {"mean_up": 0.0, "mean_down": 0.0, "variance": 0.0, "stuck": 0.0}
        self._zero = dict.fromkeys(self._s, 0)
        self._buf_r: deque[float] = deque(maxlen=self._n_buf)
        self._buf_dv: deque[float] = deque(maxlen=self._n_buf)
        self._alarm_index: int | None = None
        self._test: str | None = None
        self._onset: int | None = None
        self._class: str | None = None
        self._stuck_seen = False
        self._xm = 0.0

    def update(self, vane_deg: float, vs_deg: float) -> MonitorState:
        """Take one sample of the vane and the virtual sensor (deg); return the alarm state."""
        self._i += 1
        i = self._i
        nm = self.noise
        r = float(vane_deg) - float(vs_deg) - nm.mean_deg
        if not (math.isfinite(r) and math.isfinite(vane_deg)):
            raise ValueError(f"sample {i}: vane or virtual sensor is not finite")
        rc = r
        if self._centre and i < self.calibrated_from:
            # the uncalibrated window: the residual about its own running mean (the
            # per-flight offset the calibration removes at the window's end)
            self._r_sum += r
            rc = r - self._r_sum / (i + 1)
        if self._r_prev is None:
            e = rc * math.sqrt(max(1.0 - nm.phi * nm.phi, 0.0))
        else:
            e = rc - nm.phi * self._r_prev
        # the vane's change over m samples (None until m samples are known)
        dv = float(vane_deg) - self._v_hist[0] if len(self._v_hist) == self._m else None
        self._v_hist.append(float(vane_deg))
        self._r_prev = rc
        x = e / nm.sigma_e_deg
        th = self.thresholds_
        s = self._s
        hit: list[str] = []
        if self._on["mean"]:
            k, h = self.mean_reference(i)
            self._step("mean_up", x - k, i)
            self._step("mean_down", -x - k, i)
            if s["mean_up"] > h:
                hit.append("mean_up")
            if s["mean_down"] > h:
                hit.append("mean_down")
        if self._on["variance"]:
            # the variance test's own scale (its extreme-value inflation, NoiseModel)
            xc = e / self._sigma_v - self._xm
            self._xm += self._xm_a * xc
            self._step("variance", self._var_c0 + self._var_c1 * min(xc * xc, self._clip), i)
            if s["variance"] > th.h_variance:
                hit.append("variance")
        if self._on["stuck"] and dv is not None and i % self._m == 0:
            self._step("stuck", self._stuck_c0 + self._stuck_c1 * dv * dv, i)
            if s["stuck"] > th.h_stuck:
                hit.append("stuck")
                self._stuck_seen = True
        self._buf_r.append(r)
        self._buf_dv.append(0.0 if dv is None else dv)
        if hit and self._alarm_index is None:
            first = hit[0]
            self._alarm_index = i
            self._test = "mean" if first.startswith("mean") else first
            self._onset = self._zero[first]
        if (
            self._alarm_index is not None
            and self._class is None
            and i >= self._alarm_index + self._n_cls
        ):
            self._class = self._classify(i)
        return MonitorState(
            index=i,
            alarm=self._alarm_index is not None,
            test=self._test,
            alarm_index=self._alarm_index,
            onset_index=self._onset,
            fault_class=self._class,
            mean_up=s["mean_up"],
            mean_down=s["mean_down"],
            variance=s["variance"],
            stuck=s["stuck"],
        )

    def finish(self) -> str | None:
        """Classify an alarm whose classification window the data ended inside; the class."""
        if self._alarm_index is not None and self._class is None:
            self._class = self._classify(self._i)
        return self._class

    @property
    def fault_class(self) -> str | None:
        return self._class

    def _step(self, name: str, z: float, i: int) -> None:
        v = self._s[name] + z
        if v <= 0.0:
            v = 0.0
            self._zero[name] = i + 1
        self._s[name] = v

    def _classify(self, i: int) -> str:
        assert self._onset is not None
        n = min(i - self._onset + 1, len(self._buf_r))
        r = np.fromiter(self._buf_r, float)[-n:]
        dv = np.fromiter(self._buf_dv, float)[-n:]
        return classify_window(
            r, dv, self.noise, stuck_alarm=self._stuck_seen, stuck_ratio=self.config.stuck_ratio
        )


def classify_window(
    r: np.ndarray,
    dvane: np.ndarray,
    noise: NoiseModel,
    *,
    stuck_alarm: bool = False,
    stuck_ratio: float = 0.2,
) -> str:
    """Name the fault seen in the residual ``r`` and vane changes ``dvane`` since its onset.

    * stuck: the stuck test alarmed, or the vane's changes fell below sqrt(stuck_ratio) times
      their nominal level (half-way, on a log scale, to the stuck test's design level);
    * otherwise a step (bias) and a ramp (drift) are fitted to ``r``; if together they explain
      less than half of its energy the change is in the variance (noise);
    * a ramp that halves the step's residual energy is a drift, else a bias.
    """
    r = np.asarray(r, dtype=float)
    dv = np.asarray(dvane, dtype=float)
    if stuck_alarm or (dv.size >= 5 and math.sqrt(np.mean(dv * dv)) < (
        math.sqrt(stuck_ratio) * noise.sigma_dvane_deg
    )):
        return "stuck"
    if r.size < 3:
        return "bias"
    rss0 = float(r @ r)
    rss_step = float(np.sum((r - r.mean()) ** 2))
    t = np.arange(r.size, dtype=float)
    a = np.vstack([np.ones_like(t), t]).T
    coef, *_ = np.linalg.lstsq(a, r, rcond=None)
    rss_ramp = float(np.sum((r - a @ coef) ** 2))
    if rss0 <= 0 or rss_ramp > 0.5 * rss0:
        return "noise"
    return "drift" if rss_ramp < 0.5 * rss_step else "bias"
