"""Phase (a): forward orthogonal least squares with ERR (eq. 2) and SDC (eq. 3), over flights.

Each flight ``k`` is first reduced to a triangular factor ``R_k`` of its candidate matrix with
the output appended, ``[P_k | y_k]^T [P_k | y_k] = R_k^T R_k`` (:func:`.kernel.flight_block`).
Every inner product of columns within the flight is an inner product of columns of ``R_k``, so
the orthogonalisation of the candidates against the selected terms (modified Gram-Schmidt,
re-orthogonalised once) runs on the small ``R_k``'s, all flights and all candidates at once,
without squaring the condition number as normal equations would. Memory is ``M (C+1)^2``
numbers, independent of the flight length, and the reduction of a flight can run wherever the
flight is.

ERR (eq. 2) is computed per flight on the orthogonalised regressors and averaged over flights;
the parameters behind the simulation error of eqs. (4)-(5) are each flight's own least-squares
estimate (phase (a) determines the structure; pooling comes in phase (b)). ``y`` here is the
scaled target, so ERR and NMSE are shares of the target's spread about its training centre.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from .kernel import r_factor

#: Relative residual energy under which an orthogonalised candidate counts as dependent.
DEPENDENT_TOL = 1e-16

#: ``f(chosen, theta_chosen (M, s, n), theta_new (M, n), candidates (n,)) -> NMSE % (M, n)``.
NmseFunction = Callable[[list[int], np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def compress(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Square triangular factor ``R`` of ``[p | y]`` (rows padded with zeros if few samples).

    A dense matrix without known structure (:func:`.kernel.r_factor`: CholeskyQR2, Householder
    QR when ill-conditioned); flights go through :func:`.kernel.flight_block`.
    """
    a = np.empty((p.shape[0], p.shape[1] + 1))
    a[:, :-1] = p
    a[:, -1] = y
    return r_factor(a)


@dataclass(frozen=True)
class Step:
    """One row of the selection history (percentages, averaged over flights)."""

    term: str
    err_pct: float
    delta_nmse_pct: float
    criterion: float
    cumulative_err_pct: float
    nmse_pct: float

    def to_dict(self) -> dict[str, float | str]:
        return asdict(self)

    def line(self, index: int) -> str:
        """The progress line of selection step ``index`` (1-based)."""
        return (f"  {index:3d} {self.term:<40s} ERR {self.err_pct:8.4f} %  "
                f"dNMSE {self.delta_nmse_pct:8.4f} %  NMSE {self.nmse_pct:8.4f} %")


@dataclass(frozen=True)
class Selection:
    """Selected candidate indices (in selection order) and the history."""

    terms: list[int]
    history: list[Step]


