"""The residual's nominal statistics, estimated on fault-free flights.

The virtual-sensor residual r = vane - VS is not white at 50 Hz: model error follows the
manoeuvre and the turbulence for several samples. The monitor therefore whitens it with an AR(1)
model, e[t] = r[t] - mu - phi (r[t-1] - mu), estimated by least squares over all calibration
flights (no lag crosses a flight boundary), and scales the tests by the *largest* per-flight
innovation standard deviation, so that the noisiest fault-free flight sets the false-alarm rate
(the pooled model's per-flight variances sigma_ek^2, eq. 14, differ from flight to flight).

The stuck-vane test looks at the vane's own change d[t] = vane[t] - vane[t-m], whose variance
collapses when the vane freezes; its nominal level is the *smallest* per-flight value, for the
same reason. ``m`` (``dvane_step``) is 1 for a vane sampled afresh at every log sample; a vane
that reaches the log through a slower bus with sample-and-hold (the realistic chain's 16 Hz air
data bus at 50 Hz) repeats its value for 2-3 samples, so most one-sample changes are exactly
zero and the stuck test would read every flight as a frozen vane: ``m`` is then the shortest
step over which at most :data:`ZERO_SHARE` of the calibration vanes' changes are exactly zero,
and the test looks at one change every ``m`` samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from ..errors import DataError

#: Largest share of exactly-zero vane changes over ``dvane_step`` samples (calibration flights).
ZERO_SHARE = 0.25
#: The longest step tried (0.16 s at 50 Hz: a bus slower than ~6 Hz is not a vane's).
MAX_DVANE_STEP = 8


@dataclass(frozen=True)
class NoiseModel:
    """Nominal (fault-free) residual statistics the monitor's thresholds are built on.

    ``phi`` is the AR(1) coefficient of the residual; ``sigma_e_deg`` the innovation standard
    deviation the tests use (the largest per-flight value, times the calibration inflation);
    ``sigma_r_deg`` the residual standard deviation (largest per flight); ``sigma_dvane_deg``
    the standard deviation of the vane's sample-to-sample change (smallest per flight).
    ``residuals`` says whose residuals they were: ``"cv"`` (out-of-fold, ``folds`` folds,
    :mod:`.crossval`) or ``"in-sample"`` (the fitted model on its own flights).
    ``inflation_rule`` says how ``inflation`` was chosen (``"fixed"``, ``"silent"``,
    ``"extreme-value"``), ``inflation_fit`` records the extreme-value fit (:mod:`.extreme`).

    ``variance_inflation`` is the variance test's own inflation (None: ``inflation``, as
    monitor files before it and the fixed and silent rules): the extreme-value rule
    calibrates each test on its own (:func:`aoa_vs.monitor.evaluate.calibrate_on_flights`),
    so that a residual whose bursts need a wide variance test (clean flight: inflation ~2.2)
    does not widen the mean test, which needs ~1.5 there, with it.
    """

    rate_hz: float
    phi: float
    mean_deg: float
    sigma_e_deg: float
    sigma_r_deg: float
    sigma_dvane_deg: float
    n_flights: int
    n_samples: int
    excess_kurtosis: float = 0.0
    per_flight: dict[str, dict[str, float]] = field(default_factory=dict)
    source: str = "calibration"
    inflation: float = 1.0
    residuals: str = "in-sample"
    folds: int = 0
    inflation_rule: str = "fixed"
    inflation_fit: dict[str, Any] = field(default_factory=dict)
    dvane_step: int = 1
    variance_inflation: float | None = None

    @property
    def sigma_e_variance_deg(self) -> float:
        """The innovation standard deviation the variance test uses."""
        if self.variance_inflation is None:
            return self.sigma_e_deg
        return self.sigma_e_deg * self.variance_inflation / self.inflation

    @property
    def long_run_sigma_deg(self) -> float:
        """Standard deviation of the mean of r over a long window, per sqrt(sample)."""
        return self.sigma_e_deg / (1.0 - self.phi)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> NoiseModel:
        return cls(**dict(d))


def fit_ar1(residuals: Sequence[np.ndarray]) -> tuple[float, float]:
    """Pooled least-squares AR(1) fit ``(mu, phi)`` of several independent residual records."""
    mu = float(np.mean(np.concatenate([np.asarray(r, dtype=float) for r in residuals])))
    num = den = 0.0
    for r in residuals:
        x = np.asarray(r, dtype=float) - mu
        num += float(x[1:] @ x[:-1])
        den += float(x[:-1] @ x[:-1])
    if den <= 0:
        raise DataError("calibration residuals are constant: cannot estimate their correlation")
    return mu, num / den


def whiten(r: np.ndarray, mu: float, phi: float) -> np.ndarray:
    """AR(1) innovations of ``r``; the first sample is taken as its own innovation."""
    x = np.asarray(r, dtype=float) - mu
    e = np.empty_like(x)
    if x.size:
        e[0] = x[0] * math.sqrt(max(1.0 - phi * phi, 0.0))
        e[1:] = x[1:] - phi * x[:-1]
    return e


def vane_changes(vane: np.ndarray, step: int) -> np.ndarray:
    """The vane's changes over ``step`` samples, one every ``step`` samples."""
    return np.diff(np.asarray(vane, dtype=float)[::step])


