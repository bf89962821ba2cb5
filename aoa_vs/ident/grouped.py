"""FP-aware structure selection: each candidate term scored together with its scheduling basis.

The paper determines the structure first (phase (a), parameters constant within each flight)
and pools afterwards (phase (b), eqs. 6-20). When the parameters really depend on the
scheduling signals, phase (a) explains that dependence with stand-in interaction terms (e.g.
``az_g[t-1]*tas_kt[t]``), which pooling then multiplies by the basis again. Here the candidate
is the whole pooled block ``p_i kron ell`` of eq. (8) (``n_basis`` columns) and every score is
the one of the FP-NARX model itself: one coefficient vector for all structure flights (eq. 18).

Greedy forward selection over blocks on the stacked per-flight factors ``B_k`` of
``[P_k kron ell_k | y_k]`` (their stack has the Gram matrix of eq. 18; a row slice is one
flight). At each step every remaining block's columns are orthogonalised against the chosen
columns (modified Gram-Schmidt, twice), and for block ``i`` with orthogonalised columns
``W_i`` and pooled least-squares coefficients ``x_i`` (a minimum-norm solve of the block's
small Gram matrix, so a block partly dependent on the chosen ones counts only its new
directions ``k_i``):

- ``ERR_i`` (eq. 2 for a block, averaged over flights): ``mean_k ||W_ik x_i||^2 / ||y_k||^2``;
- ``delta(NMSE)_i`` (eqs. 3-5): the drop of the flight-averaged NMSE of the pooled model when
  the block is added. With ``ny = 0`` simulation equals one-step prediction, so this is exact;
  output lags would need a pooled free-run simulation per candidate and are refused for
  ``fp-sdc`` (``fp-err`` has no simulation term and takes them).

``fp-err`` ranks by ``ERR_i``, ``fp-sdc`` by ``alpha ERR_i + beta delta(NMSE)_i`` (eq. 3). A block
that adds no direction (``k_i = 0``) is never taken. The stop: ``stop = "bic"`` (recommended) or
``"aic"`` on the pooled fit of the grouped blocks, ``IC = N ln(RSS / N) + pen * k`` with ``N``
the rows of all structure flights, ``RSS`` their pooled residual energy, ``k`` the independent
columns chosen and ``pen = ln N`` (BIC) or 2 (AIC): a block is taken only if it lowers IC, i.e.
if its ``k_i`` columns buy more than ``pen`` each in ``N ln RSS``; then a backward pass drops,
one at a time, any chosen block whose removal lowers IC (a block taken early that later ones
made redundant). ``max_terms`` and ``threshold`` work as for ``sdc`` (no backward pass).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .frols import Selection, Step

#: Share of a column's energy below which it is a combination of the chosen columns.
DEPENDENT_TOL = 1e-10


def select_blocks(
    blocks: Sequence[np.ndarray],
    names: Sequence[str],
    n_basis: int,
    *,
    n_rows: Sequence[int],
    criterion: str = "fp-sdc",
    alpha: float = 0.2,
    beta: float = 0.8,
    max_terms: int = 22,
    stop: str = "bic",
    threshold: float = 0.0,
    forced: Sequence[int] = (),
    allowed: np.ndarray | None = None,
    progress: Callable[[str], None] | None = None,
) -> Selection:
    """Forward selection of candidate terms by the FP-aware ERR/SDC of their pooled blocks.

    ``blocks`` are per-flight factors of ``[P_k kron ell_k | y_k]`` (term-major: term ``i``
    owns columns ``i * n_basis .. i * n_basis + n_basis - 1``, the target is last), ``names``
    the candidate terms, ``forced`` terms enter first (the constant).
    """
    m_fl = len(blocks)
    k_rows = blocks[0].shape[0]
    s0 = np.vstack(blocks)  # (M K, C + 1): pooled problem, flight k = rows k K .. (k+1) K
    s = s0.copy()  # columns residualised in place as blocks are chosen
    n_cols = s.shape[1] - 1
    n_terms = n_cols // n_basis
    energy0 = np.einsum("rc,rc->c", s, s)
    yy_k = np.maximum(_per_flight(s[:, -1] ** 2, m_fl, k_rows), 1e-300)
    n_tot = float(np.sum(n_rows))
    pen = {"aic": 2.0, "bic": math.log(n_tot)}.get(stop)
    avail = np.ones(n_terms, bool) if allowed is None else np.asarray(allowed, bool).copy()
    forced = list(forced)
    forced_in = list(forced)
    chosen: list[int] = []
    k_total = 0
    history: list[Step] = []
    cum = 0.0
    nmse_now = 100.0 * _per_flight(s[:, -1] ** 2, m_fl, k_rows) / yy_k
    rss_now = float(s[:, -1] @ s[:, -1])
    ic_now = n_tot * math.log(max(rss_now / n_tot, 1e-300)) if pen is not None else math.inf
    while len(chosen) < min(max_terms, n_terms):
        w = s[:, :n_cols].reshape(-1, n_terms, n_basis)
        r = s[:, -1]
        gram = np.einsum("rgi,rgj->gij", w, w)
        b = np.einsum("rgi,r->gi", w, r)
        x, k_new = _min_norm(gram, b, energy0[:n_cols].reshape(n_terms, n_basis))
        usable = avail & (k_new > 0)
        cand = np.array(forced[:1]) if forced else np.flatnonzero(usable)
        if cand.size == 0:
            break
        fit = np.einsum("rgi,gi->rg", w[:, cand], x[cand])  # W_i x_i, every row and candidate
        err = 100.0 * (_per_flight(fit**2, m_fl, k_rows) / yy_k[:, None]).mean(axis=0)
        resid = r[:, None] - fit
        nmse_new = 100.0 * _per_flight(resid**2, m_fl, k_rows) / yy_k[:, None]
        dnmse = nmse_now.mean() - nmse_new.mean(axis=0)
        score = alpha * err + beta * dnmse if criterion == "fp-sdc" else err
        best = int(np.argmax(score))
        term = int(cand[best])
        rss_new = float(resid[:, best] @ resid[:, best])
        if not forced:
            if stop == "threshold" and score[best] < threshold:
                break
            if pen is not None:
                ic_new = n_tot * math.log(max(rss_new / n_tot, 1e-300)) \
                    + pen * (k_total + int(k_new[term]))
                if ic_new >= ic_now:
                    break
                ic_now = ic_new
        else:
            forced.pop(0)
        _orthogonalise(s, range(term * n_basis, (term + 1) * n_basis), energy0)
        chosen.append(term)
        k_total += int(k_new[term])
        avail[term] = False
        nmse_now = nmse_new[:, best]
        cum += float(err[best])
        step = Step(names[term], float(err[best]), float(dnmse[best]), float(score[best]), cum,
                    float(nmse_now.mean()))
        history.append(step)
        if progress is not None:
            progress(f"{step.line(len(history))}  +{int(k_new[term])} col")
    if pen is not None and len(chosen) > 1:
        _prune(s0, chosen, history, n_basis, len(forced_in), n_tot, pen, m_fl, k_rows, yy_k,
               names, progress)
    return Selection(chosen, history)


def _prune(s0: np.ndarray, chosen: list[int], history: list[Step], n_basis: int, n_forced: int,
           n_tot: float, pen: float, m_fl: int, k_rows: int, yy_k: np.ndarray,
           names: Sequence[str], progress: Callable[[str], None] | None) -> None:
    """Backward pass of the IC stop: drop the chosen block whose removal lowers IC most, until
    none does (a block taken early that later ones made redundant). Removals are history rows
    ``-term`` (criterion: the IC drop; NMSE after the removal)."""
    def cols_of(terms: Sequence[int]) -> np.ndarray:
        return np.concatenate([np.arange(t * n_basis, (t + 1) * n_basis) for t in terms])

    def fit(terms: Sequence[int], r: np.ndarray, index: dict[int, int]
            ) -> tuple[float, int, np.ndarray]:
        sub = r[:, [index[c] for c in cols_of(terms)]]
        u, sv, vt = np.linalg.svd(sub, full_matrices=False)
        live = sv > np.sqrt(DEPENDENT_TOL) * max(float(sv[0]) if sv.size else 0.0, 1e-300)
        coef = vt[live].T @ ((u[:, live].T @ r[:, -1]) / sv[live])
        e = r[:, -1] - sub @ coef
        return float(e @ e), int(live.sum()), coef

    cols = cols_of(chosen)
    a = np.column_stack([s0[:, cols], s0[:, -1]])
    norms = np.maximum(np.linalg.norm(a, axis=0), 1e-300)
    r = np.linalg.qr(a / norms, mode="r") * norms  # column scaling: rank by relative size
    index = {int(c): i for i, c in enumerate(cols)}
    rss, k, _ = fit(chosen, r, index)
    ic = n_tot * math.log(max(rss / n_tot, 1e-300)) + pen * k
    while len(chosen) > max(n_forced, 1):
        trials = []
        for t in chosen[n_forced:]:
            rest = [c for c in chosen if c != t]
            rss_t, k_t, _ = fit(rest, r, index)
            trials.append((n_tot * math.log(max(rss_t / n_tot, 1e-300)) + pen * k_t, t))
        ic_t, t = min(trials)
        if ic_t >= ic:
            break
        chosen.remove(t)
        _, _, coef = fit(chosen, r, index)
        e = s0[:, -1] - s0[:, cols_of(chosen)] @ coef
        nmse = float((100.0 * _per_flight(e**2, m_fl, k_rows) / yy_k).mean())
        history.append(Step(f"-{names[t]}", 0.0, history[-1].nmse_pct - nmse, ic - ic_t,
                            history[-1].cumulative_err_pct, nmse))
        if progress is not None:
            progress(f"      pruned {names[t]} (IC {ic:.1f} -> {ic_t:.1f})")
        ic = ic_t


def _per_flight(v: np.ndarray, m_fl: int, k_rows: int) -> np.ndarray:
    """Sum of row quantities ``v`` (rows, ...) within each flight's rows -> (M, ...)."""
    return v.reshape(m_fl, k_rows, *v.shape[1:]).sum(axis=1)


