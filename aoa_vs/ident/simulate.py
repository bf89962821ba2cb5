"""Free-run simulation of polynomial NARX models, batched over flights and candidate models.

A regressor is a product of a *y-part* (lags of the model output, fed back in simulation) and a
*u-part* (measured signals only). Grouping the regressors by their y-part turns the model into

    y[t] = c_0[t] + sum_m c_m[t] * prod_{k in m} y[t-k]

where ``c_0`` (all regressors without an output lag) and the ``c_m`` (one per distinct y-part
monomial ``m``) are computed for every sample at once; only this short recursion runs sample by
sample, vectorised over the batch (flights x candidate models). With ``ny = 0`` there is no
recursion and simulation equals one-step prediction.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .candidates import Lagged, Monomial


@dataclass(frozen=True)
class TermSplit:
    """Regressors split into output lags (y-part) and measured factors (u-part).

    ``ymono[i]`` is the sorted tuple of output lags of regressor ``i`` (``()`` if it has none);
    ``umono[i]`` its monomial of measured signals (indices into the lagged-signal list).
    ``ymonos`` lists the distinct non-empty y-parts; ``group[i]`` is the index of regressor
    ``i``'s y-part in ``ymonos`` or -1.
    """

    ymono: tuple[tuple[int, ...], ...]
    umono: tuple[Monomial, ...]
    ymonos: tuple[tuple[int, ...], ...]
    group: tuple[int, ...]

    @property
    def ny(self) -> int:
        return max((max(m) for m in self.ymonos), default=0)


def split_terms(monos: Sequence[Monomial], signals: Sequence[Lagged], target: str) -> TermSplit:
    """Split each monomial into its output-lag and measured-signal factors."""
    ymono, umono = [], []
    for m in monos:
        ymono.append(tuple(sorted(signals[i][1] for i in m if signals[i][0] == target)))
        umono.append(tuple(i for i in m if signals[i][0] != target))
    ymonos = tuple(sorted({y for y in ymono if y}, key=lambda t: (len(t), t)))
    pos = {y: k for k, y in enumerate(ymonos)}
    group = tuple(pos.get(y, -1) for y in ymono)
    return TermSplit(tuple(ymono), tuple(umono), ymonos, group)


def recurse(
    c0: np.ndarray,
    cm: np.ndarray,
    ymonos: Sequence[tuple[int, ...]],
    y_init: np.ndarray,
    bound: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Run ``y[t] = c0[t] + sum_m cm[m, t] * prod_{k in ymonos[m]} y[t-k]`` for a batch.

    ``c0`` is (T, B), ``cm`` (n_m, T, B), ``y_init`` (ny, B) the outputs just before the first
    simulated sample (oldest first). Returns ``(y, first_bad)``: y is (T, B); ``first_bad[b]`` is
    the first sample where column ``b`` left ``[-bound, bound]`` or became non-finite, or -1.
    """
    t_len, batch = c0.shape
    ny = y_init.shape[0]
    if not ymonos:
        y = c0
    elif all(set(m) == {1} for m in ymonos) and \
            [len(m) for m in ymonos] == list(range(1, len(ymonos) + 1)):
        y = _recurse_powers_of_last(c0, cm, y_init[-1])
    else:
        hist = np.empty((t_len + ny, batch))
        hist[:ny] = y_init
        lags = [np.asarray(m) for m in ymonos]
        with np.errstate(over="ignore", invalid="ignore"):
            for t in range(t_len):
                r = t + ny
                v = c0[t].copy()
                for k, m in enumerate(lags):
                    prod = hist[r - m[0]]
                    for lag in m[1:]:
                        prod = prod * hist[r - lag]
                    v += cm[k, t] * prod
                hist[r] = v
        y = hist[ny:]
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(y) <= bound)
    first_bad = np.where(bad.any(axis=0), bad.argmax(axis=0), -1)
    return y, first_bad


