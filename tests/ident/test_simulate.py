import numpy as np

from aoa_vs.ident.simulate import recurse, split_terms


def test_recurse_matches_a_closed_form_and_flags_divergence():
    t = np.arange(50)
    c0 = np.ones((50, 2))
    cm = np.zeros((2, 50, 2))
    cm[0, :, 0], cm[0, :, 1] = 0.5, 1.5  # y[t] = 1 + a y[t-1]
    y, bad = recurse(c0, cm, [(1,), (1, 1)], np.zeros((1, 2)), bound=1e6)
    np.testing.assert_allclose(y[:, 0], 2 * (1 - 0.5 ** (t + 1)), rtol=1e-12)
    assert bad[0] == -1 and bad[1] == int(np.argmax(np.abs(y[:, 1]) > 1e6))


def test_general_recursion_with_two_lags_and_a_product():
    c0 = np.full((30, 1), 0.1)
    cm = np.zeros((2, 30, 1))
    cm[0], cm[1] = 0.3, -0.2  # y = 0.1 + 0.3 y[t-2] - 0.2 y[t-1] y[t-2]
    y, _ = recurse(c0, cm, [(2,), (1, 2)], np.array([[0.5], [0.4]]), bound=10)
    h = [0.5, 0.4]
    for _ in range(30):
        h.append(0.1 + 0.3 * h[-2] - 0.2 * h[-1] * h[-2])
    np.testing.assert_allclose(y[:, 0], h[2:], rtol=1e-12)


def test_split_terms_separates_output_lags_from_measured_factors():
    signals = [("y_deg", 1), ("u_g", 0)]
    sp = split_terms([(), (0,), (1,), (0, 1), (0, 0)], signals, "y_deg")
    assert sp.ymono == ((), (1,), (), (1,), (1, 1))
    assert sp.umono == ((), (), (1,), (1,), ())
    assert sp.ymonos == ((1,), (1, 1)) and sp.group == (-1, 0, -1, 0, 1) and sp.ny == 1
