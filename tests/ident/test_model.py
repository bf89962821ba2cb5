import json

import numpy as np
import pytest

from aoa_vs.dataset import Flight
from aoa_vs.errors import ModelError, SimulationDivergedError
from aoa_vs.ident import FPNARX, FitConfig, load_model
from aoa_vs.ident.synthetic import make_flights

from .helpers import INPUTS3, LEVELS, fp_flights, static_flights

CFG = FitConfig.paper_table1(
    inputs=("az_g", "ax_g"), degree=2, max_terms=6, scheduling={"tas_kt": 2})


@pytest.fixture(scope="module")
def flights():
    return fp_flights(n_flights=4, n=600, noise=0.02, seed=8)


@pytest.fixture(scope="module")
def model(flights):
    return FPNARX(CFG).fit(flights[:2], flights)


def test_json_round_trip_is_bit_for_bit(model, flights, tmp_path):
    path = model.save(tmp_path / "m.json")
    back = load_model(path)
    for f in flights:
        assert np.array_equal(back.simulate(f), model.simulate(f))
        assert np.array_equal(back.predict(f), model.predict(f))
    assert back.terms_ == model.terms_ and back.sigma2_ == model.sigma2_
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == 1 and doc["inputs"][0]["unit"] == "g"
    assert doc["training_flights"]["structure"] == [f.flight_id for f in flights[:2]]
    assert doc["data_fingerprint"].startswith("sha256:")
    assert len(doc["selection_history"]) == len(model.terms_)
    # same inputs, same bytes
    FPNARX(CFG).fit(flights[:2], flights).save(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_bytes() == path.read_bytes()


def test_load_refuses_other_versions_and_broken_files(model, tmp_path):
    doc = model.to_dict()
    doc["schema_version"] = 99
    (tmp_path / "v99.json").write_text(json.dumps(doc))
    with pytest.raises(ModelError, match="schema version 99"):
        load_model(tmp_path / "v99.json")
    doc = model.to_dict()
    del doc["coefficients"]
    (tmp_path / "cut.json").write_text(json.dumps(doc))
    with pytest.raises(ModelError, match="coefficients"):
        load_model(tmp_path / "cut.json")
    (tmp_path / "junk.json").write_text("{not json")
    with pytest.raises(ModelError, match="junk.json"):
        load_model(tmp_path / "junk.json")


def test_simulate_refuses_missing_columns_short_flights_and_other_rates(model, flights):
    f = flights[0]
    assert set(model.required_columns_) <= {"az_g", "ax_g", "tas_kt"}
    assert "tas_kt" in model.required_columns_
    with pytest.raises(ModelError, match=rf"{f.flight_id}: missing column\(s\) tas_kt"):
        model.simulate(Flight(f.data.drop(columns="tas_kt"), f.meta))
    with pytest.raises(ModelError, match="shorter than the model's lags"):
        model.simulate(Flight(f.data.iloc[:1], f.meta))
    from dataclasses import replace
    with pytest.raises(ModelError, match="25 Hz"):
        model.simulate(Flight(f.data, replace(f.meta, sample_rate_hz=25.0)))


def test_simulate_many_matches_single_and_accepts_frames(model, flights):
    many = model.simulate_many(flights)
    for f, y in zip(flights, many, strict=True):
        assert len(y) == len(f) - model.max_lag_
        np.testing.assert_array_equal(y, model.simulate(f))
    np.testing.assert_array_equal(model.simulate(flights[0].data), many[0])


def test_no_regressor_row_uses_samples_of_two_flights():
    # y[t] = 3 u[t-1] exactly; the flights end/start on wildly different values, so a lag that
    # crossed a boundary would leave a residual of ~1e6
    def system(s, rng):
        u = s["az_g"]
        y = np.zeros_like(u)
        y[1:] = 3 * u[:-1]
        return y

    flights = make_flights(system, 3, 300, seed=1, inputs=("az_g",), levels=LEVELS)
    for k, f in enumerate(flights):
        f.data.loc[f.data.index[-1], "az_g"] = 1e6 * (k + 1)
        f.data.loc[f.data.index[0], "alpha_vane_deg"] = -1e6 * (k + 1)
    cfg = FitConfig.paper_table1(
        inputs=("az_g",), degree=1, selection="all", scheduling={}, constant=False)
    m = FPNARX(cfg).fit(flights, flights)
    assert max(m.sigma2_.values()) < 1e-16
    assert m.parameters()[0][m.terms_.index("az_g[t-1]")] == pytest.approx(3.0, rel=1e-12)


def test_divergent_simulation_raises_instead_of_returning_inf():
    def system(s, rng):
        u = s["elevator_deg"]
        y = np.zeros_like(u)
        for t in range(1, len(u)):
            y[t] = 0.9 * y[t - 1] + u[t]
        return y

    flights = make_flights(system, 2, 400, seed=2, inputs=("elevator_deg",), levels=LEVELS)
    cfg = FitConfig.paper_table1(inputs=("elevator_deg",), ny=1, nu=0, degree=1, selection="all",
                    constant=False, scheduling={})
    m = FPNARX(cfg).fit(flights, flights)
    np.testing.assert_allclose(m.simulate(flights[0]),
                               flights[0].data["alpha_vane_deg"].to_numpy()[1:], atol=1e-8)
    ar = m.terms_.index("alpha_vane_deg[t-1]")
    m.coef_[ar, 0] = 1.5  # unstable pole
    with pytest.raises(SimulationDivergedError, match=r"syn0000: free-run simulation diverged"):
        m.simulate(flights[0])


def test_basic_linear_and_all_candidate_variants_fit():
    flights = static_flights(n_flights=2, n=500, noise=0.01)
    base = FitConfig.paper_table1(inputs=INPUTS3, scheduling={})
    lin = FPNARX(base.replace(degree=1, selection="all")).fit(flights, flights)
    assert len(lin.terms_) == 1 + 6
    full = FPNARX(base.replace(selection="all")).fit(flights, flights)
    assert len(full.terms_) == 28 and full.history_ == []


def test_fixed_terms_skip_phase_a_and_bad_terms_name_the_key(flights):
    terms = ("1", "az_g[t]", "ax_g[t-1]")
    m = FPNARX(CFG.replace(terms=terms)).fit(flights[:1], flights)
    assert tuple(m.terms_) == terms and m.history_ == []
    from aoa_vs.errors import ConfigError
    with pytest.raises(ConfigError, match="'terms'.*ax_g\\[t-3\\]"):
        FPNARX(CFG.replace(terms=("ax_g[t-3]",))).fit(flights[:1], flights)


def test_derived_lift_signal_is_computed_fitted_and_required_by_its_columns():
    def system(s, rng):
        return 0.5 + 4.0 * s["az_g"] / s["qbar_psf"]

    levels = dict(LEVELS, qbar_psf=(60.0, 5.0, 3.0))
    flights = make_flights(system, 3, 400, seed=6, inputs=("az_g", "qbar_psf"), levels=levels)
    cfg = FitConfig.paper_table1(
        inputs=("cl_norm",), nu=0, degree=1, selection="all", scheduling={},
        derived={"cl_norm": "az_g / qbar_psf"})
    m = FPNARX(cfg).fit(flights, flights)
    assert m.required_columns_ == ["az_g", "qbar_psf"]
    np.testing.assert_allclose(m.parameters()[0], [0.5, 4.0], rtol=1e-9)
    f = flights[0]
    np.testing.assert_allclose(m.simulate(f), f.data["alpha_vane_deg"].to_numpy(), atol=1e-10)
    bad = f.data.copy()
    bad["qbar_psf"] = 0.0
    with pytest.raises(ModelError, match="derived signal 'cl_norm'"):
        m.simulate(Flight(bad, f.meta))


def test_fit_refuses_mixed_or_unknown_sample_rates(flights):
    from dataclasses import replace

    from aoa_vs.errors import DataError
    other = Flight(flights[1].data, replace(flights[1].meta, sample_rate_hz=25.0))
    with pytest.raises(DataError, match="different sample rates"):
        FPNARX(CFG).fit([flights[0], other])
    with pytest.raises(DataError, match="unknown sample rate"):
        FPNARX(CFG).fit([flights[0].data.drop(columns="time_s")])


def test_estimation_flights_as_paths_on_an_executor_match_in_memory(flights, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    from aoa_vs.dataset import flight_path, write_flight

    paths = [write_flight(flight_path(tmp_path, "landing", "estimation", f.flight_id), f.data,
                          f.meta, required=list(f.data.columns)) for f in flights]
    ref = FPNARX(CFG).fit(flights[:2], flights)
    with ThreadPoolExecutor(2) as pool:
        m = FPNARX(CFG).fit(flights[:2], paths, executor=pool)
    assert m.to_dict() == ref.to_dict()


def test_an_array_flight_simulates_as_its_flight_and_fits_the_same(model, flights):
    """ArrayFlight (some columns of a flight as arrays, no frame) wherever a Flight is."""
    from aoa_vs.dataset import ArrayFlight

    def arrays(f):  # what a fit reads (the target too), as `aoa-vs fit` reads a file
        return ArrayFlight(f.meta, f.source, {c: f.data[c].to_numpy(dtype=float)
                                              for c in ["time_s", *model.config_.columns]})

    for f in flights:
        np.testing.assert_array_equal(model.simulate(arrays(f)), model.simulate(f))
    assert len(arrays(flights[0])) == len(flights[0])
    refit = FPNARX(model.config_).fit([arrays(f) for f in flights[:2]],
                                      [arrays(f) for f in flights[2:]])
    again = FPNARX(model.config_).fit(flights[:2], flights[2:])
    np.testing.assert_array_equal(refit.coef_, again.coef_)
    assert refit.terms_ == again.terms_


def test_the_fit_does_not_depend_on_how_many_threads_reduce_the_flights(flights, tmp_path):
    from aoa_vs.dataset import flight_path, write_flight

    paths = [write_flight(flight_path(tmp_path, "landing", "estimation", f.flight_id), f.data,
                          f.meta, required=list(f.data.columns)) for f in flights]
    one = FPNARX(CFG).fit(paths[:2], paths, workers=1)
    for n in (2, 3):
        assert FPNARX(CFG).fit(paths[:2], paths, workers=n).to_dict() == one.to_dict()
