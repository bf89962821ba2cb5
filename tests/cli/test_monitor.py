"""`aoa-vs monitor` end to end on short JSBSim flights with injected faults."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from aoa_vs.cli import main
from aoa_vs.dataset import list_flight_files, read_flight, read_manifest
from aoa_vs.errors import ConfigError, DataError, ModelError
from aoa_vs.monitor.detector import VaneMonitor
from aoa_vs.monitor.report import load_monitor
from aoa_vs.monitor.theory import chi2_llr_threshold, siegmund_threshold

SCENARIO = """
name = "mon-test"
aircraft = "rj90"
regime = "landing"
seed = 4242

[simulation]
max_attempts = 40

[splits.estimation]
flights = 8
duration_s = 40.0

[splits.validation]
flights = 6
duration_s = 30.0

[turbulence]
level = "light"

# The ideal measurement chain (docs/simulation.md): this campaign checks the tool, not the
# realism of the chain; with the realistic chain's vane (gust lead, dynamics, 16 Hz / 60 ms bus)
# a monitor calibrated on these few flights also alarms on fault-free ones.
[chain]
preset = "ideal"

[faults]
probability = 1.0
splits = ["validation"]
onset_s = [12.0, 16.0]
[faults.stuck]
offset_deg = [3.0, 5.0]
[faults.bias]
size_deg = [3.0, 4.0]
[faults.drift]
rate_dps = [1.5, 2.0]
"""


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    root = tmp_path_factory.mktemp("monitor")
    scen = root / "mon-test.toml"
    scen.write_text(SCENARIO)
    data, model = root / "data", root / "landing.json"
    main(["generate", str(scen), "--out", str(data), "--jobs", "1"])
    main(["fit", str(data), "--regime", "landing", "--out", str(model), "--config",
          str(Path(__file__).parents[2] / "scenarios" / "fit-monitor.toml")])
    return root, data, model


def _run(pipeline, out_name, *extra):
    root, data, model = pipeline
    out = root / out_name
    main(["monitor", str(model), str(data), "--out", str(out), "--calibration-split",
          "estimation", *extra])
    return out


def test_monitor_detects_injected_faults(pipeline, capsys):
    root, data, model = pipeline
    out = _run(pipeline, "report")
    printed = capsys.readouterr().out
    assert "landing: 6 flights (6 faulty)" in printed
    for name in ("summary.json", "monitor.json", "flights.parquet", "alarms.parquet"):
        assert (out / name).is_file(), name
    # one example flight per fault kind (all detected, no fault-free flight to show), each
    # with its trace; the campaign figures have one panel per kind (3 x 3.2 in wide)
    shapes = {p.name: imread(p).shape[:2] for p in (out / "figures").iterdir()}
    assert shapes == {"flight_stuck_detected.png": (880, 1100),
                      "flight_bias_detected.png": (880, 1100),
                      "flight_drift_detected.png": (880, 1100),
                      "delays.png": (374, 1056), "detection_vs_size.png": (374, 1056)}
    for p in (out / "figures").iterdir():
        assert imread(p)[..., :3].std() > 0.05, p.name  # drawn, not one colour
    assert len(list((out / "traces").glob("*.parquet"))) == 3
    flights = pd.read_parquet(out / "flights.parquet")
    alarms = pd.read_parquet(out / "alarms.parquet")
    assert len(flights) == 6 and flights["faulty"].all()
    # the faults are large: every one is seen, a step or a frozen vane within 1 s, a drift of
    # 1.5-2 deg/s within 4 s (the mean test is tuned for 3 deg)
    assert flights["detected"].all() and (flights["delay_s"] >= 0).all()
    limit = flights["fault_kind"].map({"stuck": 1.0, "bias": 1.0, "drift": 4.0})
    assert (flights["delay_s"] <= limit).all(), flights[["fault_kind", "delay_s"]]
    # the recorded fault is the one in the flight file
    for _, row in flights.iterrows():
        f = read_flight(next(p for p in list_flight_files(data, "landing", "validation")
                             if p.stem == row["flight_id"]))
        rec = f.meta.extra["faults"]
        assert rec["kind"] == row["fault_kind"] and rec["onset_s"] == row["fault_onset_s"]
        nofault = f.data["alpha_vane_nofault_deg"].to_numpy()
        vane = f.data["alpha_vane_deg"].to_numpy()
        before = f.data["time_s"].to_numpy() < rec["onset_s"]
        assert np.array_equal(vane[before], nofault[before])
        assert not np.array_equal(vane[~before], nofault[~before])
        # flights.parquet agrees with alarms.parquet
        ev = alarms[(alarms["flight_id"] == row["flight_id"]) & (alarms["detector"] == "cusum")
                    & ~alarms["false_alarm"]]
        assert ev["alarm_time_s"].min() - row["fault_onset_s"] == pytest.approx(row["delay_s"])
    # the manifest records the injected faults
    man = read_manifest(data)
    man = man[(man["status"] == "ok") & (man["split"] == "validation")].set_index("flight_id")
    for _, row in flights.iterrows():
        assert man.loc[row["flight_id"], "fault_kind"] == row["fault_kind"]
        assert man.loc[row["flight_id"], "fault_onset_s"] == row["fault_onset_s"]
    stuck = flights[flights["fault_kind"] == "stuck"]
    assert (stuck["fault_class"] == "stuck").all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flights"]["faulty"] == 6
    det = summary["monitor"]["detection"]
    assert sum(d["n"] for d in det.values()) == 6
    assert all(d["rate"] == 1.0 for d in det.values())
    assert summary["thresholds"]["h_mean"] > 0 and summary["noise_model"]["n_flights"] == 8
    # the default calibration is on out-of-fold residuals, and says so
    assert summary["calibration"]["residuals"] == "cv" and summary["calibration"]["folds"] == 5
    # the on-board monitor is rebuilt from monitor.json with the same thresholds
    noise, _ = load_monitor(out / "monitor.json")
    assert (noise.residuals, noise.folds) == ("cv", 5)
    # the default inflation is the extreme-value quantile, with its fit recorded
    fit = summary["noise_model"]["inflation_fit"]
    assert summary["noise_model"]["inflation_rule"] == noise.inflation_rule == "extreme-value"
    assert len(fit["factors"]) == 8 and fit["n"] == 8 and fit["scale"] > 0
    assert noise.inflation == pytest.approx(max(1.0, fit["quantile"]))
    mon = VaneMonitor(*load_monitor(out / "monitor.json"))
    assert mon.thresholds_.h_mean == pytest.approx(summary["thresholds"]["h_mean"])


def test_in_sample_calibration_is_the_models_own_error_and_cv_is_larger(pipeline):
    root, data, model = pipeline
    ins = json.loads((_run(pipeline, "ins", "--no-figures", "--calibration-residuals",
                           "in-sample") / "summary.json").read_text())
    cv = json.loads((_run(pipeline, "cv3", "--no-figures", "--folds", "3")
                     / "summary.json").read_text())
    assert (ins["calibration"]["residuals"], ins["calibration"]["folds"]) == ("in-sample", 0)
    assert (cv["calibration"]["residuals"], cv["calibration"]["folds"]) == ("cv", 3)
    # in sample the residuals are the pooled model's (eq. 14): with n_y = 0 free-run is the
    # one-step prediction, so its per-flight RMS equals sqrt(sigma_ek^2) on the same flights
    assert json.loads(model.read_text())["config"]["ny"] == 0  # the premise, not a skip
    ratio = ins["model_sigma_deg"]["calibration_over_model"]
    assert ratio["flights"] == 8
    assert ratio["min"] == pytest.approx(1.0, rel=1e-6)
    assert ratio["max"] == pytest.approx(1.0, rel=1e-6)
    # out of fold the model has not seen the flight: a larger error overall
    pi, pc = (json.loads((root / d / "monitor.json").read_text())["noise_model"]["per_flight"]
              for d in ("ins", "cv3"))
    ms = [sum(p[f]["mean_deg"] ** 2 + p[f]["sigma_r_deg"] ** 2 for f in p) for p in (pi, pc)]
    assert ms[1] > ms[0]


def test_monitor_is_reproducible(pipeline):
    a = _run(pipeline, "rep-a", "--no-figures")
    b = _run(pipeline, "rep-b", "--no-figures")
    for name in ("summary.json", "monitor.json", "flights.parquet", "alarms.parquet"):
        if name == "summary.json":
            da, db = (json.loads((d / name).read_text()) for d in (a, b))
            assert da == db
        else:
            assert (a / name).read_bytes() == (b / name).read_bytes(), name


def _fails(pipeline, capsys, args, words, out_name="bad"):
    root = pipeline[0]
    out = root / out_name
    with pytest.raises(SystemExit) as exc:
        main(["monitor", *args, "--out", str(out)])
    assert exc.value.code != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("aoa-vs: error:") and words in err[-1], err
    assert not out.exists()


def test_bad_inputs_are_one_line_errors(pipeline, capsys, tmp_path):
    root, data, model = pipeline
    _fails(pipeline, capsys, [str(root / "nope.json"), str(data)], "nope.json")
    _fails(pipeline, capsys, [str(model), str(tmp_path / "nodata")], "nodata")
    # no calibration flights in the requested split
    _fails(pipeline, capsys, [str(model), str(data), "--calibration-split", "structure"],
           "calibrate")
    _fails(pipeline, capsys, [str(model), str(data), "--far-per-hour", "0"], "far_per_hour")
    _fails(pipeline, capsys, [str(model), str(data), "--inflation", "loud"], "--inflation")
    # cross-validated calibration needs the model's training flights
    _fails(pipeline, capsys, [str(model), str(data), "--calibration-split", "validation"],
           "training flight")
    _fails(pipeline, capsys, [str(model), str(data), "--calibration-split", "estimation",
                              "--folds", "9"], "folds")
    # a corrupt flight file
    bad = tmp_path / "data"
    import shutil

    shutil.copytree(data, bad)
    victim = list_flight_files(bad, "landing", "validation")[0]
    victim.write_bytes(b"not parquet")
    _fails(pipeline, capsys, [str(model), str(bad), "--calibration", str(data),
                              "--calibration-split", "estimation"], victim.name)


def test_existing_report_survives_a_failed_run(pipeline, capsys):
    root, data, model = pipeline
    out = _run(pipeline, "keep", "--no-figures")
    before = (out / "summary.json").read_bytes()
    with pytest.raises(SystemExit):
        main(["monitor", str(model), str(data), "--out", str(out), "--split", "structure",
              "--calibration-split", "estimation"])
    capsys.readouterr()
    assert (out / "summary.json").read_bytes() == before


# ------------------------------------------------------------- design options and monitor.json

#: (options, expected inflation): two designs on the same in-sample calibration residuals.
DESIGNS = {
    "loose": (["--far-per-hour", "1e-2", "--inflation", "1", "--bias-deg", "2.5",
               "--variance-ratio", "2.5"], 1.0),
    "strict": (["--far-per-hour", "1e-4", "--inflation", "1.5", "--bias-deg", "2.5",
                "--variance-ratio", "2.5", "--no-centre-window"], 1.5),
}


@pytest.fixture(scope="module")
def designs(pipeline):
    out = {}
    for name, (opts, _) in DESIGNS.items():
        d = _run(pipeline, f"design-{name}", "--no-figures", "--calibration-residuals",
                 "in-sample", *opts)
        out[name] = d, *(json.loads((d / f).read_text()) for f in ("summary.json",
                                                                  "monitor.json"))
    return out


def test_design_options_reach_the_files_and_set_the_thresholds(designs):
    far = {"loose": 1e-2, "strict": 1e-4}
    for name, (_, summary, doc) in designs.items():
        for cfg in (summary["config"], doc["config"]):
            assert (cfg["far_per_hour"], cfg["bias_deg"], cfg["variance_ratio"]) == (
                far[name], 2.5, 2.5)
            assert cfg["centre_window"] is (name == "loose")
        nm, th = doc["noise_model"], doc["thresholds"]
        assert th == summary["thresholds"]
        # --inflation N: a fixed factor on the largest per-flight innovation deviation
        infl = DESIGNS[name][1]
        assert (nm["inflation"], nm["inflation_rule"]) == (infl, "fixed")
        assert nm["sigma_e_deg"] == pytest.approx(
            infl * max(p["sigma_e_deg"] for p in nm["per_flight"].values()), rel=1e-12)
        # the thresholds from the theory: ARL0 per test = 3 tests x samples per hour / FAR;
        # mean test k = (1 - phi) b / (2 sigma_e) (Siegmund, two-sided); variance and stuck
        # tests: the LLR c0 + c1 x^2 of a deviation ratio r, c0 = -ln r, c1 = (1 - 1/r^2) / 2
        arl0 = 3 * 3600.0 * nm["rate_hz"] / far[name]
        k = (1 - nm["phi"]) * 2.5 / (2 * nm["sigma_e_deg"])
        assert th["arl0_samples"] == pytest.approx(arl0, rel=1e-12)
        assert th["k_mean"] == pytest.approx(k, rel=1e-12)
        assert th["h_mean"] == pytest.approx(siegmund_threshold(arl0, k), rel=1e-9)
        r = 2.5
        assert th["h_variance"] == pytest.approx(chi2_llr_threshold(
            arl0, -np.log(r), 0.5 * (1 - 1 / r**2), doc["config"]["variance_clip"]), rel=1e-9)
        s = doc["config"]["stuck_ratio"]
        # the stuck test sees one vane change in dvane_step samples (1 for this chain's vane)
        assert nm["dvane_step"] == 1
        assert th["h_stuck"] == pytest.approx(
            chi2_llr_threshold(arl0, -np.log(s), 0.5 * (1 - 1 / s**2)), rel=1e-9)
    lo, hi = (designs[n][2] for n in ("loose", "strict"))
    # same residuals, same AR(1) fit; the strict design's deviation is 1.5 times larger
    assert hi["noise_model"]["phi"] == lo["noise_model"]["phi"]
    assert hi["noise_model"]["sigma_e_deg"] == pytest.approx(
        1.5 * lo["noise_model"]["sigma_e_deg"], rel=1e-12)
    assert hi["thresholds"]["k_mean"] == pytest.approx(lo["thresholds"]["k_mean"] / 1.5)
    # a lower false-alarm rate raises every threshold
    for key in ("h_mean", "h_variance", "h_stuck"):
        assert hi["thresholds"][key] > lo["thresholds"][key], key


def test_load_monitor_rebuilds_the_designed_monitor(designs):
    for d, summary, _ in designs.values():
        noise, cfg = load_monitor(d / "monitor.json")
        assert cfg.far_per_hour == summary["config"]["far_per_hour"]
        th = VaneMonitor(noise, cfg).thresholds_
        for key, value in summary["thresholds"].items():
            assert getattr(th, key) == pytest.approx(value, rel=1e-12), key


def _drop(*keys):
    def f(doc):
        d = doc
        for k in keys[:-1]:
            d = d[k]
        del d[keys[-1]]
    return f


def _set(value, *keys):
    def f(doc):
        d = doc
        for k in keys[:-1]:
            d = d[k]
        d[keys[-1]] = value
    return f


@pytest.mark.parametrize(("mutate", "error", "words"), [
    (_drop("config"), ModelError, "monitor file lacks key 'config'"),
    (_drop("noise_model"), ModelError, "monitor file lacks key 'noise_model'"),
    (_drop("config", "tests"), ModelError, "monitor file lacks key 'tests'"),
    (_drop("noise_model", "phi"), ModelError, "malformed monitor file .*'phi'"),
    (_set(1, "config", "colour"), ModelError, "malformed monitor file .*'colour'"),
    (_set([], "noise_model"), ModelError, "malformed monitor file"),
    (_set(-1.0, "config", "far_per_hour"), ConfigError, "monitor config: far_per_hour = -1.0"),
    (_set(2, "schema_version"), DataError, "monitor schema 2, expected 1"),
], ids=["no-config", "no-noise-model", "no-tests", "no-phi", "unknown-key", "noise-not-table",
        "bad-far", "schema"])
def test_malformed_monitor_file_is_one_line_naming_file_and_key(designs, tmp_path, mutate,
                                                                 error, words):
    doc = json.loads(json.dumps(designs["loose"][2]))
    mutate(doc)
    bad = tmp_path / "bad-monitor.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(error, match=words) as exc:
        load_monitor(bad)
    msg = str(exc.value)
    assert msg.startswith(f"{bad}: ") and "\n" not in msg


def test_jobs_and_dask_give_the_same_report(pipeline, dask_cluster):
    names = ("summary.json", "monitor.json", "flights.parquet", "alarms.parquet")
    one = _run(pipeline, "par-1", "--no-figures")
    two = _run(pipeline, "par-2", "--no-figures", "--jobs", "2")
    for name in names:
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    with dask_cluster(2) as cluster:
        on_dask = _run(pipeline, "par-dask", "--no-figures", "--dask", cluster.scheduler_address)
    for name in names:
        assert (one / name).read_bytes() == (on_dask / name).read_bytes(), name
