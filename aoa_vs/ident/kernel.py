"""The block kernel: one flight's triangular factor of ``[Omega_k | y_k]`` (eqs. 8, 17).

Both phases reduce each flight to a small factor ``B_k`` with ``B_k^T B_k = [X_k | y_k]^T
[X_k | y_k]``: phase (a) with ``X_k = P_k`` (the candidate monomials), phase (b) with
``X_k = Omega_k = P_k kron ell_k`` (eq. 8, row by row). Every later step (FROLS, the pooled
solve, cross-validation of orders) works on these factors only.

The factor is computed by CholeskyQR2 (Gram matrix, Cholesky, once more on ``X R^-1``): all
matrix-matrix work at BLAS speed, as accurate as Householder QR up to condition numbers ~1e7.
It needs a matrix of full column rank, and the Kronecker structure rarely gives one: with a
scheduling signal that is also a regressor (``tas_kt[t]`` and ``tas_kt`` in ``ell``) columns
such as ``ax_g[t] x tas_kt`` and ``ax_g[t]*tas_kt[t] x 1`` are affine images of each other,
and in a flight where a signal is constant (a fixed stabilizer) its lags are exact twins. These
dependencies are known before any number is computed: each column is a polynomial in the
lagged signals and the scheduling signals, so the kernel expands every column in monomials,
keeps the columns whose coefficient vectors are independent (in column order) and writes the
others as exact combinations ``X = X_S T``. It factors ``[X_S | y]`` alone and returns
``R_S [T | e_y]``. Householder QR remains only for data that are numerically, not structurally,
ill-conditioned (or flights with fewer than 4 rows per column).
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .candidates import Monomial

#: CholeskyQR loses digits beyond this ratio of the first factor's diagonal (condition ~1e7).
CHOLQR_DIAG_RATIO = 1e-7
#: A column whose coefficient vector keeps less than this share of its norm after projection
#: on the kept columns is a combination of them.
STRUCTURE_TOL = 1e-9


# --------------------------------------------------------------------------- dense factor
def r_factor(a: np.ndarray, cols: np.ndarray | None = None) -> np.ndarray:
    """Square triangular ``R`` with ``R^T R = A_c^T A_c`` for ``A_c = a[:, cols]``.

    CholeskyQR2 on the Gram matrix of all of ``a`` (the kept columns' Gram is a sub-block, so
    no column subset is ever copied); Householder QR when the first Cholesky factor reveals a
    condition number beyond ~1e7 or the block is short (rows padded with zeros).
    """
    k = a.shape[1] if cols is None else len(cols)
    if a.shape[0] >= 4 * k:
        r = _cholesky_qr2(a, cols)
        if r is not None:
            return r
    sub = a if cols is None else a[:, cols]
    r = np.linalg.qr(sub, mode="r")
    if r.shape[0] < k:
        r = np.vstack([r, np.zeros((k - r.shape[0], k))])
    return r


def _cholesky_qr2(a: np.ndarray, cols: np.ndarray | None) -> np.ndarray | None:
    gram = a.T @ a  # BLAS syrk
    if cols is not None:
        gram = gram[np.ix_(cols, cols)]
    r1 = _upper_cholesky(gram)
    if r1 is None:
        return None
    d = np.abs(np.diag(r1))
    if not np.all(np.isfinite(d)) or d.min() <= CHOLQR_DIAG_RATIO * d.max():
        return None  # condition ~> 1e7: CholeskyQR would lose digits
    w = np.linalg.inv(r1)  # upper triangular, exact zeros below the diagonal
    if cols is not None:
        full = np.zeros((a.shape[1], len(cols)))
        full[cols] = w
        w = full
    q1 = a @ w  # = A_c R1^-1 (numpy has no trsm; the inverse of a well-conditioned R1 is
    # as good here: the second pass restores orthogonality), orthonormal to ~1e-2
    r2 = _upper_cholesky(q1.T @ q1)
    if r2 is None:  # pragma: no cover - q1 is well conditioned here
        return None
    return r2 @ r1


def _upper_cholesky(gram: np.ndarray) -> np.ndarray | None:
    try:
        return np.linalg.cholesky(gram).T
    except np.linalg.LinAlgError:
        return None


# --------------------------------------------------------------------------- structure
@dataclass(frozen=True)
class Schedule:
    """The scheduling basis ``ell`` (eq. 10) as polynomials of known variables.

    ``orders[q]`` is the order ``r_q`` of scheduling signal ``q``. ``affine[q]`` is ``(j, a, b)``
    when that signal is also the lagged regressor signal ``j`` at lag 0, so that its scaled
    value is ``a phi_j + b`` exactly; ``None`` when it is a variable of its own.
    """

    orders: tuple[int, ...]
    affine: tuple[tuple[int, float, float] | None, ...]

    @property
    def n_basis(self) -> int:
        return 1 + sum(self.orders)


NO_SCHEDULE = Schedule((), ())

Poly = dict[tuple[int, ...], float]


def _mul(p: Poly, q: Poly) -> Poly:
    out: Poly = {}
    for m1, c1 in p.items():
        for m2, c2 in q.items():
            m = tuple(sorted(m1 + m2))
            out[m] = out.get(m, 0.0) + c1 * c2
    return out


@dataclass(frozen=True)
class Structure:
    """Which columns of ``X`` a flight's factor computes (``keep``) and ``X = X_keep T``."""

    keep: np.ndarray  # column indices, increasing
    t: np.ndarray | None  # (len(keep), n_columns), None when every column is kept

    @property
    def full(self) -> bool:
        return self.t is None


