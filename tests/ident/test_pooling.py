import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ident.model import describe
from aoa_vs.ident.pooling import basis_names, kron_rows, pivot_order, solve_triangular_ls
from aoa_vs.ident.synthetic import make_flights

from .helpers import FP_TERMS, LEVELS, fp_flights, fp_theta

FP_CFG = FitConfig.paper_table1(
    inputs=("az_g", "ax_g"), degree=1, max_terms=3, scheduling={"tas_kt": 2})


def _sim_error(model, flights):
    return max(np.max(np.abs(model.simulate(f)
                             - f.data["alpha_vane_deg"].to_numpy()[model.max_lag_:]))
               for f in flights)


def test_kron_rows_is_eq8_per_sample():
    rng = np.random.default_rng(0)
    p, ell = rng.normal(size=(5, 3)), rng.normal(size=(5, 4))
    om = kron_rows(p, ell)
    for t in range(5):
        np.testing.assert_array_equal(om[t], np.kron(p[t], ell[t]))
    assert basis_names({"ax_g": 1, "tas_kt": 2}) == ["1", "ax_g", "tas_kt", "tas_kt^2"]


def test_pooling_recovers_known_parameter_functions_where_one_narx_cannot():
    flights = fp_flights()
    struct, est, val = flights[:3], flights[:6], flights[6:]
    fp = FPNARX(FP_CFG).fit(struct, est)
    assert fp.terms_[0] == "1" and set(fp.terms_) == set(FP_TERMS)
    grid = np.linspace(-3, 3, 13)
    want = fp_theta(grid)[:, [FP_TERMS.index(t) for t in fp.terms_]]
    np.testing.assert_allclose(fp.parameters(tas_kt=grid), want, rtol=1e-8, atol=1e-8)
    assert _sim_error(fp, val) < 1e-8
    plain = FPNARX(FP_CFG.replace(scheduling={})).fit(struct, est)
    assert _sim_error(plain, val) > 0.5


def test_weighted_estimator_recovers_per_flight_variances():
    sds = [0.05, 0.05, 0.05, 0.05, 1.0, 1.0]
    flights = fp_flights(n_flights=6, n=3000, noise_per_flight=sds, seed=3)
    fits = {e: FPNARX(FP_CFG.replace(estimator=e)).fit(flights, flights)
            for e in ("ols", "wls")}
    assert set(fits["wls"].terms_) == set(FP_TERMS)
    s2 = fits["wls"].sigma2_
    np.testing.assert_allclose([s2[f.flight_id] for f in flights], np.square(sds), rtol=0.1)
    grid = np.linspace(-2, 2, 9)
    errors = {e: np.abs(m.parameters(tas_kt=grid)
                        - fp_theta(grid)[:, [FP_TERMS.index(t) for t in m.terms_]]).max()
              for e, m in fits.items()}
    assert errors["wls"] < 0.7 * errors["ols"]


def test_rank_deficiency_is_detected_named_and_solved_without_wild_coefficients():
    # stabilizer constant within each flight: stabilizer_deg[t] == stabilizer_deg[t-1]
    def system(s, rng):
        return 1.0 + 2.0 * s["az_g"] + 0.5 * s["stabilizer_deg"]

    levels = dict(LEVELS, stabilizer_deg=(-2.0, 1.0, 0.0))
    flights = make_flights(system, 4, 600, seed=2, inputs=("az_g", "stabilizer_deg"),
                           levels=levels)
    cfg = FitConfig.paper_table1(
        inputs=("az_g", "stabilizer_deg"), degree=1, selection="all", scheduling={})
    with pytest.warns(UserWarning, match="stabilizer_deg"):
        m = FPNARX(cfg).fit(flights, flights)
    assert m.rank_ == 4
    assert len(m.dependent_columns_) == 1
    assert m.dependent_columns_[0].startswith("stabilizer_deg[t")
    theta = dict(zip(m.terms_, m.parameters()[0], strict=True))
    # minimum-norm: the stabilizer's effect is shared by the twin columns, not +-1e12
    assert theta["stabilizer_deg[t]"] == pytest.approx(0.25, abs=1e-6)
    assert theta["stabilizer_deg[t-1]"] == pytest.approx(0.25, abs=1e-6)
    y = flights[0].data["alpha_vane_deg"].to_numpy()[1:]
    np.testing.assert_allclose(m.simulate(flights[0]), y, atol=1e-9)


def test_pivot_order_is_lapacks_column_pivoting():
    """The dependent columns are named by the same pivoted QR as SciPy's (LAPACK geqp3):
    triangular factors of rank-deficient matrices with column scales over 6 decades."""
    import scipy.linalg

    rng = np.random.default_rng(5)
    for trial in range(200):
        n = int(rng.integers(2, 60))
        rank = int(rng.integers(1, n + 1))
        a = rng.normal(size=(3 * n, rank)) @ rng.normal(size=(rank, n))
        a *= np.logspace(0, 6 * (trial % 2), n)[rng.permutation(n)]
        r = np.linalg.qr(a, mode="r")
        _, _, want = scipy.linalg.qr(r, pivoting=True, mode="economic")
        np.testing.assert_array_equal(pivot_order(r)[:rank], want[:rank])
        assert sorted(pivot_order(r)[rank:]) == sorted(want[rank:])


def test_rank_revealing_solve_full_rank_matches_lstsq():
    rng = np.random.default_rng(1)
    a, y = rng.normal(size=(50, 4)), rng.normal(size=50)
    r = np.linalg.qr(np.column_stack([a, y]), mode="r")
    coef, rank, dep, _ = solve_triangular_ls(r, 1e-9)
    np.testing.assert_allclose(coef, np.linalg.lstsq(a, y, rcond=None)[0], rtol=1e-10)
    assert rank == 4 and dep == []


