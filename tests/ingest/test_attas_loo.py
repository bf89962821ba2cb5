"""Leave-one-manoeuvre-out virtual sensors on the ATTAS flight-test data, end to end.

Measured numbers are in examples/results/attas_loo.md (examples/attas_loo.py); the bounds here
sit just above them so that a regression in import, fit or simulation shows.
"""

import json
from pathlib import Path

import pytest

from aoa_vs import dataset
from aoa_vs.assess.loo import leave_one_out, worst
from aoa_vs.cli import main
from aoa_vs.errors import ModelError
from aoa_vs.ident import FPNARX, FitConfig
from aoa_vs.ingest.importer import import_logs
from tests.ingest.flight_test_data import ATTAS, needs

REPO = Path(__file__).resolve().parents[2]
MAPPING = REPO / "mappings" / "attas.toml"
CRUISE = ("fAttasElv1.mat", "fAttasAil1.mat", "fAttasRud1.mat")
STALL = "fAttas_qst01.asc"
VS = FitConfig.paper_table1(inputs=("cl_norm", "elevator_deg", "qhat_norm"), nu=0, degree=1,
               selection="all", scheduling={})
LS120 = FitConfig.paper_table1(selection="all", scheduling={})  # paper inputs, lags 0..1, degree 2
ONBOARD = FitConfig.paper_table1(
    inputs=("cl_lp_norm", "elevator_lp_deg", "qhat_lp_norm", "adothat_lp_norm"), nu=0, degree=1,
    selection="all", scheduling={})
POSTFLIGHT = FitConfig.paper_table1(inputs=("cl_zp_norm", "elevator_zp_deg", "qhat_zp_norm",
                               "adothat_zp_norm"), nu=0, degree=1, selection="all", scheduling={})

pytestmark = needs(ATTAS, "ATTAS")


@pytest.fixture(scope="module")
def manoeuvres(tmp_path_factory):
    out = tmp_path_factory.mktemp("attas")
    res = import_logs([ATTAS / f for f in (*CRUISE, STALL)], MAPPING, out, "clean", "estimation")
    return {r.flight_id: dataset.read_flight(r.path) for r in res}


def test_lift_equation_sensor_meets_the_peak_goal_on_unseen_cruise_manoeuvres(manoeuvres):
    flights = list(manoeuvres.values())
    vs = {r.flight_id: r for r in leave_one_out(flights, VS)}
    ls = {r.flight_id: r for r in leave_one_out(flights, LS120)}
    cruise = [Path(f).stem for f in CRUISE]
    vs_mse, vs_pse = worst([vs[f] for f in cruise])
    ls_mse, ls_pse = worst([ls[f] for f in cruise])
    assert vs_pse < 1.1  # measured 0.97 (Ail1)
    assert vs_mse < 0.14  # measured 0.132 (Elv1, a +0.1 deg flight-to-flight bias)
    assert ls_pse > 3.0 and ls_mse > 0.5  # measured 4.31 / 0.61: the 120 terms overfit
    assert vs[Path(STALL).stem].mean_abs_error_deg < 0.6  # measured 0.475: extrapolation
    stall = ls[Path(STALL).stem]  # the 120-term model leaves +-50 deg at the low speeds
    assert stall.diverged or stall.peak_abs_error_deg > 5.0
    assert {r.n_terms for r in vs.values()} == {4} and {r.n_terms for r in ls.values()} == {120}


def test_filtered_lift_and_kinematic_rate_sensors_cover_the_stall_approach(manoeuvres):
    """Low-passed inputs remove the accelerometer noise and buffet of the stall record; the
    kinematic AoA rate restores what the filter delays."""
    flights = list(manoeuvres.values())
    onboard = {r.flight_id: r for r in leave_one_out(flights, ONBOARD)}
    post = {r.flight_id: r for r in leave_one_out(flights, POSTFLIGHT)}
    cruise = [Path(f).stem for f in CRUISE]
    assert worst(onboard.values())[1] < 1.3  # measured 1.23 (qst01)
    cruise_mse, cruise_pse = worst([onboard[f] for f in cruise])
    assert cruise_mse < 0.19 and cruise_pse < 0.9  # measured 0.177 / 0.85
    assert worst(post.values())[1] < 1.1  # measured 1.03 (qst01): the peak goal everywhere
    assert worst(post.values())[0] < 0.35  # measured 0.323 (qst01, a -0.3 deg offset)


