import numpy as np
import pytest

from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ident.frols import compress, select_terms

from .helpers import (
    INPUTS3,
    TRUE_STATIC_TERMS,
    disturbance_flights,
    raw_monomials,
    static_flights,
)


def test_frols_picks_the_true_terms_of_a_known_system():
    flights = static_flights(noise=0.0)
    cfg = FitConfig.paper_table1(inputs=INPUTS3, max_terms=5, scheduling={}, selection="err")
    m = FPNARX(cfg).fit(flights, flights)
    assert set(m.terms_) == TRUE_STATIC_TERMS
    truth = {"1": 2, "az_g[t-1]": 3, "ax_g[t]": 1.5, "az_g[t]*tas_kt[t]": 0.8, "ax_g[t]^2": -0.6}
    theta = m.parameters()[0]
    for term, value in truth.items():
        assert theta[m.terms_.index(term)] == pytest.approx(value, rel=1e-9)


@pytest.mark.parametrize("n_flights", [1, 3])
def test_err_values_sum_to_the_explained_fraction(n_flights):
    flights = static_flights(n_flights=n_flights, noise=0.3, seed=7)
    cfg = FitConfig.paper_table1(inputs=INPUTS3, max_terms=8, scheduling={}, selection="err")
    m = FPNARX(cfg).fit(flights, flights)
    # independent check: per-flight least squares on the raw monomials, averaged over flights
    explained = []
    for f in flights:
        p = raw_monomials(f, m.terms_, m.max_lag_)
        y = f.data["alpha_vane_deg"].to_numpy()[m.max_lag_:]
        coef, *_ = np.linalg.lstsq(p, y, rcond=None)
        r = y - p @ coef
        explained.append(1 - (r @ r) / (y @ y))
    total = sum(h["err_pct"] for h in m.history_)
    assert total == pytest.approx(100 * np.mean(explained), rel=1e-9)
    assert m.history_[-1]["cumulative_err_pct"] == pytest.approx(total, rel=1e-12)
    assert all(h["err_pct"] >= 0 for h in m.history_)


def test_sdc_picks_the_input_term_that_err_ranks_below_an_ar_term():
    flights = disturbance_flights()
    base = FitConfig.paper_table1(
        inputs=("elevator_deg",), ny=1, nu=0, degree=1, max_terms=2, scheduling={})
    by_err = FPNARX(base.replace(selection="err")).fit(flights, flights)
    by_sdc = FPNARX(base.replace(selection="sdc")).fit(flights, flights)
    assert by_err.terms_ == ["1", "alpha_vane_deg[t-1]"]  # one-step ERR prefers the AR term
    assert by_sdc.terms_ == ["1", "elevator_deg[t]"]  # free-run simulation exposes it
    step = by_sdc.history_[1]
    assert step["criterion"] == pytest.approx(0.2 * step["err_pct"]
                                              + 0.8 * step["delta_nmse_pct"])


def test_sdc_with_ar_term_recovers_a_true_narx_system():
    def system(s, rng):
        u = s["elevator_deg"]
        y = np.zeros_like(u)
        for t in range(1, len(u)):
            y[t] = 0.8 * y[t - 1] + 0.5 * u[t] - 0.1 * u[t - 1] * y[t - 1]
        return y

    from aoa_vs.ident.synthetic import make_flights

    flights = make_flights(system, 3, 1500, seed=5, inputs=("elevator_deg",), pole=0.5,
                           levels={"elevator_deg": (0.0, 0.2, 1.0)})
    cfg = FitConfig.paper_table1(inputs=("elevator_deg",), ny=1, nu=1, degree=2, max_terms=4,
                    constant=False, scheduling={})
    m = FPNARX(cfg).fit(flights, flights)
    truth = {"alpha_vane_deg[t-1]": 0.8, "elevator_deg[t]": 0.5,
             "alpha_vane_deg[t-1]*elevator_deg[t-1]": -0.1}
    assert set(truth) <= set(m.terms_)
    theta = dict(zip(m.terms_, m.parameters()[0], strict=True))
    for term, value in theta.items():
        assert value == pytest.approx(truth.get(term, 0.0), abs=1e-9)
    sim = m.simulate(flights[0])
    y = flights[0].data["alpha_vane_deg"].to_numpy()[1:]
    assert np.max(np.abs(sim - y)) < 1e-8
    assert np.max(np.abs(m.predict(flights[0]) - y)) < 1e-8  # one step ahead, measured y lags
    from aoa_vs.ident.model import describe
    assert "alpha_vane_deg[t-1]*elevator_deg[t-1]" in describe(m)


def test_dependent_candidates_are_never_selected():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(400, 3))
    p = np.column_stack([p, p[:, 0]])  # column 3 duplicates column 0
    y = p[:, 0] + 0.5 * p[:, 1]
    sel = select_terms([compress(p, y)], ["a", "b", "c", "a2"], n_rows=[400], criterion="err",
                       max_terms=4)
    assert 1 in sel.terms[:2]
    assert len({0, 3} & set(sel.terms)) == 1  # one of the twins, never both


def test_stop_rules_threshold_and_bic_stop_early():
    flights = static_flights(noise=0.05)
    base = FitConfig.paper_table1(inputs=INPUTS3, max_terms=20, scheduling={})
    thr = FPNARX(base.replace(stop="threshold", threshold=0.01)).fit(flights, flights)
    bic = FPNARX(base.replace(stop="bic")).fit(flights, flights)
    assert TRUE_STATIC_TERMS <= set(thr.terms_) and len(thr.terms_) < 20
    assert TRUE_STATIC_TERMS <= set(bic.terms_) and len(bic.terms_) < 12


def test_pooled_sdc_parameters_give_the_pooled_fits_simulation_error():
    flights = static_flights(n_flights=3, noise=0.3, seed=9)
    cfg = FitConfig.paper_table1(
        inputs=INPUTS3, max_terms=4, scheduling={}, sdc_parameters="pooled")
    m = FPNARX(cfg).fit(flights, flights)
    p = np.vstack([raw_monomials(f, m.terms_, 1) for f in flights])
    y = np.concatenate([f.data["alpha_vane_deg"].to_numpy()[1:] for f in flights])
    coef, *_ = np.linalg.lstsq(p, y, rcond=None)
    nmse = []
    for f in flights:
        pk, yk = raw_monomials(f, m.terms_, 1), f.data["alpha_vane_deg"].to_numpy()[1:]
        r = yk - pk @ coef
        nmse.append(100 * (r @ r) / (yk @ yk))
    assert m.history_[-1]["nmse_pct"] == pytest.approx(np.mean(nmse), rel=1e-9)
    flight_cfg = FPNARX(cfg.replace(sdc_parameters="flight")).fit(flights, flights)
    assert flight_cfg.history_[-1]["nmse_pct"] < m.history_[-1]["nmse_pct"]
