import numpy as np
import pytest

from aoa_vs.ident import kernel
from aoa_vs.ident.candidates import monomial_matrix, monomials
from aoa_vs.ident.kernel import NO_SCHEDULE, Schedule, flight_block, r_factor, structure
from aoa_vs.ident.pooling import kron_rows


def _no_householder(monkeypatch):
    """Householder QR of a whole flight refused (the sketch of a few hundred rows is fine)."""
    qr = np.linalg.qr

    def refuse(a, *args, **kwargs):
        if a.shape[0] > 1000:
            raise AssertionError("Householder fallback used")
        return qr(a, *args, **kwargs)

    monkeypatch.setattr(kernel.np.linalg, "qr", refuse)


def _gram_ok(block, x, y):
    full = np.column_stack([x, y])
    np.testing.assert_allclose(block.T @ block, full.T @ full, rtol=1e-10,
                               atol=1e-10 * np.abs(full.T @ full).max())


def _flight(rng, n=1500):
    """Three smooth lagged signals; signal 2 is TAS-like (also the scheduling signal)."""
    x = np.cumsum(rng.normal(size=(n + 1, 3)), axis=0) / 20
    x[:, 2] += 5.0  # an uncentred regressor, as RMS scaling leaves it
    return np.column_stack([x[1:], x[:-1, 0]])  # phi: x0[t], x1[t], x2[t], x0[t-1]


def test_scheduling_signal_that_is_a_regressor_costs_no_fallback(monkeypatch):
    rng = np.random.default_rng(0)
    phi = _flight(rng)
    monos = monomials(phi.shape[1], 2)
    p = monomial_matrix(phi, monos)
    a, b = 0.7, -3.5  # z = a * phi_2 + b, exactly as the scaling makes it
    z = a * phi[:, 2] + b
    ell = np.column_stack([np.ones(len(z)), z, z**2])
    sched = Schedule((2,), ((2, a, b),))
    y = rng.normal(size=len(z))
    st = structure(monos, phi.shape[1], sched)
    omega = kron_rows(p, ell)
    assert not st.full and len(st.keep) == np.linalg.matrix_rank(omega)  # structural rank
    np.testing.assert_allclose(omega[:, st.keep] @ st.t, omega, atol=1e-9)
    _no_householder(monkeypatch)
    _gram_ok(flight_block(phi, p, monos, ell, sched, y), omega, y)


def test_a_constant_signal_and_its_twin_lags_are_handled_exactly(monkeypatch):
    rng = np.random.default_rng(1)
    phi = _flight(rng)
    phi[:, 1] = 0.25  # constant in this flight
    phi = np.column_stack([phi, phi[:, 0]])  # an exact twin of signal 0
    monos = monomials(phi.shape[1], 2)
    p = monomial_matrix(phi, monos)
    y = p[:, 3] + rng.normal(size=len(p))
    constants, twins = kernel.data_relations(phi)
    assert constants == {1: 0.25} and twins == {4: 0}
    _no_householder(monkeypatch)
    block = flight_block(phi, p, monos, np.ones((len(p), 1)), NO_SCHEDULE, y)
    _gram_ok(block, p, y)
    assert block.shape == (len(monos) + 1,) * 2


def test_ill_conditioned_data_still_fall_back_to_householder():
    rng = np.random.default_rng(2)
    u, _ = np.linalg.qr(rng.normal(size=(2000, 10)))
    a = (u * np.logspace(0, -10, 10)) @ np.linalg.qr(rng.normal(size=(10, 10)))[0]
    r = r_factor(a)
    np.testing.assert_allclose(r.T @ r, a.T @ a, atol=1e-15)


@pytest.mark.parametrize("cond", [1e2, 1e5])
def test_cholesky_qr2_is_as_accurate_as_householder(cond):
    rng = np.random.default_rng(3)
    u, _ = np.linalg.qr(rng.normal(size=(3000, 40)))
    v, _ = np.linalg.qr(rng.normal(size=(40, 40)))
    a = (u * np.logspace(0, -np.log10(cond), 40)) @ v
    r = r_factor(a)
    ref = np.linalg.qr(a, mode="r")
    ref *= np.sign(np.diag(ref))[:, None]
    np.testing.assert_allclose(r, ref, atol=1e-13 * cond)


def test_difference_map_expands_monomials_exactly():
    rng = np.random.default_rng(4)
    phi = _flight(rng)  # x0[t], x1[t], x2[t], x0[t-1]: pair (3, 0)
    monos = monomials(phi.shape[1], 2)
    t = kernel.difference_map(tuple(monos), phi.shape[1], ((3, 0),))
    assert np.array_equal(np.triu(t), t) and np.array_equal(np.diag(t), np.ones(len(monos)))
    v = phi.copy()
    v[:, 3] = phi[:, 3] - phi[:, 0]
    np.testing.assert_allclose(monomial_matrix(v, monos) @ t, monomial_matrix(phi, monos),
                               rtol=1e-12, atol=1e-12)
    # a set not closed under the expansion (x0[t-1]^2 without x0[t]^2) has no such map
    assert kernel.difference_map(((3, 3),), phi.shape[1], ((3, 0),)) is None


def test_lagged_candidates_of_condition_1e8_get_the_householder_factor(monkeypatch):
    """Degree-2 monomials of slowly varying signals and their next lag: Householder's factor,
    without Householder."""
    rng = np.random.default_rng(5)
    n = 3000
    x = np.cumsum(rng.normal(size=(n + 1, 3)), axis=0) / 10000 + [1.0, -2.0, 3.0]
    phi = np.column_stack([x[1:, 0], x[:-1, 0], x[1:, 1], x[:-1, 1], x[1:, 2], x[:-1, 2]])
    monos = monomials(phi.shape[1], 2)
    p = monomial_matrix(phi, monos)
    y = p @ rng.normal(size=len(monos)) + rng.normal(size=n)
    a = np.column_stack([p, y])
    ref = np.linalg.qr(a, mode="r")
    ref *= np.sign(np.diag(ref))[:, None]
    d = np.abs(np.diag(ref))
    assert d.min() < 1e-7 * d.max()  # beyond plain CholeskyQR2
    _no_householder(monkeypatch)
    r = flight_block(phi, p, monos, np.ones((n, 1)), NO_SCHEDULE, y,
                     lag_pairs=((1, 0), (3, 2), (5, 4)))
    np.testing.assert_allclose(r, ref, atol=1e-9 * np.abs(ref).max())