def _min_norm(gram: np.ndarray, b: np.ndarray, energy0: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-norm ``x_i = G_i^+ b_i`` of every block and its number of new directions.

    A direction counts when its eigenvalue of ``G_i`` exceeds ``DEPENDENT_TOL`` times the
    largest original energy of the block's columns (what the chosen columns left of them).
    """
    lam, vec = np.linalg.eigh(gram)
    floor = DEPENDENT_TOL * np.maximum(energy0.max(axis=1), 1e-300)
    live = lam > floor[:, None]
    inv = np.where(live, 1.0 / np.where(live, lam, 1.0), 0.0)
    x = np.einsum("gij,gj,gkj,gk->gi", vec, inv, vec, b)
    return x, live.sum(axis=1)


def _orthogonalise(s: np.ndarray, cols: Sequence[int] | range, energy0: np.ndarray) -> None:
    """Make every column of ``s`` orthogonal to the new block ``cols`` (in place), the block's
    own columns become zero; its directions already spanned by the chosen ones are skipped."""
    cols = list(cols)
    w = s[:, cols]
    lam, vec = np.linalg.eigh(w.T @ w)
    live = lam > DEPENDENT_TOL * max(float(energy0[cols].max()), 1e-300)
    if live.any():
        q, _ = np.linalg.qr(w @ vec[:, live])
        for _ in range(2):  # second pass = re-orthogonalisation
            s -= q @ (q.T @ s)
    s[:, cols] = 0.0
