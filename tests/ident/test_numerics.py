import numpy as np
import pytest

from aoa_vs.ident.frols import compress


@pytest.mark.parametrize("cond", [1e2, 1e6, 1e12])
def test_compress_matches_householder_qr(cond):
    rng = np.random.default_rng(3)
    u, _ = np.linalg.qr(rng.normal(size=(3000, 30)))
    v, _ = np.linalg.qr(rng.normal(size=(30, 30)))
    a = (u * np.logspace(0, -np.log10(cond), 30)) @ v  # prescribed condition number
    y = rng.normal(size=3000)
    r = compress(a, y)
    ref = np.linalg.qr(np.column_stack([a, y]), mode="r")
    sign = np.sign(np.diag(r)) * np.sign(np.diag(ref))
    np.testing.assert_allclose(r * sign[:, None], ref, atol=1e-12 * np.abs(ref).max() * cond**0.5)
    assert np.allclose(np.tril(r, -1), 0.0)


def test_compress_handles_short_and_rank_deficient_blocks():
    rng = np.random.default_rng(4)
    a = rng.normal(size=(5, 8))  # fewer rows than columns
    r = compress(a, rng.normal(size=5))
    assert r.shape == (9, 9) and np.allclose(r[5:], 0.0)
    b = rng.normal(size=(200, 4))
    b = np.column_stack([b, b[:, 0]])  # exactly dependent column
    y = rng.normal(size=200)
    r = compress(b, y)
    full = np.column_stack([b, y])
    np.testing.assert_allclose(r.T @ r, full.T @ full, rtol=1e-10, atol=1e-9)