def structure(monos: Sequence[Monomial], n_signals: int, schedule: Schedule,
              constants: Mapping[int, float] | None = None,
              twins: Mapping[int, int] | None = None) -> Structure:
    """Independent columns of ``P kron ell`` and the map of the others (module docstring).

    Variables ``0..n_signals-1`` are the lagged signals, ``n_signals + q`` the scheduling
    signals that are not regressors. ``constants`` (variable -> value) and ``twins``
    (variable -> the variable it equals) are one flight's exact data relations.
    """
    key = (tuple(monos), n_signals, schedule, tuple(sorted((constants or {}).items())),
           tuple(sorted((twins or {}).items())))
    return _structure(*key)


@functools.lru_cache(maxsize=64)
def _structure(monos: tuple[Monomial, ...], n_signals: int, schedule: Schedule,
               constants: tuple[tuple[int, float], ...], twins: tuple[tuple[int, int], ...]
               ) -> Structure:
    const, twin = dict(constants), dict(twins)

    def var(v: int) -> Poly:
        if v in const:
            return {(): const[v]}
        return {(twin.get(v, v),): 1.0}

    basis: list[Poly] = [{(): 1.0}]
    for q, order in enumerate(schedule.orders):
        aff = schedule.affine[q]
        if aff is None:
            s = var(n_signals + q)
        else:
            j, a, b = aff
            s = {m: a * c for m, c in var(j).items()}
            s[()] = s.get((), 0.0) + b
        power: Poly = {(): 1.0}
        for _ in range(order):
            power = _mul(power, s)
            basis.append(power)
    columns = []
    for mono in monos:
        p: Poly = {(): 1.0}
        for v in mono:
            p = _mul(p, var(v))
        columns += [_mul(p, b) for b in basis]
    index: dict[tuple[int, ...], int] = {}
    for col in columns:
        for m in col:
            index.setdefault(m, len(index))
    coef = np.zeros((len(index), len(columns)))
    for c, col in enumerate(columns):
        for m, v in col.items():
            coef[index[m], c] = v
    keep = _independent_columns(coef)
    if len(keep) == len(columns):
        return Structure(np.arange(len(columns)), None)
    t, *_ = np.linalg.lstsq(coef[:, keep], coef, rcond=None)
    t[:, keep] = np.eye(len(keep))  # kept columns map to themselves exactly
    t[np.abs(t) < 1e-13 * max(1.0, float(np.abs(t).max()))] = 0.0
    return Structure(np.asarray(keep), t)


