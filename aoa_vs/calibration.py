"""In-flight calibration of the virtual sensor against the vane, and the gross-weight check.

The virtual sensor cannot know its flight's FMS weight error (1 %, or a gross entry error),
its per-flight air-data errors or its own per-flight offset. While the vane is healthy it can
learn them: over a calibration window after the sensor starts (default 30 s) it estimates
them, then freezes them. docs/calibration.md gives the design and what it was chosen on.

Sensor error model. With ``s = d y / d ln W`` the sensitivity of the estimate ``y`` to a
relative scale of the weight column (the runtime gives it per sample), an entered weight
``W (1 + eps)`` moves the estimate by ``kappa s`` with ``kappa = eps / (1 + eps)`` (exact for
a model affine in the weight). Around the flight's operating point the estimate's error is::

    y - alpha = kappa s + g (s - m) + b + noise,

``g`` the flight's slope error (lift-curve non-linearity, air-data scale errors: what is not a
weight error but also grows with ``s``), ``b`` its offset at the window's mean sensitivity
``m``. The vane is the reference AoA through a first-order lag ``L`` (time constant
``lag_s``) with a gain ``k`` and a pitch-rate term, plus its own per-flight offset ``beta``:
``v = L[k alpha + c_q q / V] + beta + noise``. So the residual of the vane against the lagged
uncalibrated sensor is linear in ``theta = (kappa, g, b, beta)``::

    r_t = v_t - k L[y]_t - c_q L[q / V]_t = phi_t' theta + n_t,
    phi_t = (-k L[s]_t, -k (L[s]_t - m), -k, 1),       m = mean of L[s] so far.

The data fix the slope ``kappa + g`` (from how the residual follows the sensitivity within the
window) and the level ``k (kappa m + b) - beta``; only the priors share them out: the weight
error is a scale through zero (it moves level and slope together), the slope error leaves the
level at ``m`` alone, the vane's offset moves the level only.

Estimator. Bayesian linear regression in information form on six running sums (``n``,
``sum Ls``, ``sum Ls^2``, ``sum r``, ``sum Ls r``, ``sum r^2``: recursive, and the centred
regressor is orthogonal to the constant), with a Gaussian-mixture prior of three hypotheses,
each ``N(mu, Sigma_j)`` (``mu``, ``Sigma_O`` and the noise variance ``sigma^2`` learned on the
model's training flights, :func:`learn_calibration`):

* O, ordinary flight: ``Sigma_O``;
* E, gross weight-entry error: ``Sigma_O`` with the variance of ``kappa`` replaced by
  ``entry_error_std^2`` (prior probability ``entry_error_prior``);
* V, vane offset (a miscalibrated or faulty vane): ``Sigma_O`` with the variance of ``beta``
  replaced by ``vane_offset_std_deg^2`` (prior probability ``vane_offset_prior``).

Per hypothesis ``Lambda_j = Sigma_j^-1 + F / sigma^2``, ``eta_j = Sigma_j^-1 mu + g / sigma^2``
(``F = sum phi phi'``, ``g = sum phi r``), ``theta_j = Lambda_j^-1 eta_j`` and the evidence
``log Z_j = -1/2 (log|Sigma_j| + log|Lambda_j| + mu' Sigma_j^-1 mu - eta_j' theta_j)`` up to
terms common to all three; ``w_j ~ pi_j Z_j``. The estimate is the mixture mean. ``sigma^2``
is the long-run variance per sample of the residual (its samples are correlated), so that
``F / sigma^2`` is the information the window holds.

Decisions:

* weight check: from ``min_window_s`` on, the flight is flagged at the first sample where the
  estimated weight error ``eps = kappa / (1 - kappa)`` (mixture mean) is at least
  ``flag_error`` and ``w_E >= flag_probability``, while the residual test passes and V is not
  preferred; the flag carries E's estimate of ``eps``;
* freeze: at the end of the window, earlier when the stop rule (posterior standard deviation of
  ``kappa`` <= ``stop_weight_std``) holds after ``min_window_s``, or at once on a monitor alarm
  (the alarm sample is not used). The calibrated estimate is then
  ``y - (kappa + g) s - (b - g m)``;
* refusal at the freeze, with the reason: fewer than ``min_window_s`` of data; the RMS of
  ``r - phi' theta`` above ``residual_limit_deg`` (vane and sensor disagree in shape); a
  weight error beyond ``entry_error_max`` (they disagree in scale: a stuck vane or one with a
  wrong gain, which only an absurd weight could explain); ``w_V >= refuse_probability`` (an
  offset beyond what the model's error allows). A refused calibration leaves the uncalibrated
  sensor. The weight check never flags beyond ``entry_error_max`` either.

:class:`Calibrator` (one sample at a time, plain floats in, a :class:`CalibrationState` out)
and :func:`calibrate_flight` (a whole flight, vectorised) share the numerics and the decision
code, so they give the same numbers.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from .errors import ConfigError, ModelError
from .tomlfile import Table, read_toml

CALIBRATION_SCHEMA = "aoa-vs/calibration"
CALIBRATION_SCHEMA_VERSION = 1
PARAMETERS = ("kappa", "slope", "offset_deg", "vane_offset_deg")

#: Status of a calibration: collecting data, frozen and applied, frozen and refused.
CALIBRATING, CALIBRATED, REFUSED = "calibrating", "calibrated", "refused"


# ----------------------------------------------------------------------------- design


@dataclass(frozen=True)
class CalibrationDesign:
    """The ``[calibration]`` table of a fit configuration: what is chosen, not learned.

    Times in s; ``entry_error_std``, ``flag_error`` and ``stop_weight_std`` are fractions of
    the weight.
    Columns: ``weight_column`` (whose relative scale is estimated), ``true_weight_column``
    (the weighed mass of the training flights), ``vane_column``, ``pitch_rate_column`` and
    ``airspeed_column`` (the vane model's ``q / V``); the reference AoA is the model's target.
    ``folds >= 2`` learns on out-of-fold estimates (the model refitted without each fold).
    ``flag_z > 0`` flags on the z-test of the weight error (module docstring) instead of
    ``P(E) >= flag_probability``. ``airframe_offset_std_deg`` / ``airframe_slope_std`` (0:
    off) are the prior spreads of an airframe's vane offset and slope error against the
    training airframe's, learned over its flights (:class:`AirframeRecord`).
    """

    window_s: float = 30.0
    min_window_s: float = 10.0
    stop_weight_std: float = 0.0
    entry_error_std: float = 0.10
    entry_error_prior: float = 0.03
    entry_error_max: float = 0.35
    vane_offset_std_deg: float = 2.0
    vane_offset_prior: float = 0.001
    flag_error: float = 0.04
    flag_probability: float = 0.5
    refuse_probability: float = 0.5
    residual_margin: float = 1.5
    noise_block_s: float = 1.0
    vane_lag_max_s: float = 0.2
    folds: int = 0
    flag_z: float = 0.0
    airframe_offset_std_deg: float = 0.0
    airframe_slope_std: float = 0.0
    weight_column: str = "gross_weight_fms_lbs"
    true_weight_column: str = "gross_weight_lbs"
    vane_column: str = "alpha_vane_deg"
    pitch_rate_column: str = "q_dps"
    airspeed_column: str = "tas_kt"

    def __post_init__(self) -> None:
        checks = (
            ("window_s", self.window_s > 0, "> 0"),
            ("min_window_s", 0 < self.min_window_s <= self.window_s, "in (0, window_s]"),
            ("stop_weight_std", self.stop_weight_std >= 0, ">= 0 (0: no stop rule)"),
            ("entry_error_std", 0 < self.entry_error_std < 1, "in (0, 1)"),
            ("entry_error_prior", 0 <= self.entry_error_prior < 1, "in [0, 1)"),
            ("entry_error_max", 0 < self.entry_error_max, "> 0"),
            ("vane_offset_std_deg", self.vane_offset_std_deg > 0, "> 0"),
            ("vane_offset_prior", 0 <= self.vane_offset_prior < 1 - self.entry_error_prior,
             "in [0, 1 - entry_error_prior)"),
            ("flag_error", 0 < self.flag_error < 1, "in (0, 1)"),
            ("flag_probability", 0 < self.flag_probability <= 1, "in (0, 1]"),
            ("refuse_probability", 0 < self.refuse_probability <= 1, "in (0, 1]"),
            ("residual_margin", self.residual_margin >= 1, ">= 1"),
            ("noise_block_s", self.noise_block_s > 0, "> 0"),
            ("vane_lag_max_s", 0 <= self.vane_lag_max_s <= 2, "in [0, 2]"),
            ("folds", self.folds == 0 or self.folds >= 2, "0 (in sample) or >= 2"),
            ("flag_z", self.flag_z >= 0, ">= 0 (0: the P(E) rule)"),
            ("airframe_offset_std_deg", self.airframe_offset_std_deg >= 0, ">= 0 (0: off)"),
            ("airframe_slope_std", self.airframe_slope_std >= 0, ">= 0 (0: off)"),
        )
        for key, ok, rule in checks:
            if not ok:
                raise ConfigError(f"key 'calibration.{key}': {getattr(self, key)!r} is out of "
                                  f"range (must be {rule})")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "fit configuration"
                  ) -> CalibrationDesign:
        """Validate a ``[calibration]`` table; :class:`ConfigError` names ``source``, the key."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"{source}: key 'calibration': expected a table, got {d!r}")
        t = Table(d, source, "calibration.")
        getters = {"float": t.number, "int": t.integer, "str": t.string}
        kw = {f.name: getters[str(f.type)](f.name) for f in fields(cls) if t.has(f.name)}
        t.done(known=[f.name for f in fields(cls)])
        try:
            return cls(**kw)
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def read_design(path: str | Any) -> dict[str, Any]:
    """The validated ``[calibration]`` table of a TOML file (e.g. ``examples/calibration.toml``),
    to put into a fit configuration: ``FitConfig.replace(calibration=read_design(path))``."""
    t = read_toml(path, "calibration design file")
    table = t.table("calibration", required=True)
    t.done(known=["calibration"])
    return parse_design(table.data, str(path))


def parse_design(table: Mapping[str, Any], source: str = "fit configuration"
                 ) -> dict[str, Any]:
    """The validated ``[calibration]`` table as a plain dict (what a fit configuration keeps)."""
    return CalibrationDesign.from_dict(table, source).to_dict()


# ----------------------------------------------------------------------------- learned figures


@dataclass(frozen=True)
class VaneModel:
    """``v = L[k alpha + c_q q / V] + beta``: lag (s), gain ``k``, pitch-rate coefficient
    ``c_q`` (deg per (deg/s / kt)); learned on training flights against the reference AoA."""

    lag_s: float = 0.0
    gain: float = 1.0
    q_coef: float = 0.0


@dataclass(frozen=True)
class CalibrationSpec:
    """The model file's ``calibration`` entry: the design and what was learned at fit time.

    ``mean`` and ``cov`` are the prior of ``theta = (kappa, g, b, beta)`` on ordinary flights;
    ``noise_var_deg2`` the residual's long-run variance per sample; ``residual_limit_deg`` the
    refusal limit on the window's residual RMS; ``rate_hz`` the sample rate; ``training`` a
    record of what the figures were learned on.
    """

    design: CalibrationDesign
    vane: VaneModel
    mean: tuple[float, ...]
    cov: tuple[tuple[float, ...], ...]
    noise_var_deg2: float
    residual_limit_deg: float
    rate_hz: float
    training: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"schema": CALIBRATION_SCHEMA, "schema_version": CALIBRATION_SCHEMA_VERSION,
                "design": self.design.to_dict(), "vane": asdict(self.vane),
                "parameters": list(PARAMETERS), "mean": list(self.mean),
                "cov": [list(r) for r in self.cov], "noise_var_deg2": self.noise_var_deg2,
                "residual_limit_deg": self.residual_limit_deg, "rate_hz": self.rate_hz,
                "training": dict(self.training)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "model") -> CalibrationSpec:
        if not isinstance(d, Mapping) or d.get("schema") != CALIBRATION_SCHEMA:
            raise ModelError(f"{source}: 'calibration' is not an aoa-vs calibration entry")
        if d.get("schema_version") != CALIBRATION_SCHEMA_VERSION:
            raise ModelError(f"{source}: calibration schema version "
                             f"{d.get('schema_version')!r}, this aoa-vs reads "
                             f"{CALIBRATION_SCHEMA_VERSION}")
        try:
            out = cls(design=CalibrationDesign(**d["design"]), vane=VaneModel(**d["vane"]),
                      mean=tuple(float(x) for x in d["mean"]),
                      cov=tuple(tuple(float(x) for x in row) for row in d["cov"]),
                      noise_var_deg2=float(d["noise_var_deg2"]),
                      residual_limit_deg=float(d["residual_limit_deg"]),
                      rate_hz=float(d["rate_hz"]), training=dict(d.get("training", {})))
        except (KeyError, TypeError, ValueError, ConfigError) as exc:
            raise ModelError(f"{source}: malformed calibration entry ({exc})") from None
        n = len(PARAMETERS)
        if len(out.mean) != n or np.shape(out.cov) != (n, n):
            raise ModelError(f"{source}: calibration prior must be {n}-dimensional")
        return out


