"""In-flight calibration: known answers on synthetic flights, refusal, freeze, model file."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from aoa_vs.calibration import (
    CALIBRATED,
    REFUSED,
    CalibrationDesign,
    CalibrationSpec,
    Calibrator,
    VaneModel,
    _information,
    _posterior,
    airframe_evidence,
    airframe_shift,
    airframe_update,
    calibrate_flight,
    calibration_of,
    lagged,
    learn_calibration,
    parse_design,
    prior_of,
    window_end_state,
)
from aoa_vs.dataset import FlightMeta, flight_path, write_flight
from aoa_vs.errors import ConfigError, ModelError
from aoa_vs.ident import FPNARX, FitConfig, fit_dataset, load_model

RATE = 50.0
VANE = VaneModel(lag_s=0.05, gain=1.0, q_coef=-20.0)
LIFT_A_DEG, LIFT_B = -10.0, 0.0035  # alpha = A + B W nz / qbar (deg, lbs, psf)


def manoeuvre(n: int, seed: int) -> dict[str, np.ndarray]:
    """A manoeuvring flight: AoA, pitch rate, airspeed, load factor (no sensor errors)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    ph = rng.uniform(0, 2 * np.pi, 5)
    alpha = 4.0 + 1.5 * np.sin(0.5 * t + ph[0]) + 0.7 * np.sin(1.9 * t + ph[1])
    q = 2.0 * np.cos(0.5 * t + ph[0]) + 1.5 * np.cos(1.9 * t + ph[1])
    tas = 140.0 + 4.0 * np.sin(0.05 * t + ph[2])
    az = 1.0 + 0.12 * np.sin(0.8 * t + ph[3]) + 0.05 * np.sin(2.3 * t + ph[4])
    return {"t": t, "alpha": alpha, "q": q, "tas": tas, "az": az}


def synthetic(n: int = 2500, eps: float = 0.0, b: float = 0.0, beta: float = 0.0,
              seed: int = 0, noise: float = 0.0) -> dict[str, np.ndarray]:
    """Sensor estimate ``y`` with a weight scale error and an offset, its sensitivity ``s``
    and the vane (lag, pitch-rate term, own offset ``beta``), with white noise if asked."""
    m = manoeuvre(n, seed)
    rng = np.random.default_rng(seed + 1000)
    s = 1.0 * (m["alpha"] - LIFT_A_DEG)  # the lift part of the estimate, deg per unit ln W
    y = m["alpha"] + eps / (1 + eps) * s + b + noise * rng.standard_normal(n)
    vane = lagged(VANE.gain * m["alpha"] + VANE.q_coef * m["q"] / m["tas"], VANE.lag_s, RATE)
    vane = vane + beta + noise * rng.standard_normal(n)
    return {"y": y, "s": s, "vane": vane, "q": m["q"], "tas": m["tas"], "alpha": m["alpha"]}


def calibration(noise_deg: float = 0.07, sd=(0.01, 0.005, 0.1, 0.05),
                residual_limit_deg: float = 0.2, **design) -> CalibrationSpec:
    return CalibrationSpec(design=CalibrationDesign(**design), vane=VANE, mean=(0.0, 0.0, 0.0, 0.0),
                       cov=tuple(map(tuple, np.diag(np.square(sd)))),
                       noise_var_deg2=noise_deg ** 2, residual_limit_deg=residual_limit_deg,
                       rate_hz=RATE)


def run(cal, f, alarm=None, airframe=None):
    return calibrate_flight(cal, f["y"], f["s"], f["vane"], f["q"], f["tas"], alarm, airframe)


def test_known_weight_error_and_offset_are_recovered():
    """Noise-free, slope error and vane offset pinned by their priors: the data alone give
    kappa (from how the residual follows s) and b (from its level)."""
    cal = calibration(sd=(0.05, 1e-6, 1.0, 1e-6))
    f = synthetic(eps=0.02, b=0.3)
    tr = run(cal, f)
    st = tr.final
    assert st.status == CALIBRATED and st.frozen_by == "window" and st.reason == ""
    assert st.weight_error == pytest.approx(0.02, abs=2e-5)
    assert st.offset_deg == pytest.approx(0.3, abs=2e-4)
    after = np.isfinite(tr.calibrated_deg)
    assert after.sum() == len(after) - round(30 * RATE)
    np.testing.assert_allclose(tr.calibrated_deg[after], f["alpha"][after], atol=2e-4)
    assert not st.weight_flag  # 2 %: an ordinary error, inside the ordinary prior's reach