def _recurse_powers_of_last(c0: np.ndarray, cm: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Horner form of ``y[t] = c0 + c1 y[t-1] + c2 y[t-1]^2 + ...`` (the usual n_y = 1 case)."""
    t_len, batch = c0.shape
    y = np.empty((t_len, batch))
    prev = y0.astype(np.float64, copy=True)
    acc = np.empty(batch)
    top = cm.shape[0] - 1
    with np.errstate(over="ignore", invalid="ignore"):
        for t in range(t_len):
            np.multiply(cm[top, t], prev, out=acc)
            for k in range(top - 1, -1, -1):
                acc += cm[k, t]
                acc *= prev
            np.add(acc, c0[t], out=y[t])
            prev = y[t]
    return y


class CandidateSimulator:
    """NMSE (eq. 5, %) of the free-run simulation of many candidate models on structure flights.

    Called by SDC (eq. 3) at every selection step with, per flight, the parameters of the
    selected terms plus one candidate (``theta_chosen`` (M, s, n), ``theta_new`` (M, n)). Uses
    the sparsity of that set: the ``c`` series are products of the few selected columns, plus
    one column per candidate; all (flight, candidate) pairs run as one batch.

    ``kept`` holds per flight ``(P, y, y_history)``: all candidate columns (measured signals),
    the scaled target rows and the outputs just before the first row.
    """

    def __init__(self, kept, monos: Sequence[Monomial], split: TermSplit, bound: float,
                 budget_bytes: float = 1.5e8):
        pos = {m: i for i, m in enumerate(monos)}
        self.kept = kept
        self.split = split
        self.ucols = np.array([pos[u] for u in split.umono])
        self.group = np.asarray(split.group)
        self.bound = bound
        self.t_max = max(len(y) for _, y, _ in kept)
        self.yy = np.array([max(float(y @ y), 1e-300) for _, y, _ in kept])
        self.budget = budget_bytes

    def __call__(self, chosen: list[int], th_c: np.ndarray, th_n: np.ndarray,
                 cand: np.ndarray) -> np.ndarray:
        n_fl, nm = len(self.kept), len(self.split.ymonos)
        out = np.empty((n_fl, cand.size))
        chosen_arr = np.asarray(chosen, dtype=int)
        chunk = max(1, int(self.budget // (8.0 * self.t_max * n_fl * (nm + 3))))
        for lo in range(0, cand.size, chunk):
            sl = slice(lo, min(lo + chunk, cand.size))
            nc = sl.stop - sl.start
            c0 = np.zeros((self.t_max, n_fl * nc))
            cm = np.zeros((nm, self.t_max, n_fl * nc))
            y0 = np.zeros((self.split.ny, n_fl * nc))
            cj = cand[sl]
            for k, (p, y, yh) in enumerate(self.kept):
                cols = slice(k * nc, (k + 1) * nc)
                n = len(y)
                for g in range(-1, nm):
                    dst = c0 if g < 0 else cm[g]
                    mine = self.group[chosen_arr] == g if chosen else np.zeros(0, bool)
                    if mine.any():
                        dst[:n, cols] = p[:, self.ucols[chosen_arr[mine]]] @ th_c[k][mine, sl]
                    new = self.group[cj] == g
                    if new.any():
                        idx = np.flatnonzero(new)
                        dst[:n, k * nc + idx] += p[:, self.ucols[cj[idx]]] * th_n[k, sl][idx]
                y0[:, cols] = yh[:, None]
            ysim, bad = recurse(c0, cm, self.split.ymonos, y0, self.bound)
            for k, (_, y, _) in enumerate(self.kept):
                cols = slice(k * nc, (k + 1) * nc)
                e = ysim[: len(y), cols]
                e -= y[:, None]
                val = 100.0 * np.einsum("tc,tc->c", e, e) / self.yy[k]
                val[bad[cols] >= 0] = np.inf
                out[k, sl] = val
        return out


def pooled_coefficient_series(
    p: np.ndarray,
    ell: np.ndarray,
    coef: np.ndarray,
    split: TermSplit,
    ucols: Sequence[int],
) -> tuple[np.ndarray, np.ndarray]:
    """``c0`` (T, 1) and ``cm`` (n_m, T, 1) of one flight for the pooled parameters of eq. (7),
    ``theta_i[t] = ell[t] . a_i``, without forming them: ``sum_i u_i theta_i = sum_j ell_j
    (U a_j)``, a product with the (n_terms, n_basis) coefficients ``coef`` instead of a
    (T, n_terms) parameter series.

    ``p`` (T, n_p) holds the measured-signal monomials; regressor ``i`` without output lag is
    the column ``ucols[i]`` of ``p``, and for one with output lags ``ucols[i]`` is its u-part
    column. ``ell`` (T, n_basis) is the scheduling basis (eq. 10).
    """
    t_len = p.shape[0]
    c0 = np.zeros((t_len, 1))
    cm = np.zeros((len(split.ymonos), t_len, 1))
    groups = np.asarray(split.group)
    cols = np.asarray(ucols)
    for g in range(-1, len(split.ymonos)):
        sel = np.flatnonzero(groups == g)
        if sel.size == 0:
            continue
        out = c0 if g < 0 else cm[g]
        c = cols[sel]
        u = p if c.size == p.shape[1] and (c == np.arange(c.size)).all() else p[:, c]
        out[:, 0] += np.einsum("tj,tj->t", u @ coef[sel], ell)
    return c0, cm