def calibration_of(model: Any) -> CalibrationSpec:
    """The :class:`CalibrationSpec` a fitted model carries (``ModelError`` if it has none)."""
    entry = getattr(model, "calibration_", None)
    if not entry:
        raise ModelError("the model has no calibration entry (fit it with a [calibration] "
                         "table in the fit configuration)")
    return CalibrationSpec.from_dict(entry)


def _as_calibration(calibration: CalibrationSpec | Mapping[str, Any]) -> CalibrationSpec:
    return calibration if isinstance(calibration, CalibrationSpec) else \
        CalibrationSpec.from_dict(calibration)


# ----------------------------------------------------------------------------- numerics


def lag_coefficient(tau_s: float, rate_hz: float) -> float:
    """The per-sample pole of a first-order lag of ``tau_s`` at ``rate_hz`` (0: no lag)."""
    return math.exp(-1.0 / (rate_hz * tau_s)) if tau_s > 0 else 0.0


def lagged(x: np.ndarray, tau_s: float, rate_hz: float) -> np.ndarray:
    """First-order lag ``y_k = a y_(k-1) + (1 - a) x_k``, at rest at ``x[0]`` (the vane's).

    ``x`` (n,) or (n, k): each column its own signal, lagged along the samples."""
    x = np.asarray(x, dtype=float)
    a = lag_coefficient(tau_s, rate_hz)
    if a == 0.0 or len(x) == 0:
        return x.copy()
    return _first_order(x, a)


#: Samples per block of :func:`_first_order`.
_BLOCK = 64


def _first_order(x: np.ndarray, a: float) -> np.ndarray:
    """``y_k = a y_(k-1) + (1 - a) x_k`` from ``y_(-1) = x_0``, for ``0 < a < 1``, along axis 0.

    In blocks of :data:`_BLOCK` samples: each block's response from rest is a product with
    the lower-triangular Toeplitz matrix ``(1 - a) a^(j-i)``, and the block ends carry the
    state on by the same recursion one level up (pole ``a^L``). A few matrix products
    instead of a Python loop over samples, equal to the sequential recursion to rounding
    (numpy has no recursive filter, and SciPy's ``lfilter`` costs a 1 s import to a fit).
    """
    n = len(x)
    cols = x.reshape(n, -1).T  # (k, n): one signal per row
    return _first_order_rows(_block_rows(cols), n, a)[:, :n].T.reshape(x.shape)


def _block_size(n: int) -> int:
    return max(1, min(n, _BLOCK))


