"""examples/citation.py: its manoeuvre windows and cross-validation on known answers, its report
from its own JSON, and the Citation pipeline end to end (import, fit with
scenarios/fit-citation.toml, validate against the vane) on a slice of each flight."""

import importlib.util
import json

import numpy as np
import pandas as pd
import pytest

from aoa_vs import dataset
from aoa_vs.cli import main
from aoa_vs.dataset import Flight, FlightMeta
from aoa_vs.ident import FPNARX, FitConfig
from tests.ingest.flight_test_data import CITATION, REPO, needs

SPEC = importlib.util.spec_from_file_location("citation", REPO / "examples" / "citation.py")
ex = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(ex)
FS = 10.0


def frame(n: int) -> pd.DataFrame:
    t = np.arange(n) / FS
    z = np.zeros(n)
    return pd.DataFrame({"time_s": t, "alpha_vane_deg": z + 4.0, "elevator_deg": z - 1.0,
                         "aileron_deg": z, "rudder_deg": z, "phi_deg": z, "q_dps": z,
                         "cas_kt": z + 160.0, "hdot_fps": z})


def test_manoeuvre_kinds_on_a_made_up_flight():
    d = frame(5000)  # 500 s
    t = d["time_s"].to_numpy()
    dutch = (t >= 100) & (t < 104)
    d.loc[dutch, "rudder_deg"] = 6.0 * np.sign(np.sin(2 * np.pi * (t[dutch] - 100) / 4))
    phug = (t >= 200) & (t < 340)  # 3.5 cycles of 40 s, +-8 kt, elevator held
    d.loc[phug, "cas_kt"] = 160.0 + 8.0 * np.sin(2 * np.pi * (t[phug] - 200) / 40)
    d.loc[phug, "hdot_fps"] = 20.0
    short = (t >= 400) & (t < 402)  # a 2-s elevator doublet at 10 deg/s
    d.loc[short, "elevator_deg"] = -1.0 + 3.0 * np.sign(np.sin(np.pi * (t[short] - 400)))
    d.loc[(t >= 450) & (t < 460), "alpha_vane_deg"] = 11.0
    kinds = ex.manoeuvre_kinds(d, FS)
    at = {s: kinds[int(s * FS)] for s in (50, 101, 115, 130, 250, 300, 401, 408, 455, 462, 480)}
    assert at == {50: "stationary", 101: "lateral", 115: "lateral", 130: "stationary",
                  250: "phugoid", 300: "phugoid", 401: "short period", 408: "short period",
                  455: "high AoA", 462: "high AoA", 480: "stationary"}
    spans = [w for w in ex.windows(kinds, t) if w[0] == "phugoid"]
    assert len(spans) == 1 and 200 < spans[0][1] < 215 and 320 < spans[0][2] < 340


def flight(fid: str, n: int, seed: int) -> Flight:
    rng = np.random.default_rng(seed)
    x = rng.normal(size=n)
    data = pd.DataFrame({"time_s": np.arange(n) / FS, "u_norm": x, "alpha_vane_deg": 2 + 3 * x})
    return Flight(data=data, meta=FlightMeta(flight_id=fid, regime="clean", split="estimation",
                                             sample_rate_hz=FS, aircraft="synthetic"))


def test_blocks_are_dealt_round_robin_and_cv_finds_an_exact_law():
    f = flight("f", 6300, 1)  # 630 s: blocks of 120 s, the last one 30 s
    folds = ex.blocks(f)
    assert [len(fold) for fold in folds] == [2, 1, 1, 1, 1]
    assert [b.flight_id for b in folds[0]] == ["f_block0", "f_block5"]
    assert sum(len(b) for fold in folds for b in fold) == 6300
    cfg = FitConfig.paper_table1(target="alpha_vane_deg", inputs=("u_norm",), ny=0, nu=0, degree=1,
                    selection="all", scheduling={})
    cv = ex.within_flight_cv(f, cfg)
    assert cv["max_mse_deg"] < 1e-9 and cv["max_pse_deg"] < 1e-8 and cv["score"] < 1e-7


