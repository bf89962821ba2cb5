import numpy as np

from aoa_vs.ident import FitConfig
from aoa_vs.ident.candidates import (
    lagged_matrix,
    lagged_signals,
    max_lag,
    monomial_matrix,
    monomial_of,
    monomials,
    parse_term,
    term_name,
)


def test_paper_candidate_set_has_120_monomials():
    sig = lagged_signals(FitConfig.paper_table1())
    assert len(sig) == 14 and max_lag(sig) == 1
    assert len(monomials(len(sig), 2)) == 120  # 1 + 14 + 14*15/2


def test_lag_layout_per_input_order_delay_and_ar():
    cfg = FitConfig.paper_table1(ny=2, inputs=("az_g", "ax_g"), nu={"ax_g": 2}, delay={"az_g": 1})
    assert lagged_signals(cfg) == [("alpha_vane_deg", 1), ("alpha_vane_deg", 2), ("az_g", 1),
                                   ("az_g", 2), ("ax_g", 0), ("ax_g", 1), ("ax_g", 2)]


def test_lagged_rows_are_aligned_and_never_reach_before_the_flight():
    x = {"a": np.arange(10.0), "b": 100 + np.arange(10.0)}
    phi = lagged_matrix(x, [("a", 0), ("a", 2), ("b", 1)], 2)
    assert phi.shape == (8, 3)
    np.testing.assert_array_equal(phi[0], [2, 0, 101])  # row 0 is t = max_lag
    np.testing.assert_array_equal(phi[-1], [9, 7, 108])


def test_monomials_and_names_round_trip():
    sig = [("az_g", 0), ("az_g", 1), ("tas_kt", 0)]
    monos = monomials(3, 2)
    names = [term_name(m, sig) for m in monos]
    assert "az_g[t-1]*tas_kt[t]" in names and "az_g[t]^2" in names and names[0] == "1"
    for m, n in zip(monos, names, strict=True):
        assert monomial_of(parse_term(n), sig) == m
    phi = np.array([[2.0, 3.0, 5.0]])
    p = monomial_matrix(phi, monos)
    assert p[0, names.index("az_g[t-1]*tas_kt[t]")] == 15.0
    assert p[0, names.index("az_g[t]^2")] == 4.0