def test_gross_entry_error_is_flagged_with_its_size_and_ordinary_one_is_not():
    cal = calibration()
    gross = run(cal, synthetic(eps=0.08, seed=3, noise=0.05)).final
    assert gross.weight_flag and gross.status == CALIBRATED
    assert 10.0 - 1 / RATE <= gross.weight_flag_time_s < 30.0  # after min_window_s of data
    assert gross.weight_flag_error == pytest.approx(0.08, abs=0.01)  # on 10 s of data
    assert gross.weight_error == pytest.approx(0.08, abs=0.005) and gross.p_entry > 0.999
    ordinary = run(cal, synthetic(eps=0.01, seed=4, noise=0.05)).final
    assert not ordinary.weight_flag and ordinary.p_entry < 0.01
    assert ordinary.weight_error == pytest.approx(0.01, abs=0.004)


def test_vane_offset_is_shared_by_the_priors():
    """The data see only b - beta; equal prior spreads split an observed offset in half."""
    cal = calibration(sd=(1e-4, 1e-6, 0.1, 0.1))
    st = run(cal, synthetic(b=0.1, beta=-0.1)).final
    assert st.offset_deg == pytest.approx(0.1, abs=2e-3)  # (b - beta) / 2
    assert st.vane_offset_deg == pytest.approx(-0.1, abs=2e-3)


def test_stuck_vane_is_refused_with_the_reason():
    f = synthetic(eps=0.01, seed=5, noise=0.02)
    f["vane"] = np.full_like(f["vane"], f["vane"][0])
    tr = run(calibration(), f)
    st = tr.final
    assert st.status == REFUSED and "vane and sensor disagree" in st.reason
    assert not st.weight_flag
    after = np.isfinite(tr.calibrated_deg)
    np.testing.assert_array_equal(tr.calibrated_deg[after], f["y"][after])  # uncalibrated


def test_vane_of_the_wrong_gain_is_refused_for_its_scale():
    """A vane that reads half the AoA swing: only an absurd weight error (~100 %) would
    explain it; the scale check refuses instead of absorbing it (nor is the weight flagged)."""
    f = synthetic(seed=9, noise=0.02)
    f["vane"] = 0.5 * (f["vane"] - f["vane"].mean()) + f["vane"].mean()
    st = run(calibration(residual_limit_deg=np.inf), f).final
    assert st.status == REFUSED and "in scale" in st.reason and not st.weight_flag


def test_vane_offset_beyond_the_model_error_is_refused():
    """A vane 2 deg off from the start: the V hypothesis wins, nothing is absorbed."""
    st = run(calibration(), synthetic(beta=2.0, seed=6, noise=0.02)).final
    assert st.status == REFUSED and "offset" in st.reason and st.p_vane > 0.5
    assert not st.weight_flag


def test_alarm_freezes_at_once_on_what_came_before():
    cal = calibration()
    f = synthetic(eps=0.01, b=0.1, seed=7, noise=0.02)
    k = round(12 * RATE)
    alarm = np.arange(len(f["y"])) >= k
    tr, ref = run(cal, f, alarm), run(cal, f)
    st = tr.final
    assert st.status == CALIBRATED and st.frozen_by == "monitor alarm"
    assert st.time_s == pytest.approx(12.0) and st.samples == k
    # the state is that after sample k - 1 of the same flight without alarm
    assert st.kappa == ref.kappa[k - 1] and st.correction_deg == ref.correction_deg[k - 1]
    assert np.isnan(tr.calibrated_deg[: k + 1]).all()
    assert np.isfinite(tr.calibrated_deg[k + 1:]).all()
    assert (tr.kappa[k:] == st.kappa).all()
    early = run(cal, f, np.arange(len(f["y"])) >= round(2 * RATE)).final
    assert early.status == REFUSED and "monitor alarm at t=2.00 s" in early.reason


