"""Cross-validated calibration residuals on a synthetic system with known terms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from aoa_vs.errors import ConfigError, DataError
from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ident.synthetic import make_flights
from aoa_vs.monitor.crossval import assign_folds, cross_validated_sensor, refit, refit_config
from aoa_vs.monitor.evaluate import calibrate_on_flights, model_virtual_sensor

INPUTS = ("az_g", "ax_g", "tas_kt")
LEVELS = {n: (0.0, 0.3, 1.0) for n in INPUTS}


def _system(s, rng):
    """y = 1 + 2 az[t] - ax[t-1] + white noise + a per-flight bias the model cannot know."""
    az, ax = s["az_g"], s["ax_g"]
    y = 1.0 + 2.0 * az + 0.5 * rng.standard_normal() + 0.1 * rng.standard_normal(len(az))
    y[1:] -= ax[:-1]
    return y


@pytest.fixture(scope="module")
def fitted():
    flights = make_flights(_system, 12, 400, seed=7, inputs=INPUTS, levels=LEVELS, pole=0.8)
    cfg = FitConfig.paper_table1(
        target="alpha_vane_deg", inputs=INPUTS, ny=0, nu=1, derived={}, degree=2, selection="err",
        max_terms=12, scheduling={})
    model = FPNARX(cfg).fit(flights[:4], flights[4:])
    return model, flights


def _rms2(noise, ids) -> float:
    pf = [noise.per_flight[f] for f in ids]
    return float(np.mean([p["mean_deg"] ** 2 + p["sigma_r_deg"] ** 2 for p in pf]))


def test_refit_with_fixed_terms_reproduces_the_model(fitted):
    model, flights = fitted
    assert model.history_  # phase (a) ran on the original fit
    cfg = refit_config(model)
    assert cfg.terms == tuple(model.terms_)
    again = refit(model, {f.flight_id: f for f in flights})
    assert again.history_ == [] and again.terms_ == model.terms_
    assert again.fingerprint_ == model.fingerprint_
    np.testing.assert_allclose(again.coef_, model.coef_, rtol=1e-10, atol=1e-12)


def test_folds_split_each_role_and_models_never_see_their_fold(fitted):
    model, flights = fitted
    fold = assign_folds(model, 4)
    assert set(fold) == set(model.training_flights_)
    for k in range(4):
        held = {f for f, i in fold.items() if i == k}
        assert sum(f in held for f in model.structure_flights_) == 1
        assert sum(f in held for f in model.estimation_flights_) == 2
        m = refit(model, {f.flight_id: f for f in flights}, frozenset(held))
        assert not held & set(m.training_flights_)


def test_out_of_fold_residuals_are_larger_than_in_sample(fitted):
    model, flights = fitted
    ins = calibrate_on_flights(flights, model_virtual_sensor(model), source="t")
    vs = cross_validated_sensor(model, flights, 4, source="t")
    cv = calibrate_on_flights(flights, vs, source="t")
    # the pooled constant absorbs the mean of the estimation flights' biases: in sample each
    # flight's own bias is partly fitted (mean square (1 - 1/8) tau^2), out of fold it is not
    # ((1 + 1/6) tau^2 with 6 of 8 flights in each refit)
    est = model.estimation_flights_
    assert _rms2(cv, est) > 1.2 * _rms2(ins, est)
    assert cv.n_flights == ins.n_flights == 12
    assert cv.sigma_e_deg >= ins.sigma_e_deg
    # a flight outside the training set is simulated by the model itself
    extra = make_flights(_system, 1, 400, seed=99, inputs=INPUTS, levels=LEVELS, pole=0.8,
                         prefix="new")[0]
    np.testing.assert_array_equal(vs(extra)[0], model.simulate(extra))


def test_missing_or_different_training_flights_and_bad_folds_are_errors(fitted):
    model, flights = fitted
    with pytest.raises(DataError, match=r"training flight syn0000 is not among .* in-sample"):
        cross_validated_sensor(model, flights[1:], 4, source="DIR")
    changed = flights[5].data.copy()
    changed["az_g"] = changed["az_g"] + 0.01
    other = [*flights[:5], dataclasses.replace(flights[5], data=changed), *flights[6:]]
    with pytest.raises(DataError, match="fingerprint"):
        cross_validated_sensor(model, other, 4, source="DIR")
    for k in (1, 13):
        with pytest.raises(ConfigError, match="folds"):
            cross_validated_sensor(model, flights, k, source="DIR")