def _block_rows(rows: np.ndarray) -> np.ndarray:
    """``rows`` (k, n), one signal per row, zero-padded to whole blocks of
    :func:`_first_order_rows`: done once, the signals serve any number of poles."""
    k, n = rows.shape
    size = _block_size(n)
    out = np.zeros((k, -(-n // size) * size))
    out[:, :n] = rows
    return out


def _first_order_rows(xb: np.ndarray, n: int, a: float) -> np.ndarray:
    """:func:`_first_order` of the signals in the rows of ``xb`` (``n`` samples each,
    padded by :func:`_block_rows`), as rows of the same padded shape."""
    k = xb.shape[0]
    size = _block_size(n)
    nb = xb.shape[1] // size
    z = xb.reshape(k * nb, size) @ _toeplitz(a, size, 1.0 - a).T  # each block from rest
    z = z.reshape(k, nb, size)
    # state at each block's end: c_m = a^L c_(m-1) + z[m, -1], c_(-1) = x_0
    carry = _toeplitz(a, size + 1, 1.0)[1:, 0]  # a^1 .. a^L
    ends = _toeplitz(carry[-1], nb + 1, 1.0)
    c = z[:, :, -1] @ ends[1:, 1:].T + xb[:, :1] * ends[1:, 0]
    prev = np.concatenate([xb[:, :1], c[:, :-1]], axis=1)
    z += prev[:, :, None] * carry
    return z.reshape(k, nb * size)


@functools.lru_cache(maxsize=64)
def _toeplitz(a: float, n: int, gain: float) -> np.ndarray:
    """``T[j, i] = gain a^(j - i)`` for ``i <= j``, else 0 (read-only: cached per lag)."""
    k = np.arange(n)
    d = k[:, None] - k[None, :]
    t = np.where(d >= 0, gain * a ** np.maximum(d, 0), 0.0)
    t.flags.writeable = False
    return t


@dataclass(frozen=True)
class Prior:
    """The mixture prior, precomputed per hypothesis (O, E, V): Sigma^-1, Sigma^-1 mu,
    log|Sigma|, mu' Sigma^-1 mu and log pi; the vane gain and 1 / sigma^2."""

    prec: np.ndarray
    prec_mu: np.ndarray
    logdet: np.ndarray
    quad: np.ndarray
    log_pi: np.ndarray
    gain: float
    inv_var: float
    kappa_mean: float = 0.0
    kappa_var: float = 0.0


#: The parameters an airframe shifts for all its flights: the slope error ``g`` and the vane
#: offset ``beta`` (its vane rigging and gain, its static source; an FMS weight is unbiased).
AIRFRAME_AXES = (1, 3)


@dataclass(frozen=True)
class AirframeRecord:
    """What the calibration learned of one airframe over its earlier flights.

    The airframe shifts the ordinary prior's mean by ``U delta`` (``U`` the
    :data:`AIRFRAME_AXES`); ``delta ~ N(mean, cov)``, at first ``N(0, S0)`` with ``S0`` the
    design's ``airframe_slope_std`` and ``airframe_offset_std_deg`` (``cov`` None). Each
    calibrated flight updates it (:func:`airframe_update`).
    """

    flights: int = 0
    mean: tuple[float, float] = (0.0, 0.0)
    cov: tuple[tuple[float, float], tuple[float, float]] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"flights": self.flights, "mean": list(self.mean),
                "cov": None if self.cov is None else [list(r) for r in self.cov]}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> AirframeRecord:
        cov = d.get("cov")
        return cls(flights=int(d["flights"]), mean=(float(d["mean"][0]), float(d["mean"][1])),
                   cov=None if cov is None else ((float(cov[0][0]), float(cov[0][1])),
                                                 (float(cov[1][0]), float(cov[1][1]))))


def _airframe_prior(cal: CalibrationSpec, airframe: AirframeRecord | None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The active axes (indices into :data:`AIRFRAME_AXES`), ``delta``'s mean and covariance
    on them."""
    s0 = np.array([cal.design.airframe_slope_std, cal.design.airframe_offset_std_deg]) ** 2
    on = np.flatnonzero(s0 > 0)
    rec = airframe or AirframeRecord()
    if rec.cov is None:
        return on, np.asarray(rec.mean)[on], np.diag(s0[on])
    return on, np.asarray(rec.mean)[on], np.asarray(rec.cov)[np.ix_(on, on)]


def airframe_shift(cal: CalibrationSpec, airframe: AirframeRecord | None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The ordinary prior's mean and covariance on an airframe with ``airframe``'s record:
    ``mu + U mean`` and ``Sigma_O + U cov U'``."""
    mu = np.asarray(cal.mean, dtype=float).copy()
    base = np.asarray(cal.cov, dtype=float).copy()
    on, m, V = _airframe_prior(cal, airframe)
    axes = np.asarray(AIRFRAME_AXES)[on]
    mu[axes] += m
    base[np.ix_(axes, axes)] += V
    return mu, base


def _hypothesis_covs(cal: CalibrationSpec, base: np.ndarray) -> np.ndarray:
    """``Sigma_O, Sigma_E, Sigma_V`` from the ordinary covariance ``base``."""
    d = cal.design
    covs = np.stack([base, base, base])
    for h, (i, var) in ((1, (0, d.entry_error_std ** 2)), (2, (3, d.vane_offset_std_deg ** 2))):
        covs[h, i, :] = covs[h, :, i] = 0.0
        covs[h, i, i] = var
    return covs


def prior_of(cal: CalibrationSpec, airframe: AirframeRecord | None = None) -> Prior:
    """The mixture prior of a learned calibration, precomputed (shared with the runtime), on
    an airframe with ``airframe``'s record (:func:`airframe_shift`; ``None``: a new one)."""
    d = cal.design
    mu, base = airframe_shift(cal, airframe)
    covs = _hypothesis_covs(cal, base)
    prec = np.linalg.inv(covs)
    prec_mu = prec @ mu
    pis = np.array([1.0 - d.entry_error_prior - d.vane_offset_prior, d.entry_error_prior,
                    d.vane_offset_prior])
    with np.errstate(divide="ignore"):
        log_pi = np.log(pis)
    return Prior(prec=prec, prec_mu=prec_mu, logdet=np.linalg.slogdet(covs)[1],
                 quad=prec_mu @ mu, log_pi=log_pi, gain=cal.vane.gain,
                 inv_var=1.0 / cal.noise_var_deg2, kappa_mean=float(mu[0]),
                 kappa_var=float(base[0, 0]))


def airframe_evidence(cal: CalibrationSpec, window_sums: Sequence[float], hypothesis: int = 0
                      ) -> tuple[np.ndarray, np.ndarray]:
    """One flight's evidence on its airframe's shift ``delta`` under one hypothesis (0, 1, 2:
    O, E, V) from its window's running sums: the precision ``U' (S^-1 - S^-1 Lambda^-1 S^-1)
    U`` and the information vector ``U' S^-1 (theta - mu)`` of its marginal likelihood at
    ``delta = 0`` (``S`` the hypothesis's covariance, ``Lambda = S^-1 + F / sigma^2``,
    ``theta`` its posterior mean under ``N(mu, S)``), over the two :data:`AIRFRAME_AXES`."""
    mu = np.asarray(cal.mean, dtype=float)
    sinv = np.linalg.inv(_hypothesis_covs(cal, np.asarray(cal.cov, dtype=float))[hypothesis])
    F, g, _ = _information(np.asarray(window_sums, dtype=float)[None], cal.vane.gain)
    iv = 1.0 / cal.noise_var_deg2
    lam_inv = np.linalg.inv(sinv + F[0] * iv)
    theta = lam_inv @ (sinv @ mu + g[0] * iv)
    axes = list(AIRFRAME_AXES)
    return (sinv - sinv @ lam_inv @ sinv)[np.ix_(axes, axes)], (sinv @ (theta - mu))[axes]


def airframe_update(cal: CalibrationSpec, record: AirframeRecord | None,
                    state: CalibrationState, window_sums: Sequence[float]) -> AirframeRecord:
    """The airframe's record after a calibrated flight (a refused one, or a design without
    airframe spreads, leaves it as it is).

    Per hypothesis ``h`` the flight's evidence (:func:`airframe_evidence`) gives a Gaussian
    posterior of ``delta``; the record becomes their mixture with the flight's posterior
    probabilities of O, E, V, moment-matched (assumed-density filtering): a flight that is
    likely a wrong weight or a bad vane moves it little, and no flight is dropped by a hard
    rule that a wrong record could turn against the ordinary flights.
    """
    rec = record or AirframeRecord()
    on, m, V = _airframe_prior(cal, rec)
    if state.status != CALIBRATED or not len(on):
        return rec
    v_inv = np.linalg.inv(V)
    w = np.array([max(1.0 - state.p_entry - state.p_vane, 0.0), state.p_entry, state.p_vane])
    mean = np.zeros(len(on))
    second = np.zeros((len(on), len(on)))
    for h in range(3):
        if w[h] <= 0.0:
            continue
        prec, vec = airframe_evidence(cal, window_sums, h)
        cov_h = np.linalg.inv(v_inv + prec[np.ix_(on, on)])
        m_h = cov_h @ (v_inv @ m + vec[on])
        mean += w[h] * m_h
        second += w[h] * (cov_h + np.outer(m_h, m_h))
    full_m, full_c = np.zeros(2), np.zeros((2, 2))
    full_m[on] = mean
    full_c[np.ix_(on, on)] = second - np.outer(mean, mean)
    return AirframeRecord(flights=rec.flights + 1, mean=(float(full_m[0]), float(full_m[1])),
                          cov=((float(full_c[0, 0]), float(full_c[0, 1])),
                               (float(full_c[1, 0]), float(full_c[1, 1]))))


#: Columns of the running sums: n, sum Ls, sum Ls^2, sum r, sum Ls r, sum r^2, and the vane's
#: sum v, sum v^2 (the stuck-vane test).
_N, _S, _SS, _R, _SR, _RR, _V, _VV = range(8)
N_SUMS = 8


def _information(stats: np.ndarray, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``F = sum phi phi'`` (T, 4, 4), ``g = sum phi r`` (T, 4) and the centre ``m`` (T,)
    from rows of running sums (:data:`_N` ...)."""
    n, s, ss, r, sr = (stats[:, i] for i in (_N, _S, _SS, _R, _SR))
    m = s / np.maximum(n, 1.0)
    css = ss - m * s  # sum (Ls - m)^2 = sum Ls (Ls - m); sum (Ls - m) = 0
    F = np.zeros((len(stats), 4, 4))
    F[:, 0, 0], F[:, 0, 1], F[:, 0, 2], F[:, 0, 3] = k * k * ss, k * k * css, k * k * s, -k * s
    F[:, 1, 1], F[:, 2, 2], F[:, 2, 3], F[:, 3, 3] = k * k * css, k * k * n, -k * n, n
    F[:, 1, 0], F[:, 2, 0], F[:, 3, 0], F[:, 3, 2] = (F[:, 0, 1], F[:, 0, 2], F[:, 0, 3],
                                                      F[:, 2, 3])
    g = np.stack([-k * sr, -k * (sr - m * r), -k * r, r], axis=1)
    return F, g, m


@dataclass(frozen=True)
class _Posterior:
    """The mixture posterior after each row of running sums."""

    theta: np.ndarray         # (T, 4) mixture mean
    kappa_entry: np.ndarray   # (T,) kappa under E
    kappa_entry_var: np.ndarray  # (T,) its posterior variance under E
    kappa_std: np.ndarray     # (T,) mixture standard deviation of kappa
    weights: np.ndarray       # (T, 3) posterior probabilities of O, E, V
    residual_rms: np.ndarray  # (T,) RMS of r - phi' theta over the samples so far
    vane_std: np.ndarray      # (T,) standard deviation of the vane over the samples so far
    centre: np.ndarray        # (T,) m
    n: np.ndarray             # (T,) samples used


def _posterior(stats: np.ndarray, pr: Prior) -> _Posterior:
    """The mixture posterior (module docstring), vectorised over rows of running sums."""
    F, g, m = _information(stats, pr.gain)
    lam = pr.prec[None] + F[:, None] * pr.inv_var          # (T, 3, 4, 4)
    eta = pr.prec_mu[None] + g[:, None] * pr.inv_var       # (T, 3, 4)
    thetas = np.linalg.solve(lam, eta[..., None])[..., 0]  # (T, 3, 4)
    var_k = np.linalg.inv(lam)[..., 0, 0]                  # (T, 3)
    logz = -0.5 * (pr.logdet + np.linalg.slogdet(lam)[1] + pr.quad
                   - np.einsum("thi,thi->th", eta, thetas)) + pr.log_pi
    w = np.exp(logz - logz.max(axis=1, keepdims=True))
    w /= w.sum(axis=1, keepdims=True)
    theta = np.einsum("th,thi->ti", w, thetas)
    second = np.einsum("th,th->t", w, var_k + thetas[..., 0] ** 2)
    kstd = np.sqrt(np.maximum(second - theta[:, 0] ** 2, 0.0))
    n = stats[:, _N]
    ss = (stats[:, _RR] - 2.0 * np.einsum("ti,ti->t", theta, g)
          + np.einsum("ti,tij,tj->t", theta, F, theta))
    rms = np.where(n > 0, np.sqrt(np.maximum(ss, 0.0) / np.maximum(n, 1.0)), 0.0)
    vm = stats[:, _V] / np.maximum(n, 1.0)
    vstd = np.sqrt(np.maximum(stats[:, _VV] / np.maximum(n, 1.0) - vm * vm, 0.0))
    return _Posterior(theta=theta, kappa_entry=thetas[:, 1, 0], kappa_entry_var=var_k[:, 1],
                      kappa_std=kstd, weights=w, residual_rms=rms, vane_std=vstd, centre=m,
                      n=n)


def weight_error(kappa: np.ndarray | float) -> np.ndarray | float:
    """Relative error of the entered weight from its scale: ``eps = kappa / (1 - kappa)``."""
    return kappa / (1.0 - kappa)


def _weight_errors(kappa: np.ndarray) -> np.ndarray:
    """:func:`weight_error`, infinite where ``kappa >= 1`` (no weight makes that scale)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(kappa < 1.0, kappa / (1.0 - kappa), np.inf)


# ----------------------------------------------------------------------------- decisions


@dataclass(frozen=True)
class CalibrationState:
    """What the calibrator says after a sample (relative errors are fractions, not %).

    ``kappa``, ``slope``, ``offset_deg`` (``b``) and ``vane_offset_deg`` (``beta``) are the
    estimate; the sensor's correction is ``correction_scale * s + correction_deg``.
    """

    time_s: float
    status: str = CALIBRATING
    reason: str = ""
    frozen_by: str = ""
    samples: int = 0
    kappa: float = 0.0
    slope: float = 0.0
    offset_deg: float = 0.0
    vane_offset_deg: float = 0.0
    correction_scale: float = 0.0
    correction_deg: float = 0.0
    weight_error: float = 0.0
    weight_error_std: float = math.nan
    p_entry: float = 0.0
    p_vane: float = 0.0
    residual_rms_deg: float = 0.0
    vane_std_deg: float = 0.0
    weight_flag: bool = False
    weight_flag_time_s: float = math.nan
    weight_flag_error: float = math.nan
    calibrated_deg: float = math.nan


def _state_of(post: _Posterior, i: int, t_s: float) -> CalibrationState:
    kap, g, b, beta = (float(x) for x in post.theta[i])
    return CalibrationState(
        time_s=t_s, samples=int(post.n[i]), kappa=kap, slope=g, offset_deg=b, vane_offset_deg=beta,
        correction_scale=kap + g, correction_deg=b - g * float(post.centre[i]),
        weight_error=float(_weight_errors(np.array([kap]))[0]),
        weight_error_std=float(post.kappa_std[i]) / max((1.0 - kap) ** 2, 1e-300),
        p_entry=float(post.weights[i, 1]), p_vane=float(post.weights[i, 2]),
        residual_rms_deg=float(post.residual_rms[i]), vane_std_deg=float(post.vane_std[i]))


def _flag_and_stop(post: _Posterior, cal: CalibrationSpec, pr: Prior
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Per posterior row: does the weight check fire, does the stop rule hold (before the
    window's last sample is known)?"""
    d = cal.design
    enough = post.n >= max(1, round(d.min_window_s * cal.rate_hz))
    common = (enough & (post.weights[:, 2] < d.refuse_probability)
              & (post.residual_rms <= cal.residual_limit_deg)
              & (post.vane_std >= post.residual_rms))
    if d.flag_z > 0:
        # z-test of E's estimate against the ordinary spread: a controlled false-flag rate
        kap = post.kappa_entry
        fires = np.abs(kap - pr.kappa_mean) / np.sqrt(pr.kappa_var + post.kappa_entry_var) \
            >= d.flag_z
    else:
        kap = post.theta[:, 0]
        fires = post.weights[:, 1] >= d.flag_probability
    eps = np.abs(_weight_errors(kap))
    flag = common & fires & (eps >= d.flag_error) & (eps <= d.entry_error_max)
    stop = enough & (post.kappa_std <= d.stop_weight_std) if d.stop_weight_std > 0 else \
        np.zeros(len(post.n), bool)
    return flag, stop


def _flag_record(post: _Posterior, i: int, t_s: float) -> dict[str, Any]:
    return {"weight_flag": True, "weight_flag_time_s": t_s,
            "weight_flag_error": float(_weight_errors(post.kappa_entry[i:i + 1])[0])}


def frozen_state(base: CalibrationState, t_s: float, by: str, cal: CalibrationSpec
                 ) -> CalibrationState:
    """The state at a freeze at ``t_s`` (by window, stop rule or alarm), refused or not."""
    d = cal.design
    reason = ""
    if base.samples < max(1, round(d.min_window_s * cal.rate_hz)):
        reason = (f"{by} at t={t_s:.2f} s after {base.samples / cal.rate_hz:.2f} s of data "
                  f"(< {d.min_window_s:g} s)")
    elif base.vane_std_deg < base.residual_rms_deg:
        reason = (f"vane and sensor disagree: the vane does not move with the sensor (sd "
                  f"{base.vane_std_deg:.3f} deg, less than the residual RMS "
                  f"{base.residual_rms_deg:.3f} deg)")
    elif base.residual_rms_deg > cal.residual_limit_deg:
        reason = (f"vane and sensor disagree: residual RMS {base.residual_rms_deg:.3f} deg > "
                  f"{cal.residual_limit_deg:.3f} deg allowed by the model's error")
    elif abs(float(_weight_errors(np.array([base.kappa]))[0])) > d.entry_error_max:
        reason = (f"vane and sensor disagree in scale: the weight error it would take, "
                  f"{100 * base.weight_error:+.0f} %, is beyond any entry error "
                  f"({100 * d.entry_error_max:.0f} %)")
    elif base.p_vane >= d.refuse_probability:
        reason = (f"vane and sensor offset by {base.vane_offset_deg - cal.mean[3]:+.2f} deg "
                  f"beyond the model's error (P(vane offset) {base.p_vane:.3f})")
    return replace(base, time_s=t_s, status=REFUSED if reason else CALIBRATED, reason=reason,
                   frozen_by=by)


def calibrated_value(state: CalibrationState, estimate: float | np.ndarray,
                     sensitivity: float | np.ndarray) -> float | np.ndarray:
    """The calibrated estimate under a frozen state (the estimate itself after a refusal)."""
    if state.status == REFUSED:
        return estimate
    return estimate - state.correction_scale * sensitivity - state.correction_deg


def window_samples(cal: CalibrationSpec) -> int:
    """Samples in the calibration window (at least one)."""
    return max(1, round(cal.design.window_s * cal.rate_hz))


class Calibrator:
    """Per-sample calibration: ``update(estimate, sensitivity, vane, q_dps, tas_kt, alarm)``.

    Plain floats in (deg, deg per unit ln W, deg, deg/s, kt), a :class:`CalibrationState` out;
    ``calibrated_deg`` is NaN up to and including the freeze sample. Non-finite inputs are
    skipped (time still advances).
    """

    def __init__(self, calibration: CalibrationSpec | Mapping[str, Any],
                 airframe: AirframeRecord | None = None):
        cal = _as_calibration(calibration)
        self.calibration = cal
        self.airframe = airframe
        self._prior = prior_of(cal, airframe)
        self._a = lag_coefficient(cal.vane.lag_s, cal.rate_hz)
        self._n_window = window_samples(cal)
        self._stats = np.zeros(N_SUMS)
        self._lag: np.ndarray | None = None  # L[y], L[s], L[q/V]
        self._post: _Posterior | None = None
        self._flag: dict[str, Any] = {}
        self._last = CalibrationState(time_s=0.0)
        self._frozen: CalibrationState | None = None
        self._k = 0

    @property
    def frozen(self) -> CalibrationState | None:
        """The frozen state (``None`` while calibrating)."""
        return self._frozen

    def update(self, estimate: float, sensitivity: float, vane: float, q_dps: float,
               tas_kt: float, alarm: bool = False) -> CalibrationState:
        cal = self.calibration
        k = self._k
        self._k += 1
        t_s = k / cal.rate_hz
        if self._frozen is not None:
            return replace(self._frozen, time_s=t_s, calibrated_deg=float(
                calibrated_value(self._frozen, estimate, sensitivity)))
        if alarm:  # freeze on what was known before this sample
            self._frozen = frozen_state(self._last, t_s, "monitor alarm", cal)
            return self._frozen
        x = np.array([estimate, sensitivity, q_dps / tas_kt if tas_kt else math.nan])
        if np.isfinite(x).all() and math.isfinite(vane):
            vm = cal.vane
            self._lag = x if self._lag is None else self._a * self._lag + (1.0 - self._a) * x
            ly, ls, lq = self._lag
            r = vane - vm.gain * ly - vm.q_coef * lq
            self._stats = self._stats + (1.0, ls, ls * ls, r, ls * r, r * r, vane,
                                         vane * vane)
            self._post = _posterior(self._stats[None], self._prior)
        stop = False
        if self._post is not None:
            flag, stops = _flag_and_stop(self._post, cal, self._prior)
            if flag[0] and not self._flag:
                self._flag = _flag_record(self._post, 0, t_s)
            stop = bool(stops[0]) and k < self._n_window - 1
            st = _state_of(self._post, 0, t_s)
        else:
            st = CalibrationState(time_s=t_s)
        self._last = replace(st, **self._flag)
        if stop or k >= self._n_window - 1:
            self._frozen = frozen_state(self._last, t_s, "stop rule" if stop else "window", cal)
            return self._frozen
        return self._last

    # -- the calibration stage of the on-board chain (aoa_vs.runtime.pipeline) -------------
    def correct(self, raw_deg: float, dalpha_dlnw_deg: float) -> float:
        """The estimate the chain puts out: the calibrated one once frozen, the raw one while
        calibrating and after a refusal."""
        st = self._frozen
        return raw_deg if st is None else float(calibrated_value(st, raw_deg, dalpha_dlnw_deg))

    def observe(self, raw_deg: float, dalpha_dlnw_deg: float, vane_deg: float, alarm: bool,
                q_dps: float = math.nan, tas_kt: float = math.nan) -> None:
        """Learn from one sample (:meth:`update`; the chain calls it after the monitor, with the
        monitor's alarm). The vane model's pitch-rate term needs ``q_dps`` and ``tas_kt``; a
        vane model without one (``q_coef = 0``) does without them, else a sample without them
        is not used (the window's time still runs)."""
        if self.calibration.vane.q_coef == 0.0 and not (math.isfinite(q_dps)
                                                       and math.isfinite(tas_kt)):
            q_dps, tas_kt = 0.0, 1.0
        self.update(raw_deg, dalpha_dlnw_deg, vane_deg, q_dps, tas_kt, alarm)

    @property
    def window_sums(self) -> tuple[float, ...]:
        """The running sums of the samples used (:func:`airframe_update`'s input)."""
        return tuple(float(x) for x in self._stats)

    def reset(self, airframe: AirframeRecord | None = None) -> None:
        """Start again (a new flight), on an airframe with record ``airframe``."""
        self.__init__(self.calibration, airframe)  # type: ignore[misc]


# ----------------------------------------------------------------------------- batch


@dataclass(frozen=True)
class CalibrationTrack:
    """:func:`calibrate_flight` on one flight: per-sample arrays and the last state."""

    time_s: np.ndarray
    kappa: np.ndarray
    correction_scale: np.ndarray
    correction_deg: np.ndarray
    p_entry: np.ndarray
    p_vane: np.ndarray
    residual_rms_deg: np.ndarray
    calibrated_deg: np.ndarray
    final: CalibrationState
    window_sums: tuple[float, ...] = (0.0,) * N_SUMS


def _running_sums(cal: CalibrationSpec, y: np.ndarray, s: np.ndarray, v: np.ndarray,
                  qv: np.ndarray, n_use: int) -> tuple[int, np.ndarray]:
    """The running sums (:data:`_N` ...) after each sample, (n, N_SUMS), of the valid samples
    before ``n_use``; and the first valid sample (``n_use`` if none), where the posterior's
    rows begin."""
    ok = np.isfinite(y) & np.isfinite(s) & np.isfinite(qv) & np.isfinite(v)
    ok[n_use:] = False
    idx = np.flatnonzero(ok)
    ly, ls, lq = (lagged(x[idx], cal.vane.lag_s, cal.rate_hz) for x in (y, s, qv))
    r = v[idx] - cal.vane.gain * ly - cal.vane.q_coef * lq
    inc = np.zeros((len(y), N_SUMS))
    vi = v[idx]
    inc[idx] = np.stack([np.ones_like(r), ls, ls * ls, r, ls * r, r * r, vi, vi * vi], axis=1)
    return (int(idx[0]) if len(idx) else n_use), np.cumsum(inc, axis=0)


def window_end_state(calibration: CalibrationSpec | Mapping[str, Any], estimate: np.ndarray,
                     sensitivity: np.ndarray, vane: np.ndarray, q_per_v: np.ndarray
                     ) -> CalibrationState:
    """The estimate :func:`calibrate_flight` freezes at the window's end on a flight without
    alarm, under a design without stop rule: the posterior of that one sample instead of every
    sample's (the learning needs only it, on every training flight). Not frozen, no flag;
    ``q_per_v`` is ``q / V`` (deg/s per kt). The same numbers as :func:`calibrate_flight`'s
    ``final`` (test)."""
    cal = _as_calibration(calibration)
    if cal.design.stop_weight_std > 0:
        raise ValueError("window_end_state: the design has a stop rule; use calibrate_flight")
    y, s, v, qv = (np.asarray(a, dtype=float) for a in (estimate, sensitivity, vane, q_per_v))
    k_last = min(window_samples(cal), len(y)) - 1
    first, sums = _running_sums(cal, y, s, v, qv, k_last + 1)
    if k_last < first:
        return CalibrationState(time_s=max(k_last, 0) / cal.rate_hz)
    post = _posterior(sums[k_last:k_last + 1], prior_of(cal))
    return _state_of(post, 0, k_last / cal.rate_hz)


def calibrate_flight(calibration: CalibrationSpec | Mapping[str, Any], estimate: np.ndarray,
                     sensitivity: np.ndarray, vane: np.ndarray, q_dps: np.ndarray,
                     tas_kt: np.ndarray, alarm: np.ndarray | None = None,
                     airframe: AirframeRecord | None = None) -> CalibrationTrack:
    """The :class:`Calibrator` over a whole flight at once: the same numbers, vectorised.

    Arrays are per sample from the sensor's start; ``alarm`` is the monitor's alarm flag. The
    per-sample arrays hold the state after each sample (constant from the freeze on);
    ``calibrated_deg`` is NaN up to the freeze sample, the uncalibrated estimate after a
    refusal. ``airframe``: the record of the flight's airframe (:class:`AirframeRecord`);
    ``window_sums`` of the result and the final state update it (:func:`airframe_update`).
    """
    cal = _as_calibration(calibration)
    pr = prior_of(cal, airframe)
    y, s, v, q, tas = (np.asarray(a, dtype=float) for a in
                       (estimate, sensitivity, vane, q_dps, tas_kt))
    n_all = len(y)
    t = np.arange(n_all) / cal.rate_hz
    n_window = window_samples(cal)
    al = np.zeros(n_all, bool) if alarm is None else np.asarray(alarm, bool)
    k_alarm = int(np.argmax(al)) if al.any() else n_all
    # the samples used: valid, inside the window, before the first alarm
    n_use = min(n_all, n_window, k_alarm)
    with np.errstate(divide="ignore", invalid="ignore"):
        qv = np.where(tas != 0, q / tas, np.nan)
    first, sums = _running_sums(cal, y, s, v, qv, n_use)
    post = _posterior(sums[first:n_use], pr) if n_use > first else None
    flag = stop = np.zeros(0, bool)
    if post is not None:
        flag, stop = _flag_and_stop(post, cal, pr)
        stop &= np.arange(first, n_use) < n_window - 1
    # the freeze: the first of stop rule, window end and alarm (none in a short flight)
    k_stop = first + int(np.argmax(stop)) if stop.any() else n_all
    k_freeze, by = min((k_stop, "stop rule"), (n_window - 1, "window"),
                       (k_alarm, "monitor alarm"))
    k_last = min(k_freeze if by != "monitor alarm" else k_freeze - 1, n_all - 1)
    flags = np.flatnonzero(flag[: max(0, k_last - first + 1)])
    flag_kw = _flag_record(post, int(flags[0]), float(t[first + flags[0]])) \
        if post is not None and len(flags) else {}
    if post is not None and k_last >= first:
        last = replace(_state_of(post, k_last - first, float(t[k_last])), **flag_kw)
    else:
        last = CalibrationState(time_s=float(t[k_last]) if k_last >= 0 else 0.0, **flag_kw)
    final = frozen_state(last, float(k_freeze / cal.rate_hz), by, cal) if k_freeze < n_all else last
    # per-sample arrays: defaults before the first valid sample, the posterior until the
    # freeze, the frozen values from the freeze on
    arrays: dict[str, np.ndarray] = {}
    if post is not None:
        th = post.theta
        rows = {"kappa": th[:, 0], "correction_scale": th[:, 0] + th[:, 1],
                "correction_deg": th[:, 2] - th[:, 1] * post.centre,
                "p_entry": post.weights[:, 1], "p_vane": post.weights[:, 2],
                "residual_rms_deg": post.residual_rms}
    for name in ("kappa", "correction_scale", "correction_deg", "p_entry", "p_vane",
                 "residual_rms_deg"):
        a = np.zeros(n_all)
        if post is not None:
            a[first:n_use] = rows[name]
        if k_freeze < n_all:
            a[k_freeze:] = getattr(final, name)
        arrays[name] = a
    calibrated = np.full(n_all, np.nan)
    if k_freeze < n_all:
        after = slice(k_freeze + 1, None)
        calibrated[after] = calibrated_value(final, y[after], s[after])
    used = tuple(float(x) for x in sums[k_last]) if 0 <= k_last < n_all else (0.0,) * N_SUMS
    return CalibrationTrack(time_s=t, calibrated_deg=calibrated, final=final,
                            window_sums=used, **arrays)


# ----------------------------------------------------------------------------- learning

#: ``sensor(flight) -> (estimate, sensitivity)``, arrays over the flight's samples.
Sensor = Callable[[Any], tuple[np.ndarray, np.ndarray]]
#: ``refit(structure, estimation) -> Sensor``: the model refitted on other flights.
Refit = Callable[[Sequence[Any], Sequence[Any]], Sensor]


def estimate_and_sensitivity(model: Any, flight: Any, column: str,
                             step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """A fitted model's free-run estimate on ``flight`` and ``d estimate / d ln column``.

    Central difference of the estimate with ``column`` scaled by ``1 +- step`` (exact for a
    model affine in the column, as a degree-1 lift regressor is); both arrays are over the
    flight's samples, NaN for the model's first ``max_lag_`` samples.
    """
    y, up, down = model.simulate_many(
        [flight, *_scaled_variants(flight, column, step, _model_columns(model))])
    pad = np.full(_table(flight)[1] - len(y), np.nan)
    return np.concatenate([pad, y]), np.concatenate([pad, (up - down) / (2.0 * step)])


def weight_sensitivity(model: Any, flight: Any, column: str, step: float = 0.01) -> np.ndarray:
    """The sensitivity of :func:`estimate_and_sensitivity` alone, for a caller that already
    has the estimate (two simulations instead of three)."""
    up, down = model.simulate_many(_scaled_variants(flight, column, step,
                                                    _model_columns(model)))
    pad = np.full(_table(flight)[1] - len(up), np.nan)
    return np.concatenate([pad, (up - down) / (2.0 * step)])


def _scaled_variants(flight: Any, column: str, step: float,
                     columns: Sequence[str] | None = None) -> list[Any]:
    """``flight`` with ``column`` scaled by ``1 + step`` and by ``1 - step``: ArrayFlights
    of ``columns`` (the model's, default all) that share every array but the scaled one (no
    copy of a wide frame per variant)."""
    from .dataset import ArrayFlight

    data, _ = _table(flight)
    if column not in data:
        raise ModelError(f"{flight.source}: no column {column!r} to calibrate the scale of")
    x = np.asarray(data[column], dtype=float)
    names = [*(data if columns is None else columns), column]
    return [ArrayFlight.view(flight, names, {column: x * f}) for f in (1.0 + step, 1.0 - step)]


def _model_columns(model: Any) -> list[str] | None:
    cols = getattr(model, "required_columns_", None)
    return None if cols is None else list(cols)


def _table(flight: Any) -> tuple[Any, int]:
    """:func:`aoa_vs.dataset.flight_table`, imported when first needed (the on-board runtime
    imports this module and does without pyarrow)."""
    from .dataset import flight_table

    return flight_table(flight)


def model_sensor(model: Any, column: str) -> Sensor:
    """:func:`estimate_and_sensitivity` of ``model`` as a :data:`Sensor`."""
    return lambda flight: estimate_and_sensitivity(model, flight, column)


@dataclass(frozen=True)
class _Training:
    """One training flight reduced to what the calibration needs (valid samples only)."""

    y: np.ndarray
    s: np.ndarray
    alpha: np.ndarray
    vane: np.ndarray
    qv: np.ndarray
    kappa: float  # the flight's true weight scale error eps / (1 + eps)


def _training(flight: Any, sensor: Sensor, d: CalibrationDesign, target: str) -> _Training:
    y, s = sensor(flight)
    data, _ = _table(flight)
    cols = _training_columns(d, target)
    missing = [c for c in cols if c not in data]
    if missing:
        raise ModelError(f"{flight.source}: calibration needs column(s) {', '.join(missing)}")
    alpha, vane, q, tas, w, w_true = (np.asarray(data[c], dtype=float) for c in cols)
    with np.errstate(divide="ignore", invalid="ignore"):
        qv = q / tas
    ok = np.isfinite(y) & np.isfinite(s) & np.isfinite(alpha) & np.isfinite(vane) & \
        np.isfinite(qv)
    eps = float(np.median(w / w_true)) - 1.0
    return _Training(y=y[ok], s=s[ok], alpha=alpha[ok], vane=vane[ok], qv=qv[ok],
                     kappa=eps / (1.0 + eps))


def _training_columns(d: CalibrationDesign, target: str) -> tuple[str, ...]:
    """The columns the learning reads beside the model's inputs."""
    return (target, d.vane_column, d.pitch_rate_column, d.airspeed_column, d.weight_column,
            d.true_weight_column)


#: Screened trial lags whose sum of squares is within this fraction of the vane's own sum of
#: squares of the best are fitted exactly (rounding of the screen is ~1e-15 of it).
_SCREEN_TOL = 1e-9


def _fit_vane(flights: Sequence[_Training], d: CalibrationDesign, rate_hz: float
              ) -> tuple[VaneModel, float]:
    """Vane model by least squares with one offset per flight; the lag on a 0.01 s grid.

    Every trial lag is screened by its sum of squares from per-flight normal equations
    (:meth:`_VaneData.screen`: no stacked copy of the columns); only those within rounding
    of the best (:data:`_SCREEN_TOL`) are fitted as the scan always fitted them
    (:meth:`_VaneData.trial`), so the result is the full scan's to the bit at about half
    its cost.
    """
    vd = _VaneData.of(flights)
    taus = np.arange(0.0, d.vane_lag_max_s + 1e-9, 0.01)
    sse = np.array([vd.screen(vd.lagged_rows(tau, rate_hz)) for tau in taus])
    if np.all(np.isfinite(sse)):
        near = np.flatnonzero(sse <= sse.min() + _SCREEN_TOL * vd.zz)
    else:  # a singular screen: fit them all
        near = np.arange(len(taus))
    best_sse, best = min((vd.trial(float(taus[i]), rate_hz) for i in near),
                         key=lambda t: t[0])  # the first of equal ones, as a scan would
    return best, math.sqrt(best_sse / vd.n)


@dataclass(frozen=True)
class _VaneData:
    """The training flights' data the vane fit reads, arranged once for all trial lags.

    ``rows``: every flight's alpha and q / V, one signal per row (two per flight), zero-padded
    at the end to whole lag blocks (:func:`_block_rows`; the lag is causal: the padding
    never reaches a flight's samples), so that one lag filter per trial lag serves all
    flights; ``samples`` the longest flight's; ``lengths`` the flights' samples; ``z`` their
    centred vanes end to end; ``mask`` and ``zpad`` (flights, samples) the valid samples and
    the centred vanes, padded as ``rows``; ``zz`` the sum of squares of ``z``.
    """

    rows: np.ndarray
    samples: int
    lengths: tuple[int, ...]
    z: np.ndarray
    mask: np.ndarray
    zpad: np.ndarray
    zz: float

    @classmethod
    def of(cls, flights: Sequence[_Training]) -> _VaneData:
        lengths = tuple(len(f.alpha) for f in flights)
        signals = np.zeros((max(lengths, default=0), 2 * len(flights)))
        for i, f in enumerate(flights):
            signals[: lengths[i], 2 * i] = f.alpha
            signals[: lengths[i], 2 * i + 1] = f.qv
        rows = _block_rows(signals.T)
        mask = np.zeros((len(flights), rows.shape[1]))
        zpad = np.zeros((len(flights), rows.shape[1]))
        for i, f in enumerate(flights):
            mask[i, : lengths[i]] = 1.0
            zpad[i, : lengths[i]] = f.vane - f.vane.mean()
        z = np.concatenate([zpad[i, :n] for i, n in enumerate(lengths)])
        return cls(rows=rows, samples=len(signals), lengths=lengths, z=z, mask=mask,
                   zpad=zpad, zz=float(z @ z))

    @property
    def signals(self) -> np.ndarray:
        """The flights' (alpha, q / V) side by side, (samples, 2 x flights): a view of
        ``rows``."""
        return self.rows[:, : self.samples].T

    @property
    def n(self) -> int:
        return sum(self.lengths)

    @property
    def n_each(self) -> np.ndarray:
        return np.asarray(self.lengths, dtype=float)

    def lagged_rows(self, tau: float, rate_hz: float) -> np.ndarray:
        """``rows`` through the lag ``tau`` (:func:`lagged`'s numbers, left as rows)."""
        a = lag_coefficient(tau, rate_hz)
        return self.rows if a == 0.0 or not self.samples else \
            _first_order_rows(self.rows, self.samples, a)

    def screen(self, lag: np.ndarray) -> float:
        """The sum of squares of the fit on the lagged rows ``lag``, from each flight's sums
        and centred 2 x 2 normal equations (the vane is centred already, so its cross sums
        need no centring); ``nan`` if they are singular. Contiguous sums and batched
        products: no stacked copy of the columns."""
        x = lag.reshape(-1, 2, lag.shape[1])  # flights, alpha | q / V, samples
        xm = x * self.mask[:, None, :]
        s1 = xm.sum(axis=2)
        gram = (xm @ x.transpose(0, 2, 1)).sum(axis=0) - (s1.T / self.n_each) @ s1
        cross = (x @ self.zpad[:, :, None]).sum(axis=0)[:, 0]
        try:
            return self.zz - float(cross @ np.linalg.solve(gram, cross))
        except np.linalg.LinAlgError:
            return math.nan

    def trial(self, tau: float, rate_hz: float) -> tuple[float, VaneModel]:
        """The fit at lag ``tau`` as the scan made it: each flight's lagged columns centred,
        stacked, :func:`_least_squares_2`; its residual sum of squares and the model."""
        lag = lagged(self.signals, tau, rate_hz)
        cols = []
        for i, n in enumerate(self.lengths):
            x = lag[:n, 2 * i: 2 * i + 2]
            cols.append(x - x.mean(axis=0))
        X = np.concatenate(cols)
        coef = _least_squares_2(X, self.z)
        return float(np.sum((self.z - X @ coef) ** 2)), VaneModel(
            lag_s=round(tau, 2), gain=float(coef[0]), q_coef=float(coef[1]))


def _least_squares_2(X: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Least squares of ``z`` on the two columns of ``X`` by the column-equilibrated normal
    equations: as accurate as ``lstsq``'s SVD (the scaled condition number is ~1, not 1e2)
    at a tenth of its cost on 10^5 rows; ``lstsq`` if they are singular."""
    d = np.sqrt(np.einsum("ij,ij->j", X, X))
    if not np.all(d > 0):
        return np.linalg.lstsq(X, z, rcond=None)[0]
    try:
        return np.linalg.solve((X.T @ X) / np.outer(d, d), (X.T @ z) / d) / d
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(X, z, rcond=None)[0]


def _sensors(d: CalibrationDesign, structure: Sequence[Any], estimation: Sequence[Any],
             sensor: Sensor, refit: Refit | None) -> list[Sensor]:
    """The sensor that estimates each training flight: the model, or out of fold."""
    n = len(structure) + len(estimation)
    if d.folds < 2 or refit is None:
        return [sensor] * n
    fold = [i % d.folds for i in range(n)]
    out: list[Sensor] = [sensor] * n
    for j in range(d.folds):
        sj = refit([f for i, f in enumerate(structure) if fold[i] != j],
                   [f for i, f in enumerate(estimation) if fold[len(structure) + i] != j])
        for i in range(n):
            if fold[i] == j:
                out[i] = sj
    return out


def learn_calibration(design: CalibrationDesign | Mapping[str, Any],
                      structure: Sequence[Any], estimation: Sequence[Any], sensor: Sensor,
                      target: str, rate_hz: float, refit: Refit | None = None
                      ) -> CalibrationSpec:
    """Learn the calibration's figures on the model's training flights.

    ``structure``/``estimation`` are the model's training flights (:class:`aoa_vs.dataset.
    Flight` with the reference ``target``, the vane, pitch-rate, airspeed, weight and true
    weight columns); ``sensor`` gives the model's estimate and sensitivity on a flight. With
    ``design.folds >= 2`` and ``refit``, each flight's estimate comes from the model refitted
    without its fold.

    * vane model: least squares of the vane on the lagged reference and ``q / V`` with one
      offset per flight; ``beta_f`` each flight's offset;
    * ``kappa_f`` from the flight's entered and weighed weight; ``(g_f, b_f)`` by regressing
      ``estimate - reference - kappa_f s`` on ``(s - mean s, 1)`` over the whole flight;
    * ``mean`` the means of ``(kappa_f, g_f, b_f, beta_f)``, ``cov`` their covariance with
      the weight error, the sensor's errors ``(g, b)`` and the vane's offset independent of
      each other (a load sheet does not know the lift curve nor the vane);
    * ``noise_var_deg2``: the long-run variance per sample of ``r - phi' theta_f`` over the
      first window of every flight, from means over blocks of ``noise_block_s``;
    * ``residual_limit_deg``: ``residual_margin`` times the largest window residual RMS the
      calibrator itself finds on the training flights.
    """
    d = design if isinstance(design, CalibrationDesign) else CalibrationDesign.from_dict(design)
    flights = list(structure) + list(estimation)
    if len(flights) < 3:
        raise ModelError(f"calibration: {len(flights)} training flight(s); at least 3 are "
                         "needed to learn the spread of per-flight errors")
    sensors = _sensors(d, structure, estimation, sensor, refit)
    tr = [_training(f, sn, d, target) for f, sn in zip(flights, sensors, strict=True)]
    vm, vane_rms = _fit_vane(tr, d, rate_hz)
    per = []
    for f in tr:
        X = np.stack([f.s - f.s.mean(), np.ones_like(f.s)], axis=1)
        (g, b), *_ = np.linalg.lstsq(X, f.y - f.alpha - f.kappa * f.s, rcond=None)
        beta = float(np.mean(f.vane - vm.gain * lagged(f.alpha, vm.lag_s, rate_hz)
                             - vm.q_coef * lagged(f.qv, vm.lag_s, rate_hz)))
        per.append((f.kappa, float(g), float(b), beta))
    P = np.array(per)
    mean = P.mean(axis=0)
    cov = np.zeros((4, 4))
    cov[0, 0], cov[3, 3] = np.var(P[:, 0], ddof=1), np.var(P[:, 3], ddof=1)
    cov[1:3, 1:3] = np.cov(P[:, 1:3].T)
    noise = _noise_variance(tr, per, vm, d, rate_hz)
    provisional = CalibrationSpec(design=d, vane=vm, mean=tuple(mean), cov=tuple(map(tuple, cov)),
                              noise_var_deg2=noise, residual_limit_deg=math.inf,
                              rate_hz=rate_hz)
    finals = [_window_final(provisional, f) for f in tr]
    done = [st for st in finals if st.samples > 0]
    rms = [st.residual_rms_deg for st in done] or [0.0]
    err = [st.kappa - f.kappa for st, f in zip(finals, tr, strict=True) if st.samples > 0]
    sd = np.sqrt(np.diag(cov))
    training = {
        "flights": len(tr), "structure_flights": len(structure),
        "out_of_fold": bool(d.folds >= 2 and refit is not None),
        "vane_fit_rms_deg": vane_rms,
        "weight_error_std": float(sd[0]), "slope_std": float(sd[1]),
        "offset_std_deg": float(sd[2]), "vane_offset_std_deg": float(sd[3]),
        "slope_offset_corr": float(cov[1, 2] / (sd[1] * sd[2])) if sd[1] * sd[2] > 0 else 0.0,
        "window_residual_rms_deg_max": float(max(rms)),
        "window_residual_rms_deg_median": float(np.median(rms)),
        "window_weight_error_rms": float(np.sqrt(np.mean(np.square(err)))) if err else 0.0,
        "p_entry_max": float(max((st.p_entry for st in done), default=0.0)),
        "p_vane_max": float(max((st.p_vane for st in done), default=0.0)),
    }
    return replace(provisional, residual_limit_deg=d.residual_margin * max(rms),
                   training=training)


def _window_final(cal: CalibrationSpec, f: _Training) -> CalibrationState:
    """What the calibrator finds on a training flight's window (no alarm on training data)."""
    if not len(f.y):
        return CalibrationState(time_s=0.0)
    if cal.design.stop_weight_std > 0:
        # q / V is already formed: it is passed as q with V = 1
        return calibrate_flight(cal, f.y, f.s, f.vane, f.qv, np.ones_like(f.y)).final
    return window_end_state(cal, f.y, f.s, f.vane, f.qv)


def _noise_variance(tr: Sequence[_Training], per: Sequence[tuple[float, ...]], vm: VaneModel,
                    d: CalibrationDesign, rate_hz: float) -> float:
    """Long-run variance per sample of the window residual with each flight's own theta."""
    n_window = round(d.window_s * rate_hz)
    block = max(1, round(d.noise_block_s * rate_hz))
    means = []
    for f, (kap, g, b, beta) in zip(tr, per, strict=True):
        ly, ls, lq = (lagged(x[:n_window], vm.lag_s, rate_hz) for x in (f.y, f.s, f.qv))
        r = f.vane[:n_window] - vm.gain * ly - vm.q_coef * lq
        m = float(np.mean(ls)) if len(ls) else 0.0
        u = r + vm.gain * (kap * ls + g * (ls - m) + b) - beta
        nb = len(u) // block
        if nb:
            means.append(u[: nb * block].reshape(nb, block).mean(axis=1))
    if not means:
        raise ModelError(f"calibration: training flights are shorter than one noise block "
                         f"({d.noise_block_s:g} s)")
    return block * float(np.mean(np.concatenate(means) ** 2))


def calibration_columns(config: Any) -> list[str]:
    """The data columns :func:`learn_for_model` reads of each training flight: the fit
    configuration's and the calibration's (reference, vane, pitch rate, airspeed, weights)."""
    d = CalibrationDesign.from_dict(config.calibration)
    return list(dict.fromkeys([*config.columns, *_training_columns(d, config.target)]))


def learn_for_model(model: Any, root: Any, regime: str,
                    progress: Callable[[str], None] | None = None,
                    flights: Mapping[str, Any] | None = None,
                    workers: int | None = None) -> dict[str, Any]:
    """The ``calibration`` entry of a model just fitted on dataset ``root`` (``fit_dataset``).

    Reads the columns it needs of the model's training flights, as arrays (no DataFrame:
    ``aoa_vs.dataset.ArrayFlight``), unless ``flights`` (flight id -> ArrayFlight with
    :func:`calibration_columns`) has them already, and learns with the design of the model's
    configuration; out of fold (``folds >= 2``) refits the model's own class. ``workers``:
    threads reading and reducing the flights (:func:`aoa_vs.threads.flight_map`).
    """
    from .dataset import ArrayFlight, list_flight_files
    from .threads import flight_map

    d = CalibrationDesign.from_dict(model.config_.calibration)
    paths = {p.stem: p for p in list_flight_files(root, regime)}
    missing = [f for f in model.training_flights_ if f not in paths]
    if missing:
        raise ModelError(f"{root}: training flight(s) {', '.join(missing[:3])} not found")
    cols = calibration_columns(model.config_)
    given = flights or {}

    def read(fid: str) -> Any:
        return given[fid] if fid in given else ArrayFlight.read(paths[fid], cols)

    def refit(s: Sequence[Any], e: Sequence[Any]) -> Sensor:
        return model_sensor(type(model)(model.config_).fit(s, e or s, workers=workers),
                            d.weight_column)

    # the reads on threads (pyarrow releases the GIL); the learning itself stays on one: on
    # two it measured slower (bench_fit, loaded and idle)
    with flight_map(workers) as fmap:
        structure = list(fmap(read, model.structure_flights_))
        in_structure = set(model.structure_flights_)
        estimation = list(fmap(read, [f for f in model.estimation_flights_
                                      if f not in in_structure]))
    if progress is not None:
        progress(f"{regime}: learning the calibration on "
                 f"{len(structure) + len(estimation)} training flight(s)"
                 f"{f', {d.folds} folds' if d.folds >= 2 else ''}")
    cal = learn_calibration(d, structure, estimation, model_sensor(model, d.weight_column),
                            model.target_, model.sample_rate_hz_, refit=refit)
    return cal.to_dict()