def test_scheduling_orders_chosen_from_data():
    flights = fp_flights(n_flights=10, n=800, noise=0.05, seed=4)
    cfg = FP_CFG.replace(scheduling={"tas_kt": 3, "ax_g": 1}, scheduling_orders="cv",
                         selection="all")
    m = FPNARX(cfg).fit(flights, flights)
    assert m.scheduling_.get("tas_kt", 0) >= 2  # the true order is 2
    scores = {tuple(r["orders"].values()): r["score"] for r in m.order_table_}
    assert scores[(0, 0)] > 10 * min(scores.values())
    assert FPNARX(cfg.replace(scheduling_orders="bic")).fit(flights, flights) \
        .scheduling_["tas_kt"] == 2


def _offset_flights(offsets, scheduled=False, seed=11):
    """y = b_k + 3 az + 1.5 ax (+ 0.5 az tas if ``scheduled``): per-flight offsets b_k that
    correlate with each flight's operating point (as an unrecorded mass would)."""
    it = iter(offsets)

    def system(s, rng):
        b = next(it)
        az, ax = s["az_g"], s["ax_g"]
        return b + 3 * az + 1.5 * ax + (0.5 * az * s["tas_kt"] if scheduled else 0.0)

    levels = {**LEVELS, "az_g": (0.0, 1.0, 0.3)}
    flights = make_flights(system, len(offsets), 600, seed=seed, inputs=("az_g", "ax_g", "tas_kt"),
                           pole=0.8, levels=levels)
    # make the offsets correlate with the flights' mean az: what biases a shared constant
    order = np.argsort([f.data["az_g"].mean() for f in flights])
    return flights, order


def test_per_flight_offsets_recover_the_other_parameters_and_the_offsets():
    offsets = np.array([0.0, 0.1, 0.2, 0.9, 1.4])
    probe, order = _offset_flights(offsets)
    # b_k increasing with the flight's mean az: redraw with the offsets in that order
    ranked = np.empty_like(offsets)
    ranked[order] = offsets
    flights, _ = _offset_flights(ranked)
    cfg = FitConfig.paper_table1(
        inputs=("az_g", "ax_g"), nu=0, degree=1, selection="all", scheduling={})
    shared = FPNARX(cfg).fit(flights, flights)
    fe = FPNARX(cfg.replace(flight_offsets="median")).fit(flights, flights)
    want = {"az_g[t]": 3.0, "ax_g[t]": 1.5}
    got_fe = dict(zip(fe.terms_, fe.parameters()[0], strict=True))
    got_shared = dict(zip(shared.terms_, shared.parameters()[0], strict=True))
    for t, v in want.items():
        assert got_fe[t] == pytest.approx(v, rel=1e-9)
    assert abs(got_shared["az_g[t]"] - 3.0) > 0.05  # the offsets leak into the shared fit
    assert got_fe["1"] == pytest.approx(np.median(ranked), abs=1e-9)
    dev = [fe.flight_offsets_[f.flight_id] for f in flights]
    np.testing.assert_allclose(dev, ranked - np.median(ranked), atol=1e-9)
    assert all(v == pytest.approx(0, abs=1e-18) for v in fe.sigma2_.values())
    # the offsets travel with the model file
    again = FPNARX.from_dict(fe.to_dict())
    assert again.flight_offsets_ == fe.flight_offsets_
    assert "flight_offsets" not in shared.to_dict()
    assert f"{flights[-1].flight_id} {ranked[-1] - np.median(ranked):+.3f}" in describe(fe)


def test_per_flight_offsets_with_scheduling_and_order_choice():
    offsets = np.array([0.3, -0.4, 0.8, 0.0, 1.1, -0.2])
    flights, _ = _offset_flights(offsets, scheduled=True, seed=12)
    cfg = FitConfig.paper_table1(inputs=("az_g", "ax_g"), nu=0, degree=1, selection="all",
                    scheduling={"tas_kt": 2}, scheduling_orders="cv",
                    flight_offsets="median")
    m = FPNARX(cfg).fit(flights, flights)
    scores = {tuple(r["orders"].values()): r["score"] for r in m.order_table_}
    # CV scores the within-flight residuals: exact from the true order 1 on, offsets or not
    assert scores[(0,)] > 1e-3 and scores[(1,)] < 1e-20 and m.scheduling_["tas_kt"] >= 1
    tas = np.array([-1.0, 0.0, 2.0])
    p = m.parameters(tas_kt=tas)
    az = m.terms_.index("az_g[t]")
    np.testing.assert_allclose(p[:, az], 3 + 0.5 * tas, rtol=1e-8)
    y = flights[0].data["alpha_vane_deg"].to_numpy()
    err = m.simulate(flights[0]) - y
    np.testing.assert_allclose(err, np.median(offsets) - offsets[0], atol=1e-8)


def test_per_flight_offsets_need_the_constant():
    with pytest.raises(ConfigError, match="flight_offsets"):
        FitConfig.paper_table1(constant=False, flight_offsets="median")
    with pytest.raises(ConfigError, match="flight_offsets"):
        FitConfig.paper_table1(flight_offsets="mean")
    flights, _ = _offset_flights([0.0, 1.0])
    cfg = FitConfig.paper_table1(
        inputs=("az_g",), nu=0, degree=1, scheduling={}, terms=("az_g[t]",),
        flight_offsets="median")
    with pytest.raises(ConfigError, match="constant regressor"):
        FPNARX(cfg).fit(flights, flights)