def _per_sample(cal, f, alarm=None):
    c = Calibrator(cal)
    al = np.zeros(len(f["y"]), bool) if alarm is None else alarm
    return [c.update(*x, bool(a)) for *x, a in zip(f["y"], f["s"], f["vane"], f["q"], f["tas"],
                                                   al, strict=True)]


@pytest.mark.parametrize("case", ["plain", "gaps", "alarm", "stop", "short", "entry"])
def test_per_sample_and_batch_agree(case):
    cal = calibration(stop_weight_std=0.008) if case == "stop" else calibration()
    f = synthetic(n=800 if case == "short" else 1800, eps=0.09 if case == "entry" else 0.01,
                  b=0.1, seed=8, noise=0.03)
    alarm = None
    if case == "gaps":
        f["y"][:15] = np.nan  # the model's warm-up
        f["vane"][400:410] = np.nan
        f["tas"][700] = 0.0
    if case == "alarm":
        alarm = np.arange(len(f["y"])) >= 1000
    tr = run(cal, f, alarm)
    states = _per_sample(cal, f, alarm)
    for name in ("kappa", "correction_scale", "correction_deg", "p_entry", "p_vane",
                 "residual_rms_deg", "calibrated_deg"):
        a = getattr(tr, name)
        b = np.array([getattr(s, name) for s in states])
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=1e-12)
    last = dataclasses.asdict(states[-1])
    final = dataclasses.asdict(tr.final)
    for key, value in final.items():
        if key in ("time_s", "calibrated_deg"):
            continue
        if isinstance(value, float):
            assert value == pytest.approx(last[key], abs=1e-12, nan_ok=True), key
        else:
            assert value == last[key], key
    expected = {"plain": "window", "gaps": "window", "alarm": "monitor alarm",
                "stop": "stop rule", "short": "", "entry": "window"}[case]
    assert tr.final.frozen_by == expected
    if case == "entry":
        assert tr.final.weight_flag


@pytest.mark.parametrize("case", ["plain", "gaps", "short", "entry"])
def test_window_end_state_is_the_batch_final_state(case):
    """The learning's one-row posterior gives what calibrate_flight freezes at the window."""
    cal = calibration()
    f = synthetic(n=800 if case == "short" else 1800, eps=0.09 if case == "entry" else 0.01,
                  b=0.1, seed=9, noise=0.03)
    if case == "gaps":
        f["y"][:15] = np.nan
        f["vane"][400:410] = np.nan
    final = run(cal, f).final
    st = window_end_state(cal, f["y"], f["s"], f["vane"], f["q"] / f["tas"])
    for key in ("samples", "kappa", "slope", "offset_deg", "vane_offset_deg", "p_entry",
                "p_vane", "residual_rms_deg", "vane_std_deg", "weight_error"):
        assert getattr(st, key) == getattr(final, key), key
    with pytest.raises(ValueError, match="stop rule"):
        window_end_state(calibration(stop_weight_std=0.008), f["y"], f["s"], f["vane"], f["q"])


@pytest.mark.parametrize(("table", "key"), [
    ({"window_s": 0}, "calibration.window_s"),
    ({"min_window_s": 40}, "calibration.min_window_s"),
    ({"folds": 1}, "calibration.folds"),
    ({"folds": 2.0}, "calibration.folds"),
    ({"weight_column": 3}, "calibration.weight_column"),
    ({"windw_s": 30}, "calibration.windw_s"),
])
def test_bad_design_names_the_key(table, key):
    with pytest.raises(ConfigError, match=rf"^fit\.toml: .*'{key}'"):
        parse_design(table, "fit.toml")
    with pytest.raises(ConfigError, match=rf"^fit\.toml: .*'{key}'"):
        FitConfig.from_dict({"calibration": table}, "fit.toml")


# ----------------------------------------------------------------------------- learning


def training_frame(i: int, n: int, eps: float, beta: float, weight: float) -> pd.DataFrame:
    """A flight whose AoA obeys the lift equation exactly, with an FMS weight error ``eps``
    and a vane offset ``beta``."""
    m = manoeuvre(n, 100 + i)
    qbar = LIFT_B * weight * m["az"] / (m["alpha"] - LIFT_A_DEG)
    vane = lagged(m["alpha"] + VANE.q_coef * m["q"] / m["tas"], VANE.lag_s, RATE) + beta
    return pd.DataFrame({
        "time_s": m["t"], "alpha_true_deg": m["alpha"], "alpha_vane_deg": vane,
        "az_g": m["az"], "ax_g": np.zeros(n), "qbar_psf": qbar, "tas_kt": m["tas"],
        "elevator_deg": np.zeros(n), "stabilizer_deg": np.zeros(n),
        "theta_deg": m["alpha"], "q_dps": m["q"], "gross_weight_lbs": np.full(n, weight),
        "gross_weight_fms_lbs": np.full(n, weight * (1 + eps))})