def _independent_columns(coef: np.ndarray) -> list[int]:
    """Columns (in order) not in the span of the earlier kept ones (Gram-Schmidt, twice)."""
    basis = np.zeros((coef.shape[0], coef.shape[1]))
    keep: list[int] = []
    for c in range(coef.shape[1]):
        v = coef[:, c].copy()
        norm = float(np.linalg.norm(v))
        if norm == 0.0:
            continue
        q = basis[:, : len(keep)]
        for _ in range(2):
            v -= q @ (q.T @ v)
        rest = float(np.linalg.norm(v))
        if rest > STRUCTURE_TOL * norm:
            basis[:, len(keep)] = v / rest
            keep.append(c)
    return keep


def data_relations(phi: np.ndarray, free: np.ndarray | None = None
                   ) -> tuple[dict[int, float], dict[int, int]]:
    """A flight's exact relations: constant variables and variables equal to an earlier one.

    ``phi`` holds the lagged signals as columns, ``free`` the scheduling signals that are not
    regressors (variables ``phi.shape[1] + q``).
    """
    cols = phi if free is None or free.shape[1] == 0 else np.column_stack([phi, free])
    if cols.shape[0] == 0:
        return {}, {}
    lo, hi = cols.min(axis=0), cols.max(axis=0)
    constants = {int(v): float(lo[v]) for v in np.flatnonzero(lo == hi)}
    twins: dict[int, int] = {}
    seen: dict[bytes, int] = {}
    for v in range(cols.shape[1]):
        if v in constants:
            continue
        key = np.ascontiguousarray(cols[:, v]).tobytes()
        if key in seen:
            twins[v] = seen[key]
        else:
            seen[key] = v
    return constants, twins


# --------------------------------------------------------------------------- the kernel
def flight_block(phi: np.ndarray, p: np.ndarray, monos: Sequence[Monomial], ell: np.ndarray,
                 schedule: Schedule, y: np.ndarray, free: np.ndarray | None = None,
                 lag_pairs: Sequence[tuple[int, int]] = ()) -> np.ndarray:
    """One flight's factor ``B`` of ``[P kron ell | y]``, square (rows padded with zeros).

    ``phi`` (N, n_signals) lagged signals, ``p`` (N, n_terms) their monomials ``monos``,
    ``ell`` (N, n_basis) the scheduling basis (``NO_SCHEDULE`` and a column of ones for
    phase (a)), ``y`` (N,) the target, ``free`` the scheduling signals that are not regressors.
    The Kronecker product is written straight into the one work array the factor is
    computed from. ``lag_pairs`` ``(j, i)``: ``phi_j`` is the lag after ``phi_i`` of the same
    signal; for a candidate set (:func:`differenced_factor`) they make the factor
    well-conditioned enough for CholeskyQR2.
    """
    if lag_pairs and ell.shape[1] == 1:
        constants, twins = data_relations(phi, free)
        if not constants and not twins:
            r = differenced_factor(phi, monos, y, lag_pairs)
            if r is not None:
                return r
    n, n_terms = p.shape
    nb = ell.shape[1]
    n_cols = n_terms * nb
    # column-major, so that every product below runs down whole columns (a (T, terms, basis)
    # broadcast has a basis-long inner loop and costs 7x more)
    a = np.empty((n, n_cols + 1), order="F")
    for j in range(nb):  # column i * nb + j = p_i * ell_j (eq. 8, term-major)
        np.multiply(p, ell[:, j: j + 1], out=a[:, j:n_cols:nb])
    a[:, n_cols] = y
    constants, twins = data_relations(phi, free)
    st = structure(monos, phi.shape[1], schedule, constants, twins)
    if st.full:
        return r_factor(a)
    cols = np.append(st.keep, n_cols)
    r = r_factor(a, cols)
    t = np.zeros((len(cols), n_cols + 1))
    t[:-1, :n_cols] = st.t
    t[-1, n_cols] = 1.0
    out = np.zeros((n_cols + 1, n_cols + 1))
    out[: len(cols)] = r @ t
    return out


