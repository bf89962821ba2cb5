import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from aoa_vs.assess.assessment import assess
from aoa_vs.assess.metrics import flight_metrics
from aoa_vs.assess.validate import PREDICTION_COLUMNS, validate
from aoa_vs.dataset import METADATA_KEY, flight_path, load_flights, read_flight, unit_of
from aoa_vs.errors import AoaVsError, DataError, ModelError

from .synth import StandInModel, write_dataset

REGIMES = ("landing", "clean")


def _ids(regime):
    p = regime[:1]
    return [f"{p}str{i:03d}" for i in range(2)] + [f"{p}est{i:03d}" for i in range(3)]


def _models(offsets=(0.1, -0.2)):
    return [StandInModel(r, o, _ids(r)) for r, o in zip(REGIMES, offsets, strict=True)]


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("noisy"), regimes=REGIMES, noise_g=0.003)


@pytest.fixture(scope="module")
def report(noisy, tmp_path_factory):
    out = tmp_path_factory.mktemp("rep") / "report"
    summary = validate(_models(), noisy, out)
    return out, summary


def test_summary_recomputed_from_predictions(report):
    out, summary = report
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk["against"] == "true" and on_disk["target_column"] == "alpha_true_deg"
    assert on_disk["regimes"] == summary["regimes"]
    for regime in REGIMES:
        for split in ("estimation", "validation"):
            cell = on_disk["regimes"][regime][split]
            files = sorted((out / "predictions" / regime).glob(f"{regime[:1]}{split[:3]}*"))
            assert len(files) == cell["n_flights"] == 3
            errs = []
            for p in files:
                df = pd.read_parquet(p)
                assert tuple(df.columns) == PREDICTION_COLUMNS
                errs.append(df["alpha_true_deg"].to_numpy() - df["alpha_vs_deg"].to_numpy())
            assert cell["max_mean_abs_error_deg"] == pytest.approx(
                max(np.mean(np.abs(e)) for e in errs), rel=1e-12)
            assert cell["max_peak_abs_error_deg"] == pytest.approx(
                max(np.max(np.abs(e)) for e in errs), rel=1e-12)
            allx = np.concatenate(errs)
            assert cell["bias_deg"] == pytest.approx(allx.mean(), rel=1e-9)
            assert cell["rms_error_deg"] == pytest.approx(np.sqrt(np.mean(allx**2)), rel=1e-9)


def test_predictions_align_with_flights(report, noisy):
    out, _ = report
    f = read_flight(flight_path(noisy, "landing", "validation", "lval000"))
    df = pd.read_parquet(out / "predictions" / "landing" / "lval000.parquet")
    assert len(df) == len(f) - 1  # the stand-in's max_lag_ is 1
    np.testing.assert_array_equal(df["time_s"], f.data["time_s"].iloc[1:])
    np.testing.assert_array_equal(df["alpha_vane_deg"], f.data["alpha_vane_deg"].iloc[1:])
    np.testing.assert_allclose(df["alpha_vs_deg"], StandInModel("landing", 0.1).simulate(f))


def test_flights_table(report):
    out, summary = report
    ft = pd.read_parquet(out / "flights.parquet")
    assert len(ft) == 12 and ft["flight_id"].is_unique
    assert {"gross_weight_lbs", "kcas", "mean_abs_error_deg", "peak_abs_error_deg",
            "lift__mean_abs_error_deg", "kinematic__peak_abs_error_deg"} <= set(ft.columns)
    v = ft[(ft.regime == "clean") & (ft.split == "validation")]
    assert v["peak_abs_error_deg"].max() == pytest.approx(
        summary["regimes"]["clean"]["validation"]["max_peak_abs_error_deg"])