def dvane_step(vanes: Sequence[np.ndarray]) -> int:
    """The shortest step (samples) over which at most :data:`ZERO_SHARE` of the vanes'
    changes are exactly zero (module docstring); :data:`MAX_DVANE_STEP` at most."""
    for m in range(1, MAX_DVANE_STEP + 1):
        d = np.concatenate([vane_changes(v, m) for v in vanes])
        if d.size == 0 or float(np.mean(d == 0.0)) <= ZERO_SHARE:
            return m
    return MAX_DVANE_STEP


def calibrate(
    residuals: Mapping[str, np.ndarray],
    vanes: Mapping[str, np.ndarray],
    rate_hz: float,
    *,
    inflation: float = 1.0,
    source: str = "calibration",
) -> NoiseModel:
    """Estimate the :class:`NoiseModel` from fault-free flights (``flight_id -> array``).

    ``inflation`` (>= 1) scales the innovation standard deviation, a margin for conditions the
    calibration flights did not see.
    """
    if not residuals:
        raise DataError(f"{source}: no fault-free flight to calibrate the monitor on")
    if set(residuals) != set(vanes):
        raise DataError(f"{source}: residual and vane records name different flights")
    short = [f for f, r in residuals.items() if len(r) < 10]
    if short:
        raise DataError(f"{source}: flight {short[0]} has fewer than 10 residual samples")
    ids = sorted(residuals)
    step = dvane_step([vanes[f] for f in ids])
    mu, phi = fit_ar1([residuals[f] for f in ids])
    if not -1.0 < phi < 1.0:
        raise DataError(f"{source}: residual AR(1) coefficient {phi:.4f} is not stationary")
    per: dict[str, dict[str, float]] = {}
    all_e = []
    for f in ids:
        r = np.asarray(residuals[f], dtype=float)
        e = whiten(r, mu, phi)[1:]
        all_e.append(e)
        d = vane_changes(vanes[f], step)
        per[f] = {
            "mean_deg": float(r.mean()),
            "sigma_r_deg": float(r.std()),
            "sigma_e_deg": float(e.std()),
            "sigma_dvane_deg": float(np.sqrt(np.mean(d * d))),
            "max_abs_r_deg": float(np.abs(r).max()),
        }
    e_all = np.concatenate(all_e)
    z = (e_all - e_all.mean()) / e_all.std()
    kurt = float(np.mean(z**4) - 3.0)
    sig_dv = min(p["sigma_dvane_deg"] for p in per.values())
    if sig_dv <= 0:
        raise DataError(f"{source}: a calibration vane signal never changes (already stuck?)")
    return NoiseModel(
        rate_hz=float(rate_hz),
        phi=float(phi),
        mean_deg=mu,
        sigma_e_deg=float(inflation) * max(p["sigma_e_deg"] for p in per.values()),
        sigma_r_deg=max(p["sigma_r_deg"] for p in per.values()),
        sigma_dvane_deg=sig_dv,
        n_flights=len(ids),
        n_samples=int(sum(len(residuals[f]) for f in ids)),
        excess_kurtosis=kurt,
        per_flight=per,
        source=source,
        inflation=float(inflation),
        dvane_step=step,
    )


def inflate(noise: NoiseModel, factor: float, test: str | None = None) -> NoiseModel:
    """The same noise model with its innovation standard deviation scaled by ``factor``:
    for every test (``test`` None), or for the ``"mean"`` or the ``"variance"`` test alone
    (the other keeps its inflation)."""
    from dataclasses import replace

    if test == "variance":
        return replace(noise, variance_inflation=float(factor))
    if test not in (None, "mean"):
        raise ValueError(f"inflate: test must be None, 'mean' or 'variance', got {test!r}")
    keep = None  # all tests: one inflation
    if test == "mean":  # the variance test keeps the inflation it has
        keep = noise.inflation if noise.variance_inflation is None else noise.variance_inflation
    return replace(noise, sigma_e_deg=noise.sigma_e_deg * factor / noise.inflation,
                   inflation=float(factor), variance_inflation=keep)
