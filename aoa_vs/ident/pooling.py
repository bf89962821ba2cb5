"""Phase (b): functional pooling (paper section 3.2, eqs. 6-20).

Each parameter becomes a polynomial of the scheduling signals (eq. 7), so the regressor vector
becomes ``omega[t] = p[t] kron ell[t]`` (eq. 8) and one coefficient vector ``a`` serves every
flight (eqs. 13-18). The pooled least-squares problem is never formed: each flight contributes
the triangular factor of a QR of ``[Omega_k | y_k]`` (computable where the flight is, memory
independent of its length) and the blocks are combined by a second QR (TSQR). The solve is a
rank-revealing one (SVD of the combined factor): dependent columns are named and get the
minimum-norm solution instead of wild coefficients. Weighting the blocks by ``1/sigma_k`` gives
the weighted estimator that the per-flight variances of eq. (14) call for.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .frols import compress


def basis_names(scheduling: Mapping[str, int]) -> list[str]:
    """Names of the entries of ``ell`` (eq. 10): ``1``, ``ax_g``, ``tas_kt``, ``tas_kt^2``, ..."""
    out = ["1"]
    for name, order in scheduling.items():
        out += [name if j == 1 else f"{name}^{j}" for j in range(1, order + 1)]
    return out


def basis_matrix(scaled: Mapping[str, np.ndarray], scheduling: Mapping[str, int], n: int
                 ) -> np.ndarray:
    """``ell[t]`` for ``n`` samples (n, n_basis), from the scaled scheduling signals (eq. 10)."""
    cols = [np.ones(n)]
    for name, order in scheduling.items():
        x = scaled[name]
        cols += [x**j for j in range(1, order + 1)]
    return np.column_stack(cols)


def kron_rows(p: np.ndarray, ell: np.ndarray) -> np.ndarray:
    """Row-wise Kronecker product ``omega[t] = p[t] kron ell[t]`` (eq. 8), term-major.

    (The fit never forms it on its own: :func:`.kernel.flight_block` writes it into the work
    array it factors.)
    """
    return (p[:, :, None] * ell[:, None, :]).reshape(p.shape[0], -1)


@dataclass(frozen=True)
class PooledFit:
    """Result of a pooled solve (scaled units)."""

    coef: np.ndarray  # (n_columns,)
    rss: np.ndarray  # per flight residual sum of squares
    rank: int
    dependent: list[int]  # columns found linearly dependent (pivoted QR order)
    singular_values: np.ndarray


def within_flight(block: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split one flight's factor of ``[1 | Omega_k | y_k]`` (constant column first).

    Returns the factor of the flight-demeaned ``[Omega_k | y_k]`` (the within transformation of
    multi-run estimation: a per-flight offset column eliminated, Frisch-Waugh-Lovell) and the
    column means ``[1, mean(Omega_k), mean(y_k)]``. Both come from the QR factor at no cost: its
    first row is ``sqrt(n_k)`` times the means, and the rest of it is the factor of the columns
    orthogonalised against the constant.
    """
    head = block[0]
    return block[1:, 1:], head / head[0]


def flight_offsets(means: Sequence[np.ndarray], coef: np.ndarray) -> np.ndarray:
    """Each flight's own offset given the other coefficients: ``mean(y_k) - mean(Omega_k) a``."""
    return np.array([m[-1] - m[1:-1] @ coef for m in means])


def combine(blocks: Sequence[np.ndarray], weights: Sequence[float] | None = None) -> np.ndarray:
    """Triangular factor of the stacked (optionally weighted) blocks: the pooled eq. (18)."""
    if weights is None:
        stacked = np.vstack(blocks)
    else:
        stacked = np.vstack([b * w for b, w in zip(blocks, weights, strict=True)])
    return compress(stacked[:, :-1], stacked[:, -1])