def test_figures_and_page(report):
    out, summary = report
    for name in ("summary_bars.png", "aoa_landing.png", "inputs_clean.png",
                 "vs_typical_landing.png", "vs_worst_clean.png", "estimators.png",
                 "error_vs_alpha.png", "error_vs_airspeed.png", "error_distribution.png",
                 "bias_vs_weight.png"):
        assert name in summary["figures"]
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(summary["figures"])
    assert "true aerodynamic AoA" in html
    assert "What limits the error" in html and "ONE input made noise-free" in html
    d = json.loads((out / "summary.json").read_text())["diagnostics"]
    assert set(d) == set(REGIMES) and "qbar_psf" in d["landing"]["one_input_noise_free"]
    assert "src='summary_bars.png'" not in html  # self-contained


def test_known_error_without_noise(tmp_path):
    data = write_dataset(tmp_path / "d", regimes=REGIMES)
    s = validate(_models((0.25, -0.4)), data, tmp_path / "r", figures=False)
    for regime, off in zip(REGIMES, (0.25, -0.4), strict=True):
        for split in ("estimation", "validation"):
            cell = s["regimes"][regime][split]
            assert cell["max_mean_abs_error_deg"] == pytest.approx(abs(off), abs=1e-9)
            assert cell["max_peak_abs_error_deg"] == pytest.approx(abs(off), abs=1e-9)
            assert cell["bias_deg"] == pytest.approx(-off, abs=1e-9)
    # Kinematic and lift baselines are exact on these flights.
    for row in s["rows"]:
        if row["estimator"] in ("kinematic",) and row["split"] == "validation":
            assert row["max_peak_abs_error_deg"] < 1e-9
    assert s["goal"]["per_regime"]["landing"]["meets_goal"] is False
    assert s["goal"]["per_regime"]["landing"]["meets_paper"] is True


def test_baselines_fitted_on_model_training_flights(report):
    _, summary = report
    for regime in REGIMES:
        bls = summary["models"][regime]["baselines"]
        assert {"lift", "kinematic"} <= set(bls)
        for info in bls.values():
            assert info["training_flights"] == sorted(_ids(regime))


def test_noise_study_uses_true_inputs(report):
    _, summary = report
    rows = {(r["regime"], r["split"], r["estimator"]): r for r in summary["rows"]}
    clean = rows[("landing", "validation", "fp-narx-noise-free-inputs")]
    assert clean["max_peak_abs_error_deg"] == pytest.approx(0.1, abs=1e-9)
    assert rows[("landing", "validation", "fp-narx")]["max_peak_abs_error_deg"] > 0.2


def test_against_vane(noisy, tmp_path):
    s = validate(_models(), noisy, tmp_path / "r", against="vane", figures=False)
    assert s["target_column"] == "alpha_vane_deg" and not s["goal"]["applies"]
    assert "vane" not in s["estimators"]
    f = read_flight(flight_path(noisy, "clean", "validation", "cval002"))
    yhat = StandInModel("clean", -0.2).simulate(f)
    m = flight_metrics(f.data["alpha_vane_deg"].to_numpy()[1:], yhat)
    ft = pd.read_parquet(tmp_path / "r" / "flights.parquet").set_index("flight_id")
    assert ft.loc["cval002", "mean_abs_error_deg"] == pytest.approx(m.mean_abs_error_deg)


def test_same_inputs_same_bytes(noisy, tmp_path, report):
    out, _ = report
    again = tmp_path / "again"
    validate(_models(), noisy, again)
    names = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert names == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    for n in names:
        assert (out / n).read_bytes() == (again / n).read_bytes(), n


def test_extra_dataset_rows(noisy, tmp_path):
    extra = write_dataset(tmp_path / "mod", regimes=("landing",), counts={"validation": 2},
                          noise_g=0.01, seed0=100)
    s = validate(_models(), noisy, tmp_path / "r", extra_data={"moderate": extra},
                 main_label="light", figures=False)
    assert s["extra"]["moderate"]["landing"]["validation"]["n_flights"] == 2
    assert "clean" not in s["extra"]["moderate"]
    assert any("moderate: no clean flights" in n for n in s["notes"])
    assert (tmp_path / "r/extra/moderate/predictions/landing/lval000.parquet").is_file()
    assert s["regimes"]["landing"]["validation"]["n_flights"] == 3


