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
    # synth.flight_frame makes alpha = A + B W Nz / qbar hold exactly on every sample, so least
    # squares must give A and B to rounding (measured 1e-14) and reproduce alpha on new flights.
    est = bl.LiftEquationAoA(target="alpha_true_deg").fit(structure, estimation)
    assert est.n_parameters_ == 2 and est.max_lag_ == 0
    np.testing.assert_allclose(est.coef_, [LIFT_A_DEG, LIFT_B], rtol=1e-10, atol=0)
    # Fitted on exactly the flights it was given.
    assert est.training_flights_ == [f.flight_id for f in (*structure, *estimation)]
    for f in load_flights(data, "landing", "validation"):
        np.testing.assert_allclose(est.simulate(f), f.data["alpha_true_deg"], rtol=0, atol=1e-9)
    # Against the vane (alpha + 0.05 deg noise) the same fit is no longer exact: the test above
    # would notice a baseline that silently fitted another column than its target.
    vane = bl.LiftEquationAoA(target="alpha_vane_deg").fit(structure, estimation)
    assert 1e-6 < np.max(np.abs(vane.coef_ - [LIFT_A_DEG, LIFT_B]) / np.abs([LIFT_A_DEG, LIFT_B]))


def test_lift_equation_falls_back_to_condition_weight(data):
    f = load_flights(data, "landing", "validation")[0]
    w = f.data["gross_weight_lbs"].iloc[0]
    g = type(f)(data=f.data.drop(columns="gross_weight_lbs"), meta=f.meta, path=f.path)
    np.testing.assert_allclose(bl.gross_weight(g), w)
    meta = type(f.meta)(**{**f.meta.__dict__, "conditions": {}})
    h = type(f)(data=g.data, meta=meta, path=f.path)
    with pytest.raises(ModelError, match="gross_weight_lbs"):
        bl.gross_weight(h)


def test_lift_equation_uses_the_fms_weight_when_logged(data):
    f = load_flights(data, "landing", "validation")[0]
    d = f.data.copy()
    d["gross_weight_fms_lbs"] = 1.01 * d["gross_weight_lbs"]
    g = type(f)(data=d, meta=f.meta, path=f.path)
    np.testing.assert_allclose(bl.gross_weight(g), 1.01 * f.data["gross_weight_lbs"])


def test_lift_equation_rejects_nonpositive_qbar(data):
    f = load_flights(data, "landing", "validation")[0]
    d = f.data.copy()
    d.loc[3, "qbar_psf"] = 0.0
    est = bl.LiftEquationAoA().fit([], [f])
    with pytest.raises(ModelError, match="qbar_psf"):
        est.simulate(type(f)(data=d, meta=f.meta, path=f.path))


def test_full_lift_equation_recovers_control_and_pitch_rate_terms(tmp_path):
    from aoa_vs.dataset import Flight

    from .synth import flight_frame

    a0, b, k_e, k_s, k_q = -2.0, 0.006, 0.3, -0.2, 40.0
    flights = []
    for i in range(4):
        d = flight_frame(600, 30 + i, 70000.0 + 3000 * i)
        t = d["time_s"].to_numpy()
        d["stabilizer_deg"] = -1.0 + 0.3 * np.sin(0.05 * t + i)
        d["q_dps"] = 2.0 * np.sin(1.1 * t + i)
        lift = (d["alpha_true_deg"] - a0 - k_e * d["elevator_deg"] - k_s * d["stabilizer_deg"]
                - k_q * d["q_dps"] / d["tas_kt"])
        d["qbar_psf"] = b * d["gross_weight_lbs"] * d["az_g"] / lift
        flights.append(Flight(data=d, meta=_meta(f"f{i}")))
    est = bl.LiftEquationAoA(target="alpha_true_deg", **bl.FULL_LIFT).fit(flights[:1], flights[1:3])
    assert est.max_lag_ == 1 and est.n_parameters_ == 9
    # [1, x(t), x(t-1), de(t), de(t-1), ih(t), ih(t-1), q/V(t), q/V(t-1)]
    np.testing.assert_allclose(est.coef_, [a0, b, 0, k_e, 0, k_s, 0, k_q, 0], atol=1e-6)
    f = flights[3]
    np.testing.assert_allclose(est.simulate(f), f.data["alpha_true_deg"].iloc[1:], atol=1e-8)
    assert set(est.required_columns_) == {"az_g", "qbar_psf", "elevator_deg", "stabilizer_deg",
                                          "q_dps", "tas_kt"}
    classic = bl.LiftEquationAoA(target="alpha_true_deg").fit([], flights[:3])
    assert np.max(np.abs(classic.simulate(f) - f.data["alpha_true_deg"])) > 0.1


def _meta(fid):
    from aoa_vs.dataset import FlightMeta

    return FlightMeta(flight_id=fid, regime="landing", split="estimation", sample_rate_hz=50.0,
                      aircraft="synthetic")