LIFT_CONFIG = {"target": "alpha_true_deg", "inputs": ["cls_norm"], "nu": 0, "degree": 1,
               "selection": "all", "scheduling": {},
               "derived": {"cls_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"}}
EPS = [0.01, -0.012, 0.004, -0.006, 0.015, -0.002, 0.008, -0.009]
BETA = [0.05, -0.08, 0.02, 0.1, -0.03, 0.0, -0.06, 0.04]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("cal")
    for i, (eps, beta) in enumerate(zip(EPS, BETA, strict=True)):
        split = "structure" if i < 2 else "estimation"
        fid = f"lift-{split}-{i:04d}"
        meta = FlightMeta(flight_id=fid, regime="landing", split=split, sample_rate_hz=RATE,
                          aircraft="test")
        write_flight(flight_path(root, "landing", split, fid),
                     training_frame(i, 2000, eps, beta, 60000.0 + 2500.0 * i), meta)
    return root


def test_fit_learns_the_calibration_and_the_model_file_keeps_it(dataset, tmp_path):
    cfg = FitConfig.from_dict({**LIFT_CONFIG, "calibration": {"window_s": 30.0}}, "fit.toml")
    model = fit_dataset(dataset, "landing", cfg)
    cal = calibration_of(model)
    # vane model: lag on the grid, gain and pitch-rate term of the synthetic vane
    assert cal.vane.lag_s == pytest.approx(0.05)
    assert cal.vane.gain == pytest.approx(1.0, abs=1e-6)
    assert cal.vane.q_coef == pytest.approx(VANE.q_coef, rel=1e-5)
    # the ordinary prior: the flights' weight errors and vane offsets, no sensor offset
    kap = np.array(EPS) / (1 + np.array(EPS))
    assert cal.mean[0] == pytest.approx(kap.mean(), abs=1e-12)
    assert np.sqrt(cal.cov[0][0]) == pytest.approx(kap.std(ddof=1), rel=1e-9)
    assert cal.mean[3] == pytest.approx(np.mean(BETA), abs=1e-6)
    assert np.sqrt(cal.cov[3][3]) == pytest.approx(np.std(BETA, ddof=1), rel=1e-4)
    # the fit absorbed the mean weight error into its coefficients: what is left per flight
    # is small beside the 1 % weight error's 0.14 deg
    assert abs(cal.mean[2]) < 0.05 and np.sqrt(cal.cov[2][2]) < 0.05
    assert cal.training["flights"] == 8 and cal.training["p_entry_max"] < 0.5
    assert cal.residual_limit_deg > 0
    # round trip: the same bytes, the same calibration
    p = model.save(tmp_path / "m.json")
    again = load_model(p)
    assert calibration_of(again) == cal
    again.save(tmp_path / "m2.json")
    assert (tmp_path / "m2.json").read_bytes() == p.read_bytes()
    assert json.loads(p.read_text())["config"]["calibration"]["window_s"] == 30.0
    # a model fitted without the table has no entry, and its config keeps the old form
    plain = FPNARX(FitConfig.from_dict(LIFT_CONFIG)).fit([], [dataset / "regime=landing"
                                                            / "split=structure"
                                                            / "lift-structure-0000.parquet"])
    assert "calibration" not in plain.to_dict() and "calibration" not in plain.config.to_dict()
    with pytest.raises(ModelError, match="no calibration entry"):
        calibration_of(plain)


def test_the_learned_calibration_does_not_depend_on_the_flight_threads(dataset):
    cfg = FitConfig.from_dict({**LIFT_CONFIG, "calibration": {"window_s": 30.0, "folds": 2}},
                              "fit.toml")
    one = fit_dataset(dataset, "landing", cfg, workers=1).to_dict()
    assert fit_dataset(dataset, "landing", cfg, workers=2).to_dict() == one