def solve_triangular_ls(r: np.ndarray, rank_tol: float) -> tuple[np.ndarray, int, list[int],
                                                                    np.ndarray]:
    """Least-squares solution from the factor of ``[Omega | y]``; rank-revealing.

    Returns ``(coef, rank, dependent_columns, singular_values)``. Full rank: back-substitution.
    Rank-deficient: minimum-norm solution of the truncated SVD, and the dependent columns named
    by a column-pivoted QR (those pivoted last).
    """
    n = r.shape[1] - 1
    r11, z = r[:n, :n], r[:n, n]
    s = np.linalg.svd(r11, compute_uv=False)
    smax = s[0] if s.size and s[0] > 0 else 1.0
    rank = int(np.sum(s > rank_tol * smax))
    if rank == n:
        return np.linalg.solve(r11, z), n, [], s  # triangular: LU without row exchanges
    u, s_full, vt = np.linalg.svd(r11)
    inv = np.where(s_full > rank_tol * smax, 1.0 / np.where(s_full > 0, s_full, 1.0), 0.0)
    coef = vt.T @ (inv * (u.T @ z))
    return coef, rank, sorted(int(c) for c in pivot_order(r11)[rank:]), s


def pivot_order(a: np.ndarray) -> np.ndarray:
    """Column order of a QR with column pivoting (Businger-Golub, as LAPACK ``geqp2``).

    At each step the column of largest remaining norm comes next (the first of equals), the
    norms downdated and recomputed when cancellation sets in, as LAPACK does, so that the
    same columns come last. Only the order is returned: it names the dependent columns of a
    rank-deficient fit (those pivoted last). ``n`` vector steps for ``n`` columns (numpy has no
    pivoted QR, and importing SciPy's costs more than the whole pooled solve).
    """
    w = np.array(a, dtype=np.float64, order="F")
    m, n = w.shape
    piv = np.arange(n)
    vn1 = np.linalg.norm(w, axis=0)
    vn2 = vn1.copy()
    tol3z = np.sqrt(np.finfo(np.float64).eps)
    for i in range(min(m, n)):
        j = i + int(np.argmax(vn1[i:]))
        if j != i:
            w[:, [i, j]] = w[:, [j, i]]
            piv[[i, j]] = piv[[j, i]]
            vn1[j], vn2[j] = vn1[i], vn2[i]
        x = w[i:, i]
        norm = float(np.linalg.norm(x))
        if norm != 0.0:  # Householder reflector of column i applied to the rest (larfg, larf)
            beta = -norm if x[0] >= 0 else norm
            v = x / (x[0] - beta)
            v[0] = 1.0
            tau = (beta - x[0]) / beta
            rest = w[i:, i + 1:]
            rest -= np.outer(tau * v, v @ rest)
            w[i, i] = beta
            w[i + 1:, i] = 0.0
        js = np.arange(i + 1, n)
        live = vn1[js] != 0.0
        js = js[live]
        temp = np.maximum(0.0, 1.0 - (np.abs(w[i, js]) / vn1[js]) ** 2)
        temp2 = temp * (vn1[js] / vn2[js]) ** 2
        again = temp2 <= tol3z
        vn1[js[~again]] *= np.sqrt(temp[~again])
        if again.any():
            fresh = np.linalg.norm(w[i + 1:, js[again]], axis=0)
            vn1[js[again]] = fresh
            vn2[js[again]] = fresh
    return piv


def block_rss(blocks: Sequence[np.ndarray], coef: np.ndarray, cols: np.ndarray | None = None
              ) -> np.ndarray:
    """Residual sum of squares of each flight for ``coef`` (on column subset ``cols``)."""
    out = np.empty(len(blocks))
    for k, b in enumerate(blocks):
        x = b[:, :-1] if cols is None else b[:, cols]
        e = x @ coef - b[:, -1]
        out[k] = e @ e
    return out