def run(argv):
    try:
        main([str(a) for a in argv])
    except SystemExit as exc:
        assert exc.code == 0, exc


def test_per_flight_offsets_meet_the_goal_on_the_cruise_manoeuvres_not_the_stall(manoeuvres):
    """With per-flight offsets the three cruise manoeuvres meet the goal held out; the stall
    approach carries its own offset, which no cruise manoeuvre predicts."""
    flights = list(manoeuvres.values())
    cfg = ONBOARD.replace(inputs=(*ONBOARD.inputs[:3], "adot_lp_dps"), flight_offsets="median")
    res = {r.flight_id: r for r in leave_one_out(flights, cfg)}
    cruise_mse, cruise_pse = worst([res[Path(f).stem] for f in CRUISE])
    assert cruise_mse < 0.12 and cruise_pse < 1.1  # measured 0.100 / 0.85
    stall = res[Path(STALL).stem]
    assert stall.outside_envelope_frac > 0.5 and stall.mean_abs_error_deg > 0.5  # 0.85, 0.73
    offsets = FPNARX(cfg).fit(flights, flights).flight_offsets_
    assert offsets["fAttas_qst01"] < -0.4  # measured -0.484 deg
    assert max(abs(offsets[Path(f).stem]) for f in CRUISE) < 0.1  # measured 0.060


def test_import_fit_validate_cli_on_one_fold(tmp_path, capsys):
    """Held-out elevator manoeuvre: import into the validation split, fit with a config file on
    the others, validate against the measured AoA; the report holds the numbers of the API."""
    data = tmp_path / "data"
    run(["import", *(ATTAS / f for f in (*CRUISE[1:], STALL)), "--mapping", MAPPING,
         "--out", data, "--regime", "clean", "--split", "estimation"])
    run(["import", ATTAS / CRUISE[0], "--mapping", MAPPING, "--out", data, "--regime", "clean",
         "--split", "validation"])
    cfg = REPO / "examples" / "attas_onboard_fit.toml"  # the README's example
    assert FitConfig.from_toml(cfg) == ONBOARD
    model = tmp_path / "clean.json"
    run(["fit", data, "--regime", "clean", "--out", model, "--config", cfg, "--quiet"])
    assert json.loads(model.read_text())["sample_rate_hz"] == 25.0
    report = tmp_path / "report"
    run(["validate", model, data, "--out", report, "--against", "vane", "--no-figures"])
    summary = json.loads((report / "summary.json").read_text())
    val = summary["regimes"]["clean"]["validation"]
    flights = [dataset.read_flight(p) for p in dataset.list_flight_files(data)]
    order = sorted(flights, key=lambda f: f.split != "validation")  # Elv1 first
    api = leave_one_out(order, ONBOARD)[0]
    assert api.flight_id == "fAttasElv1"
    assert val["n_flights"] == 1
    assert val["max_mean_abs_error_deg"] == pytest.approx(api.mean_abs_error_deg, rel=1e-9)
    assert val["max_peak_abs_error_deg"] == pytest.approx(api.peak_abs_error_deg, rel=1e-9)
    # the elevator manoeuvre's larger deflections lie partly outside the other three's range
    assert "1 flight(s) more than 5% outside the training envelope" in capsys.readouterr().err
    assert summary["envelope"]["clean"]["flights_outside"][0]["flight_id"] == "fAttasElv1"


def test_a_model_refuses_another_rate_until_the_log_is_resampled(manoeuvres, tmp_path):
    train = [manoeuvres["fAttasAil1"], manoeuvres["fAttasRud1"], manoeuvres["fAttas_qst01"]]
    model = FPNARX(VS).fit(train, train)
    (fast,) = import_logs([ATTAS / CRUISE[0]], MAPPING, tmp_path / "d50", "clean", "validation",
                          resample_hz=50.0)
    f50 = dataset.read_flight(fast.path)
    assert f50.meta.sample_rate_hz == 50.0 and len(f50) == 1251
    with pytest.raises(ModelError, match="50 Hz.*25"):
        model.simulate(f50)
    (back,) = import_logs([ATTAS / CRUISE[0]], MAPPING, tmp_path / "d25", "clean", "validation",
                          resample_hz=25.0)
    y = model.simulate(dataset.read_flight(back.path))
    assert len(y) == 626