def test_learned_calibration_finds_an_entry_error_on_a_new_flight(dataset):
    from aoa_vs.calibration import estimate_and_sensitivity
    from aoa_vs.dataset import Flight

    model = fit_dataset(dataset, "landing", FitConfig.from_dict(
        {**LIFT_CONFIG, "calibration": {}}))
    cal = calibration_of(model)
    frame = training_frame(50, 2500, 0.08, 0.03, 70000.0)
    meta = FlightMeta(flight_id="new", regime="landing", split="validation",
                      sample_rate_hz=RATE, aircraft="test")
    y, s = estimate_and_sensitivity(model, Flight(frame, meta), "gross_weight_fms_lbs")
    tr = calibrate_flight(cal, y, s, frame["alpha_vane_deg"], frame["q_dps"], frame["tas_kt"])
    st = tr.final
    assert st.status == CALIBRATED and st.weight_flag and st.weight_flag_time_s <= 30.0
    assert st.weight_error == pytest.approx(0.08, abs=0.003)
    after = np.isfinite(tr.calibrated_deg)
    err = tr.calibrated_deg[after] - frame["alpha_true_deg"].to_numpy()[after]
    assert np.abs(err).max() < 0.05  # the vane's own 0.03 deg is all that may leak in
    unc = y[after] - frame["alpha_true_deg"].to_numpy()[after]
    assert np.abs(unc).mean() > 0.5  # what the 8 % error did to the uncalibrated sensor


def test_learning_needs_columns_and_flights(dataset):
    from aoa_vs.dataset import load_flights

    flights = load_flights(dataset, "landing")
    with pytest.raises(ModelError, match="at least 3"):
        learn_calibration(CalibrationDesign(), flights[:1], flights[1:2],
                          lambda f: (f.data["alpha_true_deg"].to_numpy(),
                                     np.ones(len(f.data))), "alpha_true_deg", RATE)
    bad = dataclasses.replace(CalibrationDesign(), true_weight_column="mass_lbs")
    with pytest.raises(ModelError, match="mass_lbs"):
        learn_calibration(bad, flights[:2], flights[2:4],
                          lambda f: (f.data["alpha_true_deg"].to_numpy(),
                                     np.ones(len(f.data))), "alpha_true_deg", RATE)


def test_calibration_entry_round_trip_and_refusals():
    cal = calibration()
    assert CalibrationSpec.from_dict(json.loads(json.dumps(cal.to_dict()))) == cal
    d = cal.to_dict()
    with pytest.raises(ModelError, match="schema version"):
        CalibrationSpec.from_dict({**d, "schema_version": 99})
    with pytest.raises(ModelError, match="malformed"):
        CalibrationSpec.from_dict({**d, "design": {"window_s": -1.0}})
    with pytest.raises(ModelError, match="4-dimensional"):
        CalibrationSpec.from_dict({**d, "mean": [0.0, 0.0]})


def test_chain_stage_methods_follow_update():
    """correct/observe/reset (the on-board chain's calibration stage) give what update gives:
    the raw estimate while calibrating, the calibrated one after the freeze."""
    cal = calibration()
    f = synthetic(n=1700, eps=0.02, b=0.1, seed=10, noise=0.02)
    a, b = Calibrator(cal), Calibrator(cal)
    outs = []
    for y, s, v, q, tas in zip(f["y"], f["s"], f["vane"], f["q"], f["tas"], strict=True):
        outs.append(b.correct(y, s))
        b.observe(y, s, v, False, q, tas)
        st = a.update(y, s, v, q, tas)
    assert b.frozen == a.frozen and a.frozen.status == CALIBRATED
    n = round(30 * RATE)
    np.testing.assert_array_equal(outs[:n], f["y"][:n])
    assert outs[-1] == pytest.approx(st.calibrated_deg, abs=1e-12)
    b.reset()
    assert b.frozen is None and b.correct(1.0, 2.0) == 1.0
    # without pitch rate and airspeed a vane model with a pitch-rate term learns nothing
    c = Calibrator(cal)
    for y, s, v in zip(f["y"][:n], f["s"][:n], f["vane"][:n], strict=True):
        c.observe(y, s, v, False)
    assert c.frozen.status == REFUSED and "0.00 s of data" in c.frozen.reason