def test_goal_score_and_choice():
    assert ex.goal_score(0.12, 0.55) == pytest.approx(1.0)
    assert ex.goal_score(0.06, 2.2) == pytest.approx(2.0)
    assert ex.choose({"a": {"score": 1.2}, "b": {"score": 0.9}, "c": {"score": 0.9}}) == "b"


def test_recommended_file_is_one_of_the_configurations_tried():
    rec = FitConfig.from_toml(REPO / "scenarios" / "fit-citation.toml")
    assert rec.target == "alpha_vane_deg" and rec.ny == 0
    assert any(rec.to_dict() == c.to_dict() for c in ex.CONFIGS.values())


def test_the_report_is_written_from_its_json():
    results = REPO / "examples" / "results"
    r = json.loads((results / "citation.json").read_text())
    assert ex.report_markdown(r) == (results / "citation.md").read_text()
    rec = FitConfig.from_toml(REPO / "scenarios" / "fit-citation.toml")
    assert r["recommended"]["file_matches"]
    assert rec.to_dict() == ex.CONFIGS[r["recommended"]["label"]].to_dict()
    assert list(r["configurations"]) == list(ex.CONFIGS)


def test_spread_has_the_asked_mean_and_sd_in_a_fixed_order():
    a = ex.spread(34, 0.01, 1)
    assert a.mean() == pytest.approx(0.0, abs=1e-15) and a.std(ddof=1) == pytest.approx(0.01)
    assert np.array_equal(a, ex.spread(34, 0.01, 1)) and not np.array_equal(a, np.sort(a))


