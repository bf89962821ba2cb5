"""The FP-NARX virtual sensor, one sample at a time (the on-board form of eqs. 4, 7, 13).

:class:`StreamingSensor` takes one input vector per sample (the data columns of
:attr:`SensorSpec.columns`, in that order) and returns an :class:`Estimate`. It holds its
state: the lags of every regressor signal in a ring buffer (the target's lags are the
sensor's own past outputs, eq. 13), nothing else; there is no look-ahead. Fed a whole flight it
gives what the batch :meth:`aoa_vs.ident.FPNARX.simulate` gives, from sample ``max_lag`` on.

Per sample:

1. the *features* (:func:`.features.feature_function`): derived signals from the input
   columns, each regressor signal scaled, the scheduling basis ``ell`` (eq. 10), their
   derivatives with respect to ``ln W`` (the weight columns) and the training-envelope flag,
   in one generated straight-line function (:mod:`.expressions`);
2. the scaled signals go into the ring buffer; during the first ``max_lag`` samples (warm-up)
   there is no estimate. A model with output feedback is started, as ``simulate`` starts it,
   from the measured target over those samples (or another column, ``initial_column``);
3. the regressors ``p_i`` are products of buffered values and the estimate is
   ``y = sum_i p_i (a_i . ell)`` (eqs. 7, 12), unscaled; with feedback it is written back
   into the buffer as the target's newest lag.

The sensitivity ``d y / d ln W`` is carried forward-mode through the same steps (the product
rule over the regressors, the derivative of ``ell``, and through the feedback), so it is
exact: it is what the in-flight calibration (:mod:`.pipeline`) needs to estimate a relative
error of the gross weight the crew entered.

Non-finite inputs (or a domain error in a derived signal) and an output beyond the model's
divergence bound restart the sensor: the sample is reported with status ``"input"`` or
``"diverged"`` and the next ``max_lag`` samples are a new warm-up.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ..errors import ModelError
from .features import feature_function
from .spec import SensorSpec, load_spec

#: Sample status: estimate available; no estimate yet (lags filling); this sample's inputs
#: were not finite (the sensor restarted); the output left the divergence bound (restarted).
OK, WARMUP, INPUT, DIVERGED = "ok", "warmup", "input", "diverged"
STATUSES = (OK, WARMUP, INPUT, DIVERGED)


class Estimate(NamedTuple):
    """One sample of the sensor's output.

    ``alpha_deg``: the FP-NARX estimate (target units; NaN unless ``status == "ok"``);
    ``dalpha_dlnw_deg``: its derivative with respect to ``ln W`` of the weight columns (NaN when
    there is no estimate, 0.0 for a model that reads no weight); ``outside_envelope``: a model
    signal lies outside the training envelope (``None`` without an envelope).
    """

    index: int
    alpha_deg: float
    dalpha_dlnw_deg: float
    status: str
    outside_envelope: bool | None = None

    @property
    def valid(self) -> bool:
        return self.status == OK


class StreamingSensor:
    """The FP-NARX virtual sensor for one input sample at a time.

    Parameters
    ----------
    spec : SensorSpec (:func:`.spec.load_spec`), or a path to a model file.
    sensitivity : compute ``d alpha / d ln W`` (when the model reads a weight column).
    initial_column : column whose value starts the output feedback during warm-up (models with
        ``n_y > 0``; default the target column, as the batch ``simulate`` does). On board give
        the best measured reference, e.g. the vane.

    ``columns`` is the order of the input vector :meth:`step` takes; :meth:`step_mapping`
    takes a mapping from column name to value.
    """

    def __init__(self, spec: SensorSpec | str, *, sensitivity: bool = True,
                 initial_column: str | None = None):
        if not isinstance(spec, SensorSpec):
            spec = load_spec(spec)
        if initial_column is not None and spec.feedback:
            spec = _with_initial_column(spec, initial_column)
        self.spec = spec
        self.columns: tuple[str, ...] = spec.columns
        self.features = feature_function(spec, sensitivity, initial_column)
        self._sens = self.features.sensitivity
        self._sched_sens = self.features.scheduling_sensitivity
        self._env = self.features.envelope
        self._fx = self.features.function
        n_sig = len(spec.regressor_signals)
        self._w = spec.max_lag + 1
        self._lag = spec.max_lag
        self._coef = np.ascontiguousarray(spec.coef)  # (n_terms, n_basis)
        self._bound = spec.bound_scaled
        self._scale_y, self._center_y = spec.target.scale, spec.target.center
        self._feedback = spec.feedback
        # one ring-buffer row per sample: the scaled signals and a constant 1.0 (the padding
        # factor of lower-degree regressors), then (sensitivity) their derivatives
        self._half = n_sig + 1
        self._stride = self._half * (2 if self._sens else 1)
        self._degree = max(spec.degree, 1)
        self._gather = _gather_tables(spec, self._w, self._half, self._stride, self._sens)
        self._n_terms = len(spec.terms)
        # A' (n_basis, n_terms) twice on the block diagonal: one product gives A' p and A' dp
        rows = 2 if self._sens else 1
        self._n_basis = self._coef.shape[1]
        self._block = np.kron(np.eye(rows), self._coef.T)
        self.reset()

    def reset(self) -> None:
        """Forget every lag: the next ``max_lag`` samples are a warm-up."""
        self._h = np.zeros(self._w * self._stride)
        self._pos = -1  # ring row of the newest sample
        self._n = 0  # samples since the (re)start
        self._index = -1

    @property
    def n_inputs(self) -> int:
        return len(self.columns)

    def step(self, x: Sequence[float]) -> Estimate:
        """One sample: ``x[k]`` is the value of ``columns[k]``."""
        self._index += 1
        f = self._fx(x)
        if f is None:
            self._restart()
            return Estimate(self._index, math.nan, math.nan, INPUT, None)
        outside = f[2] if self._env else None
        pos = self._pos + 1
        if pos == self._w:
            pos = 0
        self._pos = pos
        lo = pos * self._stride
        self._h[lo:lo + self._stride] = f[0]
        self._n += 1
        if self._n <= self._lag:
            if self._feedback and not math.isfinite(f[0][0]):  # no initial condition
                self._restart()
                return Estimate(self._index, math.nan, math.nan, INPUT, None)
            return Estimate(self._index, math.nan, math.nan, WARMUP, outside)
        # y = sum_i p_i (a_i . ell) (eqs. 7, 12) summed as ell . (A' p): one gather of the
        # regressors (and their derivatives) from the ring buffer, one small matrix product,
        # the basis in plain floats (no per-sample arrays beyond these two). The batch sums
        # over the regressors in its own order too (einsum); they agree to ~1e-14 deg.
        g = self._h.take(self._gather[pos])
        if self._degree > 1:
            g = self._products(g)
        m = self._block.dot(g).tolist()  # A' p, then A' dp
        ell = f[1][0]
        nb = self._n_basis
        y = 0.0
        for a, e in zip(m[:nb], ell, strict=True):
            y += a * e
        if not abs(y) <= self._bound:
            self._restart()
            return Estimate(self._index, math.nan, math.nan, DIVERGED, outside)
        dy = 0.0
        if self._sens:  # d y = ell . (A' dp) + dell . (A' p)
            for a, e in zip(m[nb:], ell, strict=True):
                dy += a * e
            if self._sched_sens:
                for a, e in zip(m[:nb], f[1][1], strict=True):
                    dy += a * e
        if self._feedback:  # the target's newest lag is the sensor's own output (eq. 13)
            self._h[lo] = y
            if self._sens:
                self._h[lo + self._half] = dy
        return Estimate(self._index, y * self._scale_y + self._center_y, dy * self._scale_y,
                        OK, outside)

    def _products(self, g: np.ndarray) -> np.ndarray:
        """Regressors of several factors and (sensitivity) their derivatives by the product
        rule, one after the other."""
        deg, n = self._degree, self._n_terms * self._degree
        f = g[:n]
        p = f[0::deg] * f[1::deg]
        for s in range(2, deg):
            p *= f[s::deg]
        if not self._sens:
            return p
        d = g[n:]
        dp = np.zeros(self._n_terms)
        for s in range(deg):
            t = d[s::deg].copy()
            for o in range(deg):
                if o != s:
                    t *= f[o::deg]
            dp += t
        return np.concatenate([p, dp])

    def step_mapping(self, sample: Mapping[str, float]) -> Estimate:
        """One sample given as ``{column: value}`` (other keys ignored)."""
        try:
            return self.step([sample[c] for c in self.columns])
        except KeyError as exc:
            raise ModelError(f"sample lacks the model's input column {exc.args[0]!r}") from None

    def run(self, table: Mapping[str, Sequence[float]]) -> dict[str, np.ndarray]:
        """Feed a whole recorded flight (column -> array), from a fresh state; returns arrays
        ``alpha_deg``, ``dalpha_dlnw_deg``, ``status`` and ``outside_envelope``, one per
        sample (the estimate is NaN during warm-up: the batch ``simulate`` starts at
        ``max_lag``)."""
        try:
            cols = [np.asarray(table[c], dtype=np.float64) for c in self.columns]
        except KeyError as exc:
            raise ModelError(f"flight lacks the model's input column {exc.args[0]!r}") from None
        self.reset()
        n = len(cols[0]) if cols else 0
        alpha, dalpha = np.empty(n), np.empty(n)
        status = np.empty(n, dtype=object)
        outside = np.zeros(n, dtype=bool)
        rows = np.column_stack(cols).tolist() if cols else [[]] * n
        step = self.step
        for i, row in enumerate(rows):
            e = step(row)
            alpha[i], dalpha[i], status[i] = e.alpha_deg, e.dalpha_dlnw_deg, e.status
            outside[i] = bool(e.outside_envelope)
        return {"alpha_deg": alpha, "dalpha_dlnw_deg": dalpha, "status": status,
                "outside_envelope": outside}

    # ------------------------------------------------------------------ internals
    def _restart(self) -> None:
        index = self._index
        self.reset()
        self._index = index


def _gather_tables(spec: SensorSpec, window: int, half: int, stride: int, sens: bool
                   ) -> list[np.ndarray]:
    """Per ring position of the newest sample: the buffer indices of every regressor's
    factors (``degree`` slots per regressor, padded with the constant 1.0), then the same for
    their derivatives."""
    slot = {s.name: k for k, s in enumerate(spec.regressor_signals)}
    degree = max(spec.degree, 1)
    out = []
    for pos in range(window):
        idx = []
        for mono in spec.monomials:
            fac = [((pos - spec.lagged[i][1]) % window) * stride + slot[spec.lagged[i][0]]
                   for i in mono]
            idx += fac + [pos * stride + half - 1] * (degree - len(mono))
        if sens:
            idx += [i + half for i in idx]
        out.append(np.array(idx, dtype=np.intp))
    return out


def _with_initial_column(spec: SensorSpec, column: str) -> SensorSpec:
    """The spec with ``column`` in place of the target among the inputs (warm-up source)."""
    cols = tuple(c for c in spec.columns if c != spec.target.name)
    if column not in cols:
        cols = cols + (column,)
    return dataclasses.replace(spec, columns=cols)


__all__ = ["DIVERGED", "Estimate", "INPUT", "OK", "STATUSES", "StreamingSensor", "WARMUP"]