def test_read_design_file(tmp_path):
    from pathlib import Path

    from aoa_vs.calibration import read_design

    shipped = Path(__file__).parents[1] / "examples" / "calibration.toml"
    d = read_design(shipped)
    assert d["window_s"] == 30.0 and d["flag_error"] == 0.03 and d["min_window_s"] == 10.0
    assert d["flag_z"] == 4.25 and d["airframe_offset_std_deg"] == 0.1
    cfg = FitConfig.from_dict(LIFT_CONFIG).replace(calibration=d)
    assert cfg.calibration == d
    bad = tmp_path / "c.toml"
    bad.write_text("[calibration]\nwindow_s = -3.0\n")
    with pytest.raises(ConfigError, match=r"c\.toml: key 'calibration.window_s'"):
        read_design(bad)
    bad.write_text("window_s = 3.0\n")
    with pytest.raises(ConfigError, match=r"c\.toml: missing table \[calibration\]"):
        read_design(bad)


# ----------------------------------------------------------------------------- airframe


AIRFRAME = {"airframe_offset_std_deg": 0.3, "airframe_slope_std": 0.01}


def test_airframe_evidence_is_the_derivative_of_the_ordinary_evidence():
    """The evidence a flight gives on its airframe's shift is the gradient and curvature, at
    delta = 0, of the ordinary hypothesis's log evidence as its prior mean moves along the
    slope and vane-offset axes (exactly quadratic: Gaussian flights)."""
    cal = calibration(**AIRFRAME)
    tr = run(cal, synthetic(eps=0.01, b=0.05, beta=0.15, seed=11, noise=0.05))
    prec, vec = airframe_evidence(cal, tr.window_sums)
    stats = np.asarray(tr.window_sums)[None]

    def log_z(delta):
        mu = np.array(cal.mean)
        mu[[1, 3]] += delta
        shifted = dataclasses.replace(cal, mean=tuple(mu), design=CalibrationDesign())
        pr = prior_of(shifted)
        post = _posterior(stats, pr)
        # the ordinary hypothesis's log evidence (the terms common to all dropped)
        F, g, _ = _information(stats, pr.gain)
        lam = pr.prec[0] + F[0] * pr.inv_var
        eta = pr.prec_mu[0] + g[0] * pr.inv_var
        assert post.n[0] > 0
        return -0.5 * (pr.logdet[0] + np.linalg.slogdet(lam)[1] + pr.quad[0]
                       - eta @ np.linalg.solve(lam, eta))

    h = np.array([1e-3, 1e-2])
    e = np.eye(2)
    grad = [(log_z(h[i] * e[i]) - log_z(-h[i] * e[i])) / (2 * h[i]) for i in range(2)]
    np.testing.assert_allclose(vec, grad, rtol=1e-5, atol=1e-6)
    hess = [[(log_z(h[i] * e[i] + h[j] * e[j]) - log_z(h[i] * e[i] - h[j] * e[j])
              - log_z(-h[i] * e[i] + h[j] * e[j]) + log_z(-h[i] * e[i] - h[j] * e[j]))
             / (4 * h[i] * h[j]) for j in range(2)] for i in range(2)]
    np.testing.assert_allclose(prec, -np.array(hess), rtol=1e-4)