# --------------------------------------------------------------------------- differences
def differenced_factor(phi: np.ndarray, monos: Sequence[Monomial], y: np.ndarray,
                       lag_pairs: Sequence[tuple[int, int]]) -> np.ndarray | None:
    """Factor of ``[P | y]`` computed on the lag differences; ``None`` if not applicable.

    Successive lags of a 50 Hz signal are nearly equal, so that ``P``'s monomials
    (``u[t]^2``, ``u[t] u[t-1]``, ``u[t-1]^2``, ...) are nearly collinear: condition numbers of
    1e7-1e8, past what CholeskyQR2 resolves, and Householder QR costs 2-3 times as much. In
    the variables ``v_j = phi_j - phi_i`` (``(j, i)`` in ``lag_pairs``) the same monomials
    span the same space with condition ~1e5 once the columns are equilibrated: ``P = P_v T``
    with ``T`` unit upper triangular (each monomial expands into monomials of no later
    index, :func:`difference_map`), so ``R = R_v T`` is the factor of ``[P | y]``. Applies to a
    monomial set closed under the expansion (phase (a)'s candidates); ``None`` when it is not
    or when ``P_v`` is still too ill-conditioned (the caller falls back).
    """
    t = difference_map(tuple(monos), phi.shape[1], tuple(lag_pairs))
    if t is None:
        return None
    v = np.array(phi, order="F")
    for j, i in lag_pairs:
        v[:, j] = phi[:, j] - phi[:, i]
    from .candidates import monomial_matrix  # candidates imports nothing of the kernel

    n_terms = len(monos)
    a = np.empty((len(y), n_terms + 1), order="F")
    a[:, :n_terms] = monomial_matrix(v, monos)
    a[:, n_terms] = y
    r = _equilibrated_cholesky_qr2(a)
    if r is None:
        return None
    r[:, :n_terms] = r[:, :n_terms] @ t
    return r


def _equilibrated_cholesky_qr2(a: np.ndarray) -> np.ndarray | None:
    """CholeskyQR2 of ``a`` with unit-norm columns (its accuracy is that of the scaled
    matrix); ``None`` beyond condition ~1e7 or for a zero column."""
    if a.shape[0] < 4 * a.shape[1]:
        return None
    gram = a.T @ a
    d = np.sqrt(np.diag(gram))
    if not np.all(d > 0) or not np.all(np.isfinite(d)):
        return None
    r1 = _upper_cholesky(gram / np.outer(d, d))
    if r1 is None:
        return None
    dr = np.abs(np.diag(r1))
    if not np.all(np.isfinite(dr)) or dr.min() <= CHOLQR_DIAG_RATIO * dr.max():
        return None
    w = np.linalg.inv(r1) / d[:, None]  # (A D^-1) R1^-1 = A (D^-1 R1^-1)
    q1 = a @ w
    r2 = _upper_cholesky(q1.T @ q1)
    if r2 is None:  # pragma: no cover - q1 is well conditioned here
        return None
    return (r2 @ r1) * d[None, :]


@functools.lru_cache(maxsize=16)
def difference_map(monos: tuple[Monomial, ...], n_signals: int,
                   lag_pairs: tuple[tuple[int, int], ...]) -> np.ndarray | None:
    """``T`` with ``P(phi) = P(v) T``, ``v_j = phi_j - phi_i`` for ``(j, i)`` in ``lag_pairs``.

    Column ``c`` holds monomial ``c`` of ``phi`` expanded in the monomials of ``v``
    (``phi_j = v_j + phi_i``, recursively along a signal's lags): integer coefficients, unit
    upper triangular. ``None`` when an expansion needs a monomial outside ``monos``.
    """
    prev = dict(lag_pairs)

    @functools.cache
    def var(j: int) -> tuple[tuple[tuple[int, ...], float], ...]:
        out: Poly = {(j,): 1.0}
        if j in prev:
            for m, c in var(prev[j]):
                out[m] = out.get(m, 0.0) + c
        return tuple(out.items())

    index = {m: k for k, m in enumerate(monos)}
    t = np.zeros((len(monos), len(monos)))
    for c, mono in enumerate(monos):
        poly: Poly = {(): 1.0}
        for j in mono:
            poly = _mul(poly, dict(var(j)))
        for m, val in poly.items():
            k = index.get(m)
            if k is None or k > c:
                return None
            t[k, c] = val
    t.flags.writeable = False
    return t