class _Orthogonaliser:
    """Per-flight modified Gram-Schmidt on stacked compressed blocks (M, K, C+1)."""

    def __init__(self, blocks: Sequence[np.ndarray]):
        self.q = np.array(blocks, dtype=np.float64)  # copy; columns get residualised in place
        self.n_cand = self.q.shape[2] - 1
        self.energy0 = np.einsum("mkc,mkc->mc", self.q, self.q)
        self.yy = self.energy0[:, -1].copy()
        self.rows: list[np.ndarray] = []  # projection coefficients of every column on each w_s
        self.chosen: list[int] = []

    def scores(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per flight and candidate: residual energy qq, coefficient g and ERR (fractions)."""
        cand = self.q[:, :, : self.n_cand]
        qq = np.einsum("mkc,mkc->mc", cand, cand)
        qy = np.einsum("mkc,mk->mc", cand, self.q[:, :, -1])
        ok = qq > DEPENDENT_TOL * np.maximum(self.energy0[:, : self.n_cand], 1e-300)
        qq_safe = np.where(ok, qq, 1.0)
        g = np.where(ok, qy / qq_safe, 0.0)
        yy = np.where(self.yy > 0, self.yy, 1.0)[:, None]
        err = np.where(ok, qy * qy / (qq_safe * yy), 0.0)
        return np.where(ok, qq, 0.0), g, err

    def residual_energy(self) -> np.ndarray:
        r = self.q[:, :, -1]
        return np.einsum("mk,mk->m", r, r)

    def add(self, m: int) -> None:
        w = self.q[:, :, m].copy()
        d = np.einsum("mk,mk->m", w, w)
        live = d > DEPENDENT_TOL * np.maximum(self.energy0[:, m], 1e-300)
        w[~live] = 0.0
        d = np.where(live, d, 1.0)
        coef = np.zeros((self.q.shape[0], self.q.shape[2]))
        for _ in range(2):  # second pass = re-orthogonalisation
            c = np.einsum("mk,mkc->mc", w, self.q) / d[:, None]
            self.q -= w[:, :, None] * c[:, None, :]
            coef += c
        coef[:, m] = 1.0
        coef[~live, : self.n_cand] = 0.0
        coef[~live, m] = 1.0
        coef[~live, -1] = 0.0
        self.q[:, :, m] = 0.0
        self.rows.append(coef)
        self.chosen.append(m)

    def thetas(self, g: np.ndarray, cand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-flight LS parameters of ``chosen + [j]`` for each candidate j in ``cand``.

        Returns ``theta_chosen`` (M, s, n) and ``theta_new`` (M, n).
        """
        m_fl = self.q.shape[0]
        s = len(self.chosen)
        if s == 0:
            return np.zeros((m_fl, 0, cand.size)), g[:, cand]
        rows = np.stack(self.rows, axis=1)  # (M, s, C+1)
        a = np.triu(rows[:, :, self.chosen])  # unit upper triangular (M, s, s)
        gy = rows[:, :, -1]  # (M, s)
        rhs = gy[:, :, None] - rows[:, :, cand] * g[:, None, cand]
        return np.linalg.solve(a, rhs), g[:, cand]


def select_terms(
    blocks: Sequence[np.ndarray],
    names: Sequence[str],
    *,
    n_rows: Sequence[int],
    criterion: str = "sdc",
    alpha: float = 0.2,
    beta: float = 0.8,
    max_terms: int = 22,
    stop: str = "max_terms",
    threshold: float = 0.0,
    forced: Sequence[int] = (),
    allowed: np.ndarray | None = None,
    simulate_nmse: NmseFunction | None = None,
    feedback: np.ndarray | None = None,
    pooled_parameters: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Selection:
    """Forward selection of regressors by ERR (eq. 2) or SDC (eq. 3) averaged over flights.

    ``blocks`` are the per-flight :func:`compress` factors of ``[P_k | y_k]``; ``names`` the
    candidate names; ``forced`` candidates enter first (the constant). With ``criterion="sdc"``
    the NMSE of eqs. (4)-(5) comes from ``simulate_nmse`` (free-run simulation, needed when the
    model has output lags) or, when it is ``None``, exactly from the orthogonal decomposition
    (``ny = 0``: simulation equals one-step prediction). ``feedback`` marks the candidates with
    output lags: while none is selected, models without them are evaluated exactly as well, and
    only those with them are simulated. ``pooled_parameters``: the simulated models use one
    least-squares parameter vector for all flights (favours terms that hold across flights)
    instead of each flight's own; ERR stays per flight.
    """
    orth = _Orthogonaliser(blocks)
    pooled = _Orthogonaliser([_stack_factor(blocks)]) if pooled_parameters else None
    stacked = np.array(blocks) if pooled_parameters else None
    n_cand = orth.n_cand
    avail = np.ones(n_cand, bool) if allowed is None else np.asarray(allowed, bool).copy()
    n_rows = np.asarray(n_rows, dtype=float)
    pen = {"aic": 2.0, "bic": None}.get(stop)
    history: list[Step] = []
    nmse_now = np.full(len(blocks), 100.0)  # the empty model simulates y = 0
    ic_now = _ic(nmse_now, 0, n_rows, pen) if stop in ("aic", "bic") else math.inf
    cum = 0.0
    forced = list(forced)
    while len(orth.chosen) < min(max_terms, n_cand):
        qq, g, err = orth.scores()
        usable = avail & (qq > 0).any(axis=0)
        if forced:
            cand = np.array([forced[0]])
        else:
            cand = np.flatnonzero(usable)
        if cand.size == 0:
            break
        err_mean = 100.0 * err[:, cand].mean(axis=0)
        if criterion == "sdc" or stop in ("aic", "bic"):
            yy = np.where(orth.yy > 0, orth.yy, 1.0)[:, None]
            if pooled is None:
                rr = orth.residual_energy()[:, None]
                nmse_new = 100.0 * (rr - g[:, cand] ** 2 * qq[:, cand]) / yy  # one-step = free run
                src, gs = orth, g
            else:
                _, gs, _ = pooled.scores()
                th_c, th_n = pooled.thetas(gs, cand)
                nmse_new = 100.0 * _one_step_energy(stacked, orth.chosen, th_c[0], th_n[0],
                                                    cand) / yy
                src = pooled
            if simulate_nmse is not None:
                fb = np.ones(n_cand, bool) if feedback is None else np.asarray(feedback, bool)
                sim = cand if fb[orth.chosen].any() else cand[fb[cand]]
                if sim.size:
                    th_c, th_n = src.thetas(gs, sim)
                    m_fl = len(blocks)
                    if th_c.shape[0] != m_fl:
                        th_c = np.broadcast_to(th_c, (m_fl, *th_c.shape[1:]))
                        th_n = np.broadcast_to(th_n, (m_fl, *th_n.shape[1:]))
                    nmse_new[:, np.isin(cand, sim)] = simulate_nmse(list(orth.chosen), th_c,
                                                                    th_n, sim)
            nmse_new = np.where(np.isfinite(nmse_new), nmse_new, np.inf)
            dnmse = nmse_now.mean() - nmse_new.mean(axis=0)
        else:
            nmse_new = None
            dnmse = np.full(cand.size, np.nan)
        score = alpha * err_mean + beta * dnmse if criterion == "sdc" else err_mean
        score = np.where(np.isfinite(score), score, -np.inf)
        best = int(np.argmax(score))
        if not np.isfinite(score[best]):
            break
        if not forced:
            if stop == "threshold" and score[best] < threshold:
                break
            if stop in ("aic", "bic"):
                ic_new = _ic(nmse_new[:, best], len(orth.chosen) + 1, n_rows, pen)
                if ic_new >= ic_now:
                    break
                ic_now = ic_new
        else:
            forced.pop(0)
        m = int(cand[best])
        orth.add(m)
        if pooled is not None:
            pooled.add(m)
        avail[m] = False
        cum += float(err_mean[best])
        if nmse_new is not None:
            nmse_now = nmse_new[:, best]
            nmse_pct = float(nmse_now.mean())
        else:
            nmse_pct = float(100.0 * (orth.residual_energy() / np.where(orth.yy > 0, orth.yy, 1.0)
                                      ).mean())
        step = Step(names[m], float(err_mean[best]), float(dnmse[best]), float(score[best]), cum,
                    nmse_pct)
        history.append(step)
        if progress is not None:
            progress(step.line(len(history)))
    return Selection(list(orth.chosen), history)


def _stack_factor(blocks: Sequence[np.ndarray]) -> np.ndarray:
    """Triangular factor of all flights' blocks stacked (the pooled least-squares problem)."""
    stacked = np.vstack(blocks)
    return compress(stacked[:, :-1], stacked[:, -1])


def _one_step_energy(blocks: np.ndarray, chosen: list[int], th_c: np.ndarray, th_n: np.ndarray,
                     cand: np.ndarray) -> np.ndarray:
    """Per flight residual energy of ``chosen + [j]`` with given parameters, from the factors."""
    n_cand = blocks.shape[2] - 1
    theta = np.zeros((n_cand + 1, cand.size))
    if chosen:
        theta[chosen] = th_c
    theta[cand, np.arange(cand.size)] += th_n
    theta[-1] = -1.0
    e = blocks @ theta  # (M, K, n): R_k [theta; -1] = residual in flight k's Q basis
    return np.einsum("mkn,mkn->mn", e, e)


def _ic(nmse: np.ndarray, n_terms: int, n_rows: np.ndarray, pen: float | None) -> float:
    """Information criterion averaged over flights (AIC: pen 2, BIC: pen ln N_k)."""
    nm = np.maximum(np.asarray(nmse, dtype=float) / 100.0, 1e-300)
    p = np.log(n_rows) if pen is None else pen
    return float(np.mean(n_rows * np.log(nm) + p * n_terms))
