"""The per-sample sensor against the batch simulation, on real JSBSim flights."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from aoa_vs.assess.envelope import envelope_of, outside
from aoa_vs.dataset import Flight
from aoa_vs.ident import load_model
from aoa_vs.runtime import StreamingSensor, load_spec
from aoa_vs.runtime.sensor import DIVERGED, INPUT, OK, WARMUP

MODELS = ("paper", "feedback", "table1")


def _table(sensor: StreamingSensor, flight: Flight) -> dict[str, np.ndarray]:
    return {c: flight.data[c].to_numpy() for c in sensor.columns}


@pytest.mark.parametrize("name", MODELS)
def test_runtime_equals_batch_simulate_on_every_flight(demo, name):
    path = demo.models[name]
    model, sensor = load_model(path), StreamingSensor(load_spec(path))
    lag = model.max_lag_
    flights = demo.flights("estimation", "validation")
    assert len(flights) == 10
    worst = 0.0
    for f in flights:
        r = sensor.run(_table(sensor, f))
        assert list(r["status"][:lag]) == [WARMUP] * lag and np.isnan(r["alpha_deg"][:lag]).all()
        assert (r["status"][lag:] == OK).all()
        worst = max(worst, float(np.max(np.abs(r["alpha_deg"][lag:] - model.simulate(f)))))
    print(f"\nruntime vs simulate, {name}: max |difference| {worst:.3g} deg")  # pytest -s
    assert worst <= 1e-12, worst


def test_the_three_models_cover_what_the_runtime_evaluates(demo):
    paper, fb, t1 = (load_spec(demo.models[n]) for n in MODELS)
    assert paper.max_lag == 15 and paper.degree == 1 and paper.basis == ("1", "mach_mach")
    assert paper.regressor_signals[0].expression is not None  # the derived lift regressor
    assert paper.weight_columns == ("gross_weight_fms_lbs",)
    assert fb.feedback and fb.ny == 2 and fb.degree == 2 and fb.weight_columns
    assert not t1.feedback and t1.degree == 2 and len(t1.basis) == 4 and not t1.weight_columns


@pytest.mark.parametrize("name", ["paper", "feedback"])
def test_weight_sensitivity_is_the_derivative_of_the_batch_output(demo, name):
    """d alpha / d ln W against central differences of simulate with the FMS weight scaled
    by (1 +- h), through the derived lift regressor and (feedback) the output recursion."""
    path = demo.models[name]
    model, sensor = load_model(path), StreamingSensor(load_spec(path))
    f = demo.flights("validation")[0]
    r = sensor.run(_table(sensor, f))
    h = 1e-5

    def sim(k: float) -> np.ndarray:
        d = f.data.copy()
        d["gross_weight_fms_lbs"] *= k
        return model.simulate(Flight(d, f.meta))

    fd = (sim(1 + h) - sim(1 - h)) / (2 * h)
    lag = model.max_lag_
    # about 0.1-0.2 deg per % of weight (bench/results/paper.md): a real, large effect
    assert 5.0 < np.median(np.abs(fd)) < 50.0
    np.testing.assert_allclose(r["dalpha_dlnw_deg"][lag:], fd, rtol=1e-6, atol=1e-8)


def test_bad_input_restarts_the_sensor_like_a_new_flight(demo):
    path = demo.models["paper"]
    model, sensor = load_model(path), StreamingSensor(load_spec(path))
    f = demo.flights("validation")[1]
    k, lag = 400, model.max_lag_
    table = _table(sensor, f)
    table["az_g"] = table["az_g"].copy()
    table["az_g"][k] = math.nan
    r = sensor.run(table)
    assert r["status"][k] == INPUT and np.isnan(r["alpha_deg"][k])
    assert (r["status"][k + 1: k + 1 + lag] == WARMUP).all()
    assert (r["status"][k + 1 + lag:] == OK).all() and (r["status"][lag:k] == OK).all()
    # after the restart the sensor is the batch model on the rest of the flight
    rest = Flight(f.data.iloc[k + 1:].reset_index(drop=True), f.meta)
    assert np.max(np.abs(r["alpha_deg"][k + 1 + lag:] - model.simulate(rest))) <= 1e-12


def test_feedback_warm_up_needs_a_start_value(demo):
    spec = load_spec(demo.models["feedback"])
    assert spec.target.name in spec.columns  # the target starts the recursion
    f = demo.flights("validation")[0]
    sensor = StreamingSensor(spec)
    table = _table(sensor, f)
    table[spec.target.name] = np.full(len(f), math.nan)  # no true value on board
    r = sensor.run(table)
    assert set(r["status"]) == {INPUT}
    # after warm-up the target column is not read: a missing true AoA does not matter
    table = _table(sensor, f)
    table[spec.target.name] = table[spec.target.name].copy()
    table[spec.target.name][spec.max_lag + 5:] = math.nan
    r2 = sensor.run(table)
    ref = sensor.run(_table(sensor, f))
    np.testing.assert_array_equal(r2["alpha_deg"], ref["alpha_deg"])
    # another column can start it: the vane is the target here, so starting from it is equal
    other = StreamingSensor(spec, initial_column="alpha_vane_deg")
    assert other.columns[-1] == "alpha_vane_deg"


def test_divergence_bound_restarts(demo):
    spec = load_spec(demo.models["paper"])
    tight = dataclasses.replace(spec, bound_scaled=0.5)  # |alpha| / 3.1 deg > 0.5 on approach
    sensor = StreamingSensor(tight)
    r = sensor.run(_table(sensor, demo.flights("validation")[0]))
    assert DIVERGED in set(r["status"])
    after = np.flatnonzero(r["status"] == DIVERGED)[0] + 1
    assert (r["status"][after: after + spec.max_lag] == WARMUP).all()


def test_envelope_flag_is_the_assessment_rule_per_sample(demo):
    model = load_model(demo.models["paper"])
    env = envelope_of(model, demo.flights("estimation")[:2])  # a narrow envelope
    spec = load_spec(demo.models["paper"], env.to_dict())
    sensor = StreamingSensor(spec)
    for f in demo.flights("validation"):
        mask, _ = outside(env, f)
        r = sensor.run(_table(sensor, f))
        np.testing.assert_array_equal(r["outside_envelope"], mask)
    assert mask.any() and not mask.all()


def test_step_mapping_and_step_agree(demo):
    spec = load_spec(demo.models["paper"])
    a, b = StreamingSensor(spec), StreamingSensor(spec)
    f = demo.flights("validation")[0]
    rows = f.data.iloc[:40]
    for _, row in rows.iterrows():
        ea = a.step_mapping(row.to_dict())
        eb = b.step([row[c] for c in b.columns])
        assert ea == eb
    assert ea.valid and ea.index == 39