def test_airframe_record_learns_a_vane_offset_and_removes_its_weight_bias():
    """Twenty ordinary flights of an airframe whose vane reads 0.25 deg high: alone, each
    flight hands part of the offset to the weight; with the record the prior's vane offset
    converges on 0.25 deg and the weight errors come out unbiased."""
    cal = calibration(sd=(0.01, 0.005, 0.05, 0.05), **AIRFRAME)
    plain = calibration(sd=(0.01, 0.005, 0.05, 0.05))  # no airframe: the training's prior
    rng = np.random.default_rng(5)
    rec, alone, learned = None, [], []
    for i in range(40):
        eps = 0.01 * rng.standard_normal()
        f = synthetic(eps=eps, beta=0.25 + 0.05 * rng.standard_normal(), seed=100 + i,
                      noise=0.05)
        alone.append(run(plain, f).final.weight_error - eps)
        tr = run(cal, f, airframe=rec)
        learned.append(tr.final.weight_error - eps)
        rec = airframe_update(cal, rec, tr.final, tr.window_sums)
    assert rec.flights == 40
    mu, cov = airframe_shift(cal, rec)
    assert mu[3] == pytest.approx(0.25, abs=0.03) and np.sqrt(cov[3, 3]) < 0.06
    assert np.mean(alone) < -0.005  # the vane's offset read as a lighter aircraft
    assert abs(np.mean(learned[20:])) < 0.002
    assert np.sqrt(np.mean(np.square(learned[20:]))) < 0.6 * np.sqrt(np.mean(np.square(alone)))
    # a flight that is a gross weight error (P(E) ~ 1) moves the record little; a refused one
    # not at all
    gross = run(cal, synthetic(eps=0.12, beta=0.25, seed=7, noise=0.05), airframe=rec)
    assert gross.final.weight_flag and gross.final.p_entry > 0.99
    after = airframe_update(cal, rec, gross.final, gross.window_sums)
    assert abs(after.mean[1] - rec.mean[1]) < 0.01 and after.flights == 41
    stuck = synthetic(seed=9, noise=0.05)
    stuck["vane"][:] = stuck["vane"][0]
    refused = run(cal, stuck, airframe=rec)
    assert refused.final.status == REFUSED
    assert airframe_update(cal, rec, refused.final, refused.window_sums) == rec
    # without airframe spreads the record is inert
    assert airframe_update(plain, None, tr.final, tr.window_sums).flights == 0


def test_z_rule_flags_by_the_estimates_own_uncertainty():
    """flag_z: E's estimate against the ordinary spread (1 %) and its own posterior sd."""
    cal = calibration(flag_z=4.0, flag_error=0.03)
    gross = run(cal, synthetic(eps=0.08, seed=3, noise=0.05)).final
    assert gross.weight_flag and 10.0 - 1 / RATE <= gross.weight_flag_time_s < 30.0
    assert gross.weight_flag_error == pytest.approx(0.08, abs=0.01)
    # 3.5 %: 3.5 ordinary sds, under the threshold whatever the estimate's precision
    assert not run(cal, synthetic(eps=0.035, seed=4, noise=0.05)).final.weight_flag
    # a less certain estimate needs more data or a larger error: later, or not at all
    assert run(calibration(flag_z=4.0, flag_error=0.03, noise_deg=6.0),
               synthetic(eps=0.08, seed=3, noise=0.05)).final.weight_flag_time_s > 15.0
    noisy = calibration(flag_z=4.0, flag_error=0.03, noise_deg=12.0)
    assert not run(noisy, synthetic(eps=0.08, seed=3, noise=0.05)).final.weight_flag
    assert run(noisy, synthetic(eps=0.2, seed=3, noise=0.05)).final.weight_flag


def test_vane_fit_screening_keeps_the_full_scans_choice():
    from types import SimpleNamespace

    from aoa_vs.calibration import _fit_vane, _VaneData

    rng = np.random.default_rng(3)
    flights = []
    for i, n in enumerate((1800, 700, 2300, 40)):  # unequal lengths: padded, masked
        m = manoeuvre(n, 200 + i)
        qv = m["q"] / m["tas"]
        vane = lagged(1.01 * m["alpha"] - 25.0 * qv, 0.07, RATE) + 0.02 * rng.standard_normal(n)
        flights.append(SimpleNamespace(alpha=m["alpha"], vane=vane, qv=qv, y=m["alpha"]))
    d = CalibrationDesign()
    vd = _VaneData.of(flights)
    scan = [vd.trial(float(tau), RATE) for tau in np.arange(0.0, d.vane_lag_max_s + 1e-9, 0.01)]
    sse, best = min(scan, key=lambda t: t[0])
    assert _fit_vane(flights, d, RATE) == (best, np.sqrt(sse / vd.n))
    assert best.lag_s == pytest.approx(0.07)
    # the screen's sums of squares are the trials' to rounding
    screened = [vd.screen(vd.lagged_rows(float(t), RATE)) for t in np.arange(0.0, 0.205, 0.01)]
    assert np.allclose(screened, [t[0] for t in scan], rtol=1e-9, atol=1e-12 * vd.zz)