def lift_flight(fid: str, n: int, ramp_kg: float, entered_kg: float, seed: int,
                noise_deg: float = 0.02) -> Flight:
    """A made-up flight whose vane follows a lift equation alpha = -1 + 45 W n / qbar / 1000
    (lbs, psf) exactly, plus noise, with the sensor's weight from ``entered_kg`` and the truth
    from ``ramp_kg``; qbar swings slowly (AoA 2.6 .. 6.8 deg), the load factor by 5 %."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    fuel_lbs = 0.2 * t  # 720 lbs/h
    w_true = (ramp_kg - 0.45359237 * fuel_lbs) * 9.80665 / 4.4482216152605
    w_entered = (entered_kg - 0.45359237 * fuel_lbs) * 9.80665 / 4.4482216152605
    qbar = 135.0 + 50.0 * np.sin(2 * np.pi * t / 900.0) + rng.normal(0.0, 0.3, n)
    az = 1.0 + 0.05 * np.sin(2 * np.pi * t / 7.0)
    cl = w_true * az / qbar / 1000.0
    alpha = -1.0 + 45.0 * cl
    data = pd.DataFrame({
        "time_s": t, "alpha_vane_deg": alpha + rng.normal(0.0, noise_deg, n),
        "alpha_true_deg": alpha, "az_g": az, "qbar_psf": qbar, "gross_weight_lbs": w_entered,
        "fuel_used_lbs": fuel_lbs, "q_dps": np.zeros(n), "tas_kt": np.full(n, 200.0)})
    data["alpha_true_deg"] = data["alpha_vane_deg"]  # as the mapping: the vane's signal
    meta = FlightMeta(flight_id=fid, regime="clean", split="estimation", sample_rate_hz=FS,
                      aircraft="synthetic",
                      extra={"constants": {"ramp_mass_kg": {"value": entered_kg}}})
    return Flight(data=data, meta=meta)


def test_training_blocks_carry_the_marks_and_keep_the_truth():
    f = lift_flight("train", 6000, 6700.0, 6700.0, 1)
    plain, marked = ex.training_blocks(f)
    assert len(plain) == len(marked) == 5
    eps = [m.data[ex.WEIGHT].iloc[0] / m.data[ex.TRUE_WEIGHT].iloc[0] - 1 for m in marked]
    beta = [(m.data[ex.TARGET] - p.data[ex.TARGET]).mean()
            for m, p in zip(marked, plain, strict=True)]
    assert np.allclose(eps, ex.spread(5, ex.CAL_WEIGHT_SD, 1))
    assert np.allclose(beta, ex.spread(5, ex.CAL_VANE_SD_DEG, 2))
    for m, p in zip(marked, plain, strict=True):
        assert np.array_equal(m.data[ex.TRUE_WEIGHT], p.data[ex.WEIGHT])
        assert np.array_equal(m.data[ex.REFERENCE], p.data[ex.REFERENCE])


def test_entered_error_of_a_ramp_mass():
    f = lift_flight("f", 600, 6700.0, 7035.0, 1)
    fuel_kg = 0.45359237 * f.data["fuel_used_lbs"].to_numpy()[:300]
    want = np.mean(335.0 / (6700.0 - fuel_kg))
    assert ex.entered_error(f, 6700.0, 300) == pytest.approx(want, rel=1e-12)
    assert want > 0.05


def test_the_calibration_finds_a_mis_entered_mass_on_a_lift_equation_flight():
    """The sensor is exact up to the vane noise: the calibration learned on the training
    flight's blocks estimates a held-out flight's +8 % entered mass within its sd and flags
    it, does not flag the right mass, and the calibrated sensor after the window has no bias."""
    cfg = ex._linear(["cl_norm"], 0)
    train = lift_flight("train", 12000, 6700.0, 6700.0, 1)
    model = ex._quiet_fit(FPNARX(cfg), [train], [train])
    cal = ex.learn_on(train, model)
    assert cal.training["flights"] == 10 and cal.vane.gain == pytest.approx(1.0)
    for entered, flagged in ((6700.0, False), (6700.0 * 1.08, True)):
        held = lift_flight("held", 3000, 6700.0, entered, 2)
        row, e = ex.calibrate_on(cal, model, held, 6700.0)
        assert row["status"] == "calibrated" and row["weight_flag"] is flagged
        assert abs(row["weight_error_estimated_pct"] - row["weight_error_true_pct"]) < max(
            0.5, 3 * row["weight_error_std_pct"])
        assert row["scored_s"] == pytest.approx(270.0, abs=0.2)
        assert np.isnan(e[:300]).all() and abs(row["calibrated_after_window"]["bias_deg"]) < 0.01
    assert row["weight_error_true_pct"] > 8.0
    assert row["uncalibrated_after_window"]["bias_deg"] < -0.25  # measured -0.31: reads heavy
    # the window started every 60 s: windows at 0, 60, 120, 180 s (the last 30 s before the
    # end); every one flags the wrong mass, none the right one
    sweep = ex.window_sweep(cal, model, {"right": lift_flight("held", 3000, 6700.0, 6700.0, 2),
                                         "heavy": held}, 6700.0)
    assert [w["window_start_s"] for w in sweep["heavy"]["per_window"]] == [0, 60, 120, 180]
    assert (sweep["right"]["flagged"], sweep["heavy"]["flagged"]) == (0, 4)
    assert sweep["heavy"]["refused"] == 0 and sweep["heavy"]["weight_error_miss_rms_pct"] < 0.5
    assert sweep["heavy"]["calibrated_better"] == 4


def run(argv):
    try:
        main([str(a) for a in argv])
    except SystemExit as exc:
        assert exc.code == 0, exc


#: the eigenmotion part of each flight (aperiodic roll, Dutch roll, spiral, phugoid), s
SLICES = {"reference-2019": (3400.0, 4300.0), "b23-2019": (3000.0, 3900.0)}


@needs(CITATION, "Citation")
def test_import_fit_validate_on_a_slice_of_each_flight(tmp_path):
    """Fit on 900 s of the reference flight, validate on 900 s of b23 against the vane: the
    report holds the numbers of the API, and the sensor beats the lift equation there."""
    full = tmp_path / "full"
    mapping = "citation"  # the shipped mapping, by name
    run(["import", CITATION / "reference-2019", "--mapping", mapping, "--out", full,
         "--regime", "clean", "--split", "estimation"])
    run(["import", CITATION / "b23-2019", "--mapping", mapping, "--out", full, "--regime",
         "clean", "--split", "validation"])
    data = tmp_path / "slices"
    for f in (dataset.read_flight(p) for p in dataset.list_flight_files(full)):
        lo, hi = SLICES[f.flight_id]
        t = f.data["time_s"]
        part = f.data[(t >= lo) & (t < hi)].reset_index(drop=True)
        dataset.write_flight(dataset.flight_path(data, f.regime, f.split, f.flight_id), part,
                             f.meta)
    cfg_path = REPO / "scenarios" / "fit-citation.toml"
    model = tmp_path / "clean.json"
    run(["fit", data, "--regime", "clean", "--out", model, "--config", cfg_path, "--quiet"])
    assert json.loads(model.read_text())["sample_rate_hz"] == 10.0
    report = tmp_path / "report"
    run(["validate", model, data, "--out", report, "--against", "vane", "--no-figures"])
    summary = json.loads((report / "summary.json").read_text())
    val = summary["regimes"]["clean"]["validation"]
    train, held = (dataset.load_flights(data, "clean", s)[0] for s in ("estimation",
                                                                      "validation"))
    api = FPNARX(FitConfig.from_toml(cfg_path)).fit([train], [train])
    e = held.data["alpha_vane_deg"].to_numpy()[api.max_lag_:] - api.simulate(held)
    assert val["n_flights"] == 1
    assert val["max_mean_abs_error_deg"] == pytest.approx(np.abs(e).mean(), rel=1e-9)
    assert val["max_peak_abs_error_deg"] == pytest.approx(np.abs(e).max(), rel=1e-9)
    lift = ex.LiftEquationAoA(target="alpha_vane_deg").fit([train], [])
    e_lift = held.data["alpha_vane_deg"].to_numpy() - lift.simulate(held)
    # measured 0.038 / 0.50 deg, the lift equation 0.111 / 2.04 (the Dutch roll it cannot see)
    assert np.abs(e).max() < 0.5 * np.abs(e_lift).max()
    assert np.abs(e).mean() < 0.5 * np.abs(e_lift).mean()


@needs(CITATION, "Citation")
def test_the_calibrated_rows_of_the_report_are_what_the_api_gives(tmp_path):
    """b23-2019 held out: protocol B's sensor fitted on the reference flight, the calibration
    learned there, run on b23 as imported and with its ramp mass mis-entered by +5 % through
    --set: the report's rows (JSON) to 6 digits; the +5 % entry flagged, the right mass not."""
    r = json.loads((REPO / "examples" / "results" / "citation.json").read_text())
    want = r["calibrated_sensor"]["b23-2019"]
    flights = {f.flight_id: f for f in ex.load_flights(CITATION, tmp_path / "a")}
    train, held = flights["reference-2019"], flights["b23-2019"]
    entries = ex.load_misentered(CITATION, [held], tmp_path / "b")
    model = ex._quiet_fit(FPNARX(ex.CONFIGS[want["label"]]), [train], [train])
    cal = ex.learn_on(train, model)
    mass = r["flights"]["b23-2019"]["ramp_mass_kg"]
    for name, f in (("as loaded", held), ("ramp mass +5%", entries["b23-2019"]["ramp mass +5%"])):
        got, _ = ex.calibrate_on(cal, model, f, mass)
        got = ex._round(got)
        for key in ("weight_error_true_pct", "weight_error_estimated_pct", "weight_flag",
                    "calibrated_after_window", "uncalibrated_after_window"):
            assert got[key] == pytest.approx(want["entries"][name][key], rel=1e-5), (name, key)
    assert want["entries"]["ramp mass +5%"]["weight_flag"]
    assert not want["entries"]["as loaded"]["weight_flag"]
