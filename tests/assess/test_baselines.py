import numpy as np
import pytest

from aoa_vs.assess import baselines as bl
from aoa_vs.dataset import load_flights
from aoa_vs.errors import ModelError

from .synth import LIFT_A_DEG, LIFT_B, write_dataset


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("bl"))


def test_kinematic_sign_convention():
    # Level flight at 5 deg AoA with thrust = drag: Nx = sin(5 deg), Nz = cos(5 deg), in g.
    a = np.radians(5.0)
    assert bl.kinematic_alpha_deg(np.sin(a), np.cos(a)) == pytest.approx(5.0)
    assert bl.kinematic_alpha_deg(-np.sin(a), np.cos(a)) == pytest.approx(-5.0)
    # Through zero g the principal value stays bounded (atan, not atan2).
    assert bl.kinematic_alpha_deg(0.05, -0.01) == pytest.approx(np.degrees(np.arctan(-5.0)))
    assert bl.kinematic_alpha_deg(0.0, 0.0) == 0.0


def test_kinematic_is_exact_on_consistent_flights(data):
    flights = load_flights(data, "landing", "validation")
    est = bl.KinematicAoA().fit([], load_flights(data, "landing", "estimation"))
    assert est.n_parameters_ == 0
    for f in flights:
        np.testing.assert_allclose(est.simulate(f), f.data["alpha_true_deg"], atol=1e-9)


def test_lift_equation_recovers_known_coefficients(data):
    structure = load_flights(data, "landing", "structure")
    estimation = load_flights(data, "landing", "estimation")
    est = bl.LiftEquationAoA(target="alpha_true_deg").fit(structure, estimation)
    np.testing.assert_allclose(est.coef_, [LIFT_A_DEG, LIFT_B], rtol=1e-8)
    # Fitted on exactly the flights it was given.
    assert est.training_flights_ == [f.flight_id for f in (*structure, *estimation)]
    for f in load_flights(data, "landing", "validation"):
        np.testing.assert_allclose(est.simulate(f), f.data["alpha_true_deg"], atol=1e-7)


def test_lift_equation_falls_back_to_condition_weight(data):
    f = load_flights(data, "landing", "validation")[0]
    w = f.data["gross_weight_lbs"].iloc[0]
    g = type(f)(data=f.data.drop(columns="gross_weight_lbs"), meta=f.meta, path=f.path)
    np.testing.assert_allclose(bl.gross_weight(g), w)
    meta = type(f.meta)(**{**f.meta.__dict__, "conditions": {}})
    h = type(f)(data=g.data, meta=meta, path=f.path)
    with pytest.raises(ModelError, match="gross_weight_lbs"):
        bl.gross_weight(h)


def test_lift_equation_rejects_nonpositive_qbar(data):
    f = load_flights(data, "landing", "validation")[0]
    d = f.data.copy()
    d.loc[3, "qbar_psf"] = 0.0
    est = bl.LiftEquationAoA().fit([], [f])
    with pytest.raises(ModelError, match="qbar_psf"):
        est.simulate(type(f)(data=d, meta=f.meta, path=f.path))