def pooled_fit(
    blocks: Sequence[np.ndarray],
    n_rows: Sequence[int],
    *,
    estimator: str = "ols",
    rank_tol: float = 1e-9,
    cols: np.ndarray | None = None,
    max_iter: int = 10,
) -> tuple[PooledFit, np.ndarray]:
    """OLS (eq. 20 via QR) or iterated weighted LS with per-flight variances (eq. 14).

    Returns the fit and the per-flight residual variances ``sigma_k^2`` (scaled units).
    """
    if cols is not None:
        idx = np.append(cols, blocks[0].shape[1] - 1)
        blocks = [b[:, idx] for b in blocks]
    n_rows = np.asarray(n_rows, dtype=float)
    weights = None
    coef = rank = dep = s = None
    for _ in range(max_iter if estimator == "wls" else 1):
        r = combine(blocks, weights)
        new, rank, dep, s = solve_triangular_ls(r, rank_tol)
        converged = coef is not None and np.allclose(new, coef, rtol=1e-10, atol=1e-12)
        coef = new
        rss = block_rss(blocks, coef)
        sigma2 = rss / n_rows
        if converged:
            break
        floor = 1e-12 * max(float(sigma2.max()), 1e-300)
        weights = 1.0 / np.sqrt(np.maximum(sigma2, floor))
    rss = block_rss(blocks, coef)
    return PooledFit(coef, rss, rank, dep, s), rss / n_rows


def order_columns(n_terms: int, max_orders: Mapping[str, int], orders: Mapping[str, int]
                  ) -> np.ndarray:
    """Columns of the max-order ``omega`` that the scheduling ``orders`` keep."""
    keep = [True]
    for name, rmax in max_orders.items():
        keep += [j <= orders[name] for j in range(1, rmax + 1)]
    keep_arr = np.array(keep)
    return np.flatnonzero(np.tile(keep_arr, n_terms))


def choose_orders(
    blocks: Sequence[np.ndarray],
    n_rows: Sequence[int],
    n_terms: int,
    max_orders: Mapping[str, int],
    *,
    method: str = "cv",
    folds: int = 5,
    rank_tol: float = 1e-9,
    without_constant: bool = False,
) -> tuple[dict[str, int], list[dict[str, object]]]:
    """Scheduling orders from data: every order combination up to ``max_orders``.

    ``cv``: leave-flights-out cross-validation (flight ``k`` in fold ``k mod folds``), scored by
    the held-out residual sum of squares; ``bic``: pooled BIC. Returns the best orders and a table
    of every combination's score. ``without_constant``: the blocks are :func:`within_flight`
    factors (the constant column, column 0 of ``omega``, eliminated per flight).
    """
    names = list(max_orders)
    n_rows = np.asarray(n_rows, dtype=float)
    table = []
    best, best_score = None, np.inf
    fold_of = np.arange(len(blocks)) % min(folds, len(blocks))
    for combo in itertools.product(*[range(max_orders[n] + 1) for n in names]):
        orders = dict(zip(names, combo, strict=True))
        cols = order_columns(n_terms, max_orders, orders)
        if without_constant:
            cols = cols[1:] - 1
        idx = np.append(cols, blocks[0].shape[1] - 1)
        sub = [b[:, idx] for b in blocks]
        if method == "bic":
            coef, _, _, _ = solve_triangular_ls(combine(sub), rank_tol)
            rss = block_rss(sub, coef).sum()
            ntot = n_rows.sum()
            score = ntot * np.log(max(rss / ntot, 1e-300)) + cols.size * np.log(ntot)
        else:
            if len(blocks) < 2:
                raise ValueError("cross-validation of scheduling orders needs >= 2 flights")
            score = 0.0
            for f in np.unique(fold_of):
                train = [b for b, ff in zip(sub, fold_of, strict=True) if ff != f]
                test = [b for b, ff in zip(sub, fold_of, strict=True) if ff == f]
                coef, _, _, _ = solve_triangular_ls(combine(train), rank_tol)
                score += block_rss(test, coef).sum()
            score = float(score / n_rows.sum())
        table.append({"orders": orders, "score": float(score), "n_columns": int(cols.size)})
        if score < best_score:
            best, best_score = orders, score
    return best, table
