"""``validate`` with a calibrated model, on a tiny real JSBSim weight-check campaign.

The campaign: landing.toml's conditions, 3 structure + 6 estimation flights and 6 validation
flights of 40 s, half of the validation flights with a 5-15 % weight-entry error
(``[weight_entry]``); the sensor is fit-paper.toml's design with the ``[calibration]`` table of
examples/calibration.toml, built explicitly here. One validation flight is copied with its vane
stuck from t = 0 (through the generator's own fault injection): its calibration must be
refused, and shown so.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from aoa_vs.assess.assessment import VS, assess
from aoa_vs.assess.calibrated import (
    CAL_COLUMN,
    ENTRY_ERROR_COLUMN,
    FMS_ERROR_COLUMN,
    VS_AFTER,
    VS_CAL,
    weight_check_stats,
)
from aoa_vs.assess.metrics import flight_metrics
from aoa_vs.assess.validate import write_report
from aoa_vs.calibration import read_design
from aoa_vs.dataset import flight_path, list_flight_files, read_flight, write_flight
from aoa_vs.flightgen.campaign import run_campaign
from aoa_vs.flightgen.faults import FaultSpec, apply_vane_fault
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.ident import FitConfig, fit_dataset

ROOT = Path(__file__).parents[2]
SCENARIO = ROOT / "scenarios" / "weight-check-landing.toml"
STUCK_ID = "stuck-from-start"


def fit_config() -> FitConfig:
    """fit-paper.toml's design with examples/calibration.toml's calibration, spelled out."""
    return FitConfig.from_dict({
        "target": "alpha_true_deg",
        "inputs": ["cls_norm", "elevator_deg", "stabilizer_deg", "q_dps", "ax_g"],
        "ny": 0, "nu": {"cls_norm": 15, "ax_g": 5}, "degree": 1, "selection": "all",
        "derived": {"cls_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"},
        "scheduling": {"tas_kt": 1},
        "calibration": read_design(ROOT / "examples" / "calibration.toml"),
    }, "test fit configuration")


def tiny_weight_check(root: Path) -> Path:
    """The campaign of the module docstring, plus the stuck-vane copy; returns the data."""
    from dataclasses import replace

    from aoa_vs.flightgen.scenario import SplitSpec
    from aoa_vs.flightgen.weight_entry import WeightEntry

    sc = load_scenario(SCENARIO)
    sc = replace(sc, name="wc-tiny", seed=sc.seed + 1000,  # a development seed
                 splits={"structure": SplitSpec(3, 40.0), "estimation": SplitSpec(6, 40.0),
                         "validation": SplitSpec(6, 40.0)},
                 sections={**sc.sections, "weight_entry": WeightEntry(
                     share=0.5, error_pct=(5.0, 15.0), splits=("validation",))})
    data = root / "data"
    run_campaign([sc], data, jobs=2)
    src = read_flight(list_flight_files(data, "landing", "validation")[0])
    d = src.data.copy()
    d["alpha_vane_deg"] = apply_vane_fault(d["time_s"].to_numpy(), d["alpha_vane_deg"].to_numpy(),
                                           FaultSpec(kind="stuck", onset_s=0.0))
    meta = replace(src.meta, flight_id=STUCK_ID)
    write_flight(flight_path(data, "landing", "validation", STUCK_ID), d, meta)
    return data


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibrated")
    data = tiny_weight_check(root)
    model = fit_dataset(data, "landing", fit_config())
    a = assess([model], data, baselines=False, noise_study=False)
    out = root / "report"
    summary = write_report(a, out)
    return data, model, a, out, summary


def test_cal_column_nan_inside_the_window_and_recomputable(campaign):
    data, model, a, out, summary = campaign
    window = summary["calibration"]["per_regime"]["landing"]["window_s"]
    assert window == 30.0
    flights = pd.read_parquet(out / "flights.parquet").set_index("flight_id")
    row = next(r for r in summary["rows"] if r["estimator"] == VS_CAL
               and r["split"] == "validation")
    mse, pse, n = [], [], 0
    for p in sorted((out / "predictions" / "landing").glob("*validation*.parquet")):
        df = pd.read_parquet(p)
        assert CAL_COLUMN in df.columns
        t = df["time_s"].to_numpy()
        cal = df[CAL_COLUMN].to_numpy()
        fr = flights.loc[p.stem]
        if fr["cal_state"] == "refused":
            continue
        n += 1
        # NaN up to and including the freeze (t counts from the sensor's start, the flight's
        # first sample); the sample interval is 0.02 s
        t0 = float(read_flight(flight_path(data, "landing", "validation", p.stem))
                   .data["time_s"].iloc[0])
        assert np.isnan(cal[t - t0 <= fr["cal_window_s"] + 1e-9]).all()
        assert np.isfinite(cal[t - t0 > fr["cal_window_s"] + 1e-9]).all()
        assert fr["cal_window_s"] == pytest.approx(window, abs=0.05)
        after = np.isfinite(cal)
        e = df["alpha_true_deg"].to_numpy()[after] - cal[after]
        mse.append(np.mean(np.abs(e)))
        pse.append(np.max(np.abs(e)))
        # the per-flight metrics of both after-window rows are of the same samples
        assert fr["fp_narx_cal__mean_abs_error_deg"] == pytest.approx(mse[-1], rel=1e-9)
        m = flight_metrics(df["alpha_true_deg"].to_numpy()[after],
                           df["alpha_vs_deg"].to_numpy()[after])
        assert fr["fp_narx_after_window__mean_abs_error_deg"] == pytest.approx(
            m.mean_abs_error_deg, rel=1e-9)
    assert n == row["n_flights"] == 6
    assert row["max_mean_abs_error_deg"] == pytest.approx(max(mse), rel=1e-9)
    assert row["max_peak_abs_error_deg"] == pytest.approx(max(pse), rel=1e-9)
    # the calibrated and uncalibrated rows side by side, and a goal check of the calibrated one
    ests = {r["estimator"] for r in summary["rows"] if r["split"] == "validation"}
    assert {VS, VS_CAL, VS_AFTER} <= ests
    g = summary["goal_calibrated"]["per_regime"]["landing"]
    assert g["max_peak_abs_error_deg"] == row["max_peak_abs_error_deg"]
    assert g["meets_goal"] == (row["max_peak_abs_error_deg"] <= 0.5
                               and row["max_mean_abs_error_deg"] <= 0.10)


def test_stuck_vane_from_the_start_is_refused_and_shown(campaign):
    _, _, _, out, summary = campaign
    cal = summary["calibration"]["per_regime"]["landing"]
    assert cal["refused"] == 1 and cal["calibrated"] == 6
    assert [f["flight_id"] for f in cal["refused_flights"]] == [STUCK_ID]
    assert "disagree" in cal["refused_flights"][0]["reason"]
    assert summary["goal_calibrated"]["per_regime"]["landing"]["refused"] == 1
    flights = pd.read_parquet(out / "flights.parquet").set_index("flight_id")
    assert flights.loc[STUCK_ID, "cal_state"] == "refused"
    assert "disagree" in flights.loc[STUCK_ID, "cal_reason"]
    assert np.isnan(flights.loc[STUCK_ID, "fp_narx_cal__mean_abs_error_deg"])
    pred = pd.read_parquet(out / "predictions" / "landing" / f"{STUCK_ID}.parquet")
    assert pred[CAL_COLUMN].isna().all() and pred["alpha_vs_deg"].notna().all()
    page = (out / "report.html").read_text()
    assert "In-flight calibration" in page and STUCK_ID in page


def test_weight_estimate_next_to_the_manifest_truth(campaign):
    data, _, _, out, summary = campaign
    flights = pd.read_parquet(out / "flights.parquet").set_index("flight_id")
    manifest = pd.read_parquet(data / "manifest.parquet").set_index("flight_id")
    val = flights[flights["split"] == "validation"].drop(index=STUCK_ID)
    for col in (ENTRY_ERROR_COLUMN, FMS_ERROR_COLUMN):
        assert np.allclose(val[col], manifest.loc[val.index, col])
    assert (val[ENTRY_ERROR_COLUMN] != 0).sum() >= 2  # the campaign has gross entry errors
    # the estimate follows the truth: within a few % of the weight on this tiny model
    assert np.all(np.abs(val["cal_weight_error_pct"] - val[FMS_ERROR_COLUMN]) < 4.0)
    assert set(flights["cal_state"]) <= {"calibrated", "refused", "frozen-on-alarm"}
    # training flights of the campaign carry its record too: no entry error, the FMS's own
    est = flights[flights["split"] == "estimation"]
    assert (est[ENTRY_ERROR_COLUMN] == 0).all() and est[FMS_ERROR_COLUMN].abs().max() < 4.0
    assert np.allclose(est[FMS_ERROR_COLUMN], manifest.loc[est.index, FMS_ERROR_COLUMN])


def test_weight_check_section(campaign):
    _, _, _, out, summary = campaign
    w = summary["weight_check"]["landing"]
    flights = pd.read_parquet(out / "flights.parquet")
    val = flights[flights["split"] == "validation"]
    gross = val[val[FMS_ERROR_COLUMN].abs() >= 5.0]
    assert w["gross_flights"] == len(gross) >= 2
    assert w["ordinary_flights"] == int((val[ENTRY_ERROR_COLUMN] == 0).sum())
    flagged = gross[gross["cal_weight_flag"] & (gross["cal_weight_flag_time_s"] <= 30.0)]
    assert w["detected_pct"] == pytest.approx(100.0 * len(flagged) / len(gross))
    # the z-test flags an error only as far as this flight's estimate allows: on 9 training
    # flights the >= 10 % errors are flagged unless their estimate is too uncertain
    assert w["false_flags"] == 0 and len(flagged) >= 1
    sure = gross[gross["cal_weight_error_std_pct"] < 2.5]
    assert sure["cal_weight_flag"].all()
    assert 10.0 <= w["delay_max_s"] <= 30.0  # not before min_window_s
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["weight_check"] == summary["weight_check"]
    assert "weight_check.png" in summary["figures"] and (out / "weight_check.png").is_file()
    assert "Gross-weight check" in (out / "report.html").read_text()


def test_weight_check_stats_counts_known_rows():
    def row(truth, entry, est, flag, t=12.0, state="calibrated"):
        return {FMS_ERROR_COLUMN: truth, ENTRY_ERROR_COLUMN: entry, "cal_weight_error_pct": est,
                "cal_weight_flag": flag, "cal_weight_flag_time_s": t if flag else np.nan,
                "cal_weight_flag_error_pct": est if flag else np.nan, "cal_state": state}

    rows = [row(8.0, 7.5, 7.0, True), row(-6.0, -6.5, -5.0, True, t=31.0),  # too late
            row(-9.0, -9.0, -9.5, False, state="refused"), row(1.0, 0.0, 0.5, False),
            row(-0.5, 0.0, 3.0, True), row(3.0, 2.0, 3.0, False)]  # small entry: neither
    w = weight_check_stats(rows)
    assert (w["gross_flights"], w["gross_flagged_within"], w["gross_refused"]) == (3, 1, 1)
    assert w["detected_pct"] == pytest.approx(100 / 3)
    assert w["delay_max_s"] == 12.0 and w["flag_error_rms_pct"] == pytest.approx(1.0)
    assert (w["ordinary_flights"], w["false_flags"]) == (2, 1)
    # RMS over the 5 flights not refused: errors -1, 1, -0.5, 3.5, 0
    assert w["weight_rms_pct"] == pytest.approx(np.sqrt((1 + 1 + 0.25 + 12.25) / 5))


def test_same_inputs_same_bytes(campaign, tmp_path):
    data, model, _, out, _ = campaign
    shutil.copytree(out, tmp_path / "first")
    write_report(assess([model], data, baselines=False, noise_study=False), tmp_path / "again",
                 figures=False)
    for name in ("flights.parquet", f"predictions/landing/{STUCK_ID}.parquet"):
        assert (tmp_path / "again" / name).read_bytes() == (out / name).read_bytes()


def test_weight_truth_without_an_entry_table_comes_from_the_logged_weights(campaign):
    from dataclasses import replace

    from aoa_vs.assess.calibrated import weight_truth

    data = campaign[0]
    f = read_flight(list_flight_files(data, "landing", "validation")[0])
    rec = f.meta.extra["weight_entry"]
    plain = replace(f, meta=replace(f.meta, extra={k: v for k, v in f.meta.extra.items()
                                                   if k != "weight_entry"}))
    got = weight_truth(plain)
    assert got[ENTRY_ERROR_COLUMN] is None
    assert got[FMS_ERROR_COLUMN] == pytest.approx(rec["fms_error_pct"], abs=1e-9)


def test_each_airframe_carries_its_record_over_its_flights(campaign):
    """validate calibrates as on board: the flights of one airframe (here the whole campaign)
    in their listed order, each with the record its earlier flights left (the same states as
    a manual sequence of calibrated_run and airframe_update); a flight of another airframe
    starts from no record."""
    from dataclasses import replace

    from aoa_vs.assess.assessment import add_calibrated
    from aoa_vs.assess.calibrated import calibrated_run
    from aoa_vs.calibration import airframe_update, calibration_of
    from aoa_vs.dataset import Flight

    _, model, a, _, _ = campaign
    cal = calibration_of(model)
    results = [r for r in a.results if r.regime == "landing"]
    assert len({r.flight.meta.airframe for r in results}) == 1
    assert results[0].flight.meta.airframe == f"rj90/{results[0].flight.meta.seed}"
    rec, changed = None, 0
    for r in results:
        full = np.concatenate([np.full(r.start, np.nan), r.estimates[VS]])
        run = calibrated_run(model, r.flight, cal, full, airframe=rec)
        assert run.state == r.calibration.state, r.flight_id
        first = calibrated_run(model, r.flight, cal, full)
        changed += first.state != run.state
        rec = airframe_update(cal, rec, run.state, run.window_sums)
    assert rec.flights == sum(r.calibration.state.status == "calibrated" for r in results)
    assert changed >= len(results) // 2  # the record moves the later flights' estimates
    # the last flight on an airframe of its own: as a first flight
    last = results[-1]
    meta = replace(last.flight.meta, extra={**last.flight.meta.extra, "airframe": "other"})
    alone = replace(last, flight=Flight(last.flight.data, meta),
                    estimates=dict(last.estimates), metrics=dict(last.metrics))
    add_calibrated([results[0], alone], {"landing": model})
    full = np.concatenate([np.full(last.start, np.nan), last.estimates[VS]])
    assert alone.calibration.state == calibrated_run(model, last.flight, cal, full).state