def test_baselines_skipped_when_training_flights_absent(noisy, tmp_path):
    models = [StandInModel("landing", 0.1, ["not-here"])]
    s = validate(models, noisy, tmp_path / "r", figures=False)
    assert s["models"]["landing"]["baselines"] == {}
    assert any("baselines skipped" in n for n in s["notes"])


# ------------------------------------------------------------------------- bad input


@pytest.fixture
def existing(tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "keep.txt").write_text("old report")
    return out


def _untouched(out):
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".report")] == []
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_regime_missing_from_data(noisy, existing):
    with pytest.raises(ModelError, match="no flights of regime 'takeoff'.*landing, clean"):
        validate([StandInModel("takeoff", 0.0)], noisy, existing)
    _untouched(existing)


def test_two_models_same_regime(noisy, existing):
    with pytest.raises(ModelError, match="two models for regime 'landing'"):
        validate([StandInModel("landing", 0.0), StandInModel("landing", 1.0)], noisy, existing)
    _untouched(existing)


def _write_raw(path, data, meta):
    """Write a flight file without the contract check, the way a broken logger would."""
    path.parent.mkdir(parents=True, exist_ok=True)
    units = {c: unit_of(c) for c in data.columns}
    t = pa.Table.from_pandas(data, preserve_index=False)
    pq.write_table(t.replace_schema_metadata({METADATA_KEY: meta.to_json(units)}), path)


def _copy_with(tmp_path, src, regime, fid, mutate):
    """Copy one regime of ``src``, with flight ``fid`` changed by ``mutate``."""
    root = tmp_path / "bad"
    for f in load_flights(src, regime):
        data = mutate(f.data.copy()) if f.flight_id == fid else f.data
        _write_raw(flight_path(root, f.regime, f.split, f.flight_id), data, f.meta)
    return root


def test_missing_model_input(noisy, tmp_path, existing):
    root = _copy_with(tmp_path, noisy, "landing", "lval001", lambda d: d.drop(columns="qbar_psf"))
    with pytest.raises(AoaVsError, match=r"lval001.*qbar_psf"):
        validate([StandInModel("landing", 0.0)], root, existing)
    _untouched(existing)


def test_missing_extra_input_named_by_model(noisy, tmp_path, existing):
    m = StandInModel("landing", 0.0)
    m.required_columns_ = (*m.required_columns_, "gross_weight_lbs")
    root = _copy_with(tmp_path, noisy, "landing", "lest002",
                      lambda d: d.drop(columns="gross_weight_lbs"))
    with pytest.raises(ModelError, match=r"lest002.*gross_weight_lbs needed by the landing model"):
        validate([m], root, existing)
    _untouched(existing)


def test_nan_in_flight(noisy, tmp_path, existing):
    def poke(d):
        d.loc[50, "az_g"] = np.nan
        return d

    root = _copy_with(tmp_path, noisy, "landing", "lval002", poke)
    with pytest.raises(DataError, match=r"lval002.*az_g.*NaN"):
        validate([StandInModel("landing", 0.0)], root, existing)
    _untouched(existing)


def test_gap_in_flight(noisy, tmp_path, existing):
    def gap(d):
        return d.drop(index=range(100, 110)).reset_index(drop=True)

    root = _copy_with(tmp_path, noisy, "landing", "lest000", gap)
    with pytest.raises(DataError, match=r"lest000.*gap"):
        validate([StandInModel("landing", 0.0)], root, existing)
    _untouched(existing)


def test_flight_shorter_than_lags(noisy, existing):
    m = StandInModel("landing", 0.0)
    m.max_lag_ = 500  # the synthetic flights have 400 samples
    with pytest.raises(ModelError, match=r"400 sample\(s\), shorter than the model's 500"):
        validate([m], noisy, existing)
    _untouched(existing)


def test_sample_rate_mismatch(noisy, existing):
    m = StandInModel("landing", 0.0)
    m.sample_rate_hz_ = 100.0
    with pytest.raises(ModelError, match="50 Hz.*100 Hz"):
        validate([m], noisy, existing)
    _untouched(existing)


def test_assess_writes_nothing(noisy, tmp_path):
    a = assess(_models(), noisy)
    assert len(a.results) == 12
    assert list(tmp_path.iterdir()) == []


def test_identified_baselines_share_structure_and_flights(noisy):
    import warnings

    from aoa_vs.assess.assessment import fit_baselines
    from aoa_vs.ident import FPNARX, FitConfig

    s = load_flights(noisy, "landing", "structure")
    e = load_flights(noisy, "landing", "estimation")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = FPNARX(FitConfig(max_terms=6)).fit(s, e)
    notes: list[str] = []
    out = fit_baselines(model, s, e, notes)
    narx, linear = out["narx"], out["linear"]
    assert narx.terms_ == model.terms_  # phase (a) structure, re-estimated without pooling
    assert narx.scheduling_ == {} and model.scheduling_
    assert all("[t" in t and "*" not in t and "^" not in t for t in linear.terms_[1:])
    for est in out.values():
        assert sorted(est.training_flights_) == sorted(model.training_flights_)


def test_report_directory_is_not_private(report):
    out, _ = report
    assert out.stat().st_mode & 0o055 == 0o055 & ~_umask_now()


def _umask_now():
    import os

    m = os.umask(0)
    os.umask(m)
    return m


class _Diverging(StandInModel):
    def simulate(self, flight):
        y = super().simulate(flight)
        if flight.flight_id == "lval001":
            y[len(y) // 2 :] = np.inf
        return y


def test_unstable_model_output(noisy, existing):
    with pytest.raises(ModelError, match=r"lval001.*not finite"):
        validate([_Diverging("landing", 0.0)], noisy, existing)
    _untouched(existing)


def test_summary_is_strict_json():
    from aoa_vs.fileio import json_text as to_json

    text = to_json({"a": float("nan"), "b": [1.0, float("inf")], "c": np.float64(2.5)})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": 2.5}


def test_study_rows_exact_weight_and_table1_on_same_flights(noisy):
    import warnings

    from aoa_vs.assess.assessment import fit_baselines
    from aoa_vs.ident import FPNARX, FitConfig

    s = load_flights(noisy, "landing", "structure")
    e = load_flights(noisy, "landing", "estimation")
    for f in (*s, *e):  # an FMS weight 2 % high on every flight
        f.data["gross_weight_fms_lbs"] = 1.02 * f.data["gross_weight_lbs"]
    cfg = FitConfig(target="alpha_true_deg", inputs=("cls_norm", "az_g"), degree=1,
                    selection="all", scheduling={},
                    derived={"cls_norm": "gross_weight_fms_lbs * az_g / qbar_psf / 1000"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = FPNARX(cfg).fit(s, e)
        notes: list[str] = []
        out = fit_baselines(model, s, e, notes, studies=True)
        plain = fit_baselines(model, s, e, [], studies=False)
    assert "exact-weight" not in plain and "table1" not in plain
    exact, table1 = out["exact-weight"], out["table1"]
    assert "gross_weight_lbs" in exact.required_columns_
    assert "gross_weight_fms_lbs" not in exact.required_columns_
    assert table1.config_.inputs == FitConfig().inputs and table1.config_.target == cfg.target
    for est in out.values():
        assert sorted(est.training_flights_) == sorted(model.training_flights_)
    # A weight error common to all flights is absorbed by the coefficient: same predictions.
    f = e[0]
    np.testing.assert_allclose(exact.simulate(f), model.simulate(f), atol=1e-8)
