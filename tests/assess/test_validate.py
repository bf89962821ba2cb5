import json

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from aoa_vs.assess.assessment import assess
from aoa_vs.assess.metrics import flight_metrics
from aoa_vs.assess.validate import PREDICTION_COLUMNS, validate
from aoa_vs.dataset import (
    METADATA_KEY,
    PAPER_INPUTS,
    flight_path,
    load_flights,
    read_flight,
    unit_of,
)
from aoa_vs.errors import DataError, ModelError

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


#: Pixel size of each figure (figsize in inches x 100 dpi): two regimes, three model inputs,
#: five estimators (the stand-in has no FitConfig, so no identified baselines).
FIGURE_PIXELS = {
    "summary_bars.png": (420, 1000), "aoa_landing.png": (360, 1000),
    "inputs_clean.png": (465, 1000), "vs_typical_landing.png": (800, 1000),
    "vs_worst_clean.png": (800, 1000), "error_vs_alpha.png": (420, 840),
    "error_vs_airspeed.png": (420, 840), "error_distribution.png": (380, 840),
    "bias_vs_weight.png": (420, 700), "estimators.png": (495, 1100),
}


def _rgb(hex_colour):
    return np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)]) / 255.0


def _pixels_of(img, hex_colour, tol=0.02):
    return int(np.all(np.abs(img[..., :3] - _rgb(hex_colour)) < tol, axis=-1).sum())


def test_figures_and_page(report):
    import base64
    import re

    from matplotlib.image import imread

    from aoa_vs.assess import figures as fg

    out, summary = report
    assert set(FIGURE_PIXELS) <= set(summary["figures"])
    images = {}
    for name in summary["figures"]:
        img = imread(out / name)
        images[name] = img
        # drawn, not blank: a figure of one colour has no spread
        assert img.ndim == 3 and img[..., :3].std() > 0.05, name
    for name, shape in FIGURE_PIXELS.items():
        assert images[name].shape[:2] == shape, name
    # the virtual sensor's colour is drawn where its trace is, and not where it is not
    for name in ("vs_typical_landing.png", "vs_worst_clean.png"):
        assert _pixels_of(images[name], fg.C_VS) > 300, name  # measured 852 (dashed)
    assert _pixels_of(images["aoa_landing.png"], fg.C_VS) == 0
    # every figure is a different picture
    flat = [img.tobytes() for img in images.values()]
    assert len(set(flat)) == len(flat)
    html = (out / "report.html").read_text()
    embedded = re.findall(r"data:image/png;base64,([A-Za-z0-9+/=]+)", html)
    assert sorted(base64.b64decode(b) for b in embedded) == sorted(
        (out / n).read_bytes() for n in summary["figures"])
    assert "true aerodynamic AoA" in html
    assert "What limits the error" in html and "ONE input made noise-free" in html
    d = json.loads((out / "summary.json").read_text())["diagnostics"]
    assert set(d) == set(REGIMES) and "qbar_psf" in d["landing"]["one_input_noise_free"]
    assert "src='summary_bars.png'" not in html  # self-contained


def test_known_error_without_noise(tmp_path):
    data = write_dataset(tmp_path / "d", regimes=REGIMES)
    models = _models((0.25, -0.4))
    for m in models:  # the baselines fit the model's target: the truth, so the lift one is exact
        m.target_ = "alpha_true_deg"
    s = validate(models, data, tmp_path / "r", figures=False)
    for regime, off in zip(REGIMES, (0.25, -0.4), strict=True):
        for split in ("estimation", "validation"):
            cell = s["regimes"][regime][split]
            assert cell["max_mean_abs_error_deg"] == pytest.approx(abs(off), abs=1e-9)
            assert cell["max_peak_abs_error_deg"] == pytest.approx(abs(off), abs=1e-9)
            assert cell["bias_deg"] == pytest.approx(-off, abs=1e-9)
    # On these flights atan(ax/az) and alpha = A + B W Nz / qbar are exact (synth.py): both
    # baselines' errors vanish on every regime and split. The full lift equation needs q_dps,
    # which the flights lack, so it is left out with a note.
    rows = {(r["regime"], r["split"], r["estimator"]): r for r in s["rows"]}
    for regime in REGIMES:
        for split in ("estimation", "validation"):
            for est in ("kinematic", "lift"):
                row = rows[(regime, split, est)]
                assert row["n_flights"] == 3
                assert row["max_peak_abs_error_deg"] < 1e-9, (regime, split, est)
            assert (regime, split, "lift-full") not in rows
        assert any(n.startswith(f"{regime}: baseline lift-full not fitted") and "q_dps" in n
                   for n in s["notes"])
    assert s["goal"]["per_regime"]["landing"]["meets_goal"] is False
    assert s["goal"]["per_regime"]["landing"]["meets_paper"] is True


def test_baselines_fitted_on_model_training_flights(report):
    _, summary = report
    for regime in REGIMES:
        bls = summary["models"][regime]["baselines"]
        assert {"lift", "kinematic"} <= set(bls)
        for info in bls.values():
            assert info["training_flights"] == sorted(_ids(regime))


def test_noise_study_uses_true_inputs(report, noisy):
    _, summary = report
    rows = {(r["regime"], r["split"], r["estimator"]): r for r in summary["rows"]}
    clean = rows[("landing", "validation", "fp-narx-noise-free-inputs")]
    assert clean["max_peak_abs_error_deg"] == pytest.approx(0.1, abs=1e-9)
    # with the measured inputs, the stand-in's own error on the noisy flights
    peak = max(np.max(np.abs(f.data["alpha_true_deg"].to_numpy()[1:]
                             - StandInModel("landing", 0.1).simulate(f)))
               for f in load_flights(noisy, "landing", "validation"))
    assert peak > 0.3  # 0.003 g of accelerometer noise is ~0.17 deg (1 sigma) of atan(ax/az)
    assert rows[("landing", "validation", "fp-narx")]["max_peak_abs_error_deg"] == pytest.approx(
        peak, rel=1e-12)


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
    cell = s["extra"]["moderate"]["landing"]["validation"]
    assert cell["n_flights"] == 2
    assert "clean" not in s["extra"]["moderate"]
    assert any("moderate: no clean flights" in n for n in s["notes"])
    # the extra rows are the stand-in's errors on the extra flights, not on the main ones
    pred = tmp_path / "r/extra/moderate/predictions/landing"
    assert sorted(p.name for p in pred.iterdir()) == ["lval000.parquet", "lval001.parquet"]
    errs = []
    for f in load_flights(extra, "landing", "validation"):
        df = pd.read_parquet(pred / f"{f.flight_id}.parquet")
        np.testing.assert_allclose(df["alpha_vs_deg"], StandInModel("landing", 0.1).simulate(f))
        errs.append(f.data["alpha_true_deg"].to_numpy()[1:] - df["alpha_vs_deg"].to_numpy())
    assert cell["max_peak_abs_error_deg"] == pytest.approx(
        max(np.max(np.abs(e)) for e in errs), rel=1e-12)
    assert cell["max_peak_abs_error_deg"] != pytest.approx(
        s["regimes"]["landing"]["validation"]["max_peak_abs_error_deg"], rel=1e-3)
    assert s["main_dataset"] == "light" and {r["dataset"] for r in s["rows"]} == {"light",
                                                                                 "moderate"}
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
    with pytest.raises(DataError, match=r"lval001.*qbar_psf"):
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


def test_assess_writes_nothing(noisy, tmp_path, monkeypatch):
    before = sorted((p, p.stat().st_mtime_ns) for p in noisy.rglob("*"))
    monkeypatch.chdir(tmp_path)  # where a stray relative write would land
    a = assess(_models(), noisy)
    assert len(a.results) == 12
    assert list(tmp_path.iterdir()) == []
    assert sorted((p, p.stat().st_mtime_ns) for p in noisy.rglob("*")) == before


def test_identified_baselines_share_structure_and_flights(noisy):
    import warnings

    from aoa_vs.assess.assessment import fit_baselines
    from aoa_vs.ident import FPNARX

    s = load_flights(noisy, "landing", "structure")
    e = load_flights(noisy, "landing", "estimation")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = FPNARX(_table1(max_terms=6)).fit(s, e)
    notes: list[str] = []
    out = fit_baselines(model, s, e, notes)
    narx, linear = out["narx"], out["linear"]
    assert narx.terms_ == model.terms_  # phase (a) structure, re-estimated without pooling
    assert narx.scheduling_ == {} and model.scheduling_
    assert linear.terms_[0] == "1" and len(linear.terms_) > 1
    assert all("[t" in t and "*" not in t and "^" not in t for t in linear.terms_[1:])
    for est in out.values():
        assert sorted(est.training_flights_) == sorted(model.training_flights_)


def _table1(**kw):
    """The paper's Table-1 configuration, spelled out (not the package default)."""
    from aoa_vs.ident import FitConfig

    base = {"target": "alpha_vane_deg", "inputs": PAPER_INPUTS, "ny": 0, "nu": 1, "degree": 2,
            "selection": "sdc", "max_terms": 22, "scheduling": {"ax_g": 1, "tas_kt": 2},
            "derived": {}}
    return FitConfig.paper_table1(**{**base, **kw})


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
    cfg = FitConfig.paper_table1(
        target="alpha_true_deg", inputs=("cls_norm", "az_g"), ny=0, nu=1, degree=1,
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
    # the paper's Table 1 (its seven inputs, degree 2, SDC, 22 terms, pooled on ax and TAS),
    # fitted to the model's target, whatever the package default is
    t1 = table1.config_
    assert t1 == _table1(target=cfg.target)
    assert (t1.inputs, t1.degree, t1.selection, t1.max_terms, dict(t1.scheduling)) == (
        PAPER_INPUTS, 2, "sdc", 22, {"ax_g": 1, "tas_kt": 2})
    for est in out.values():
        assert sorted(est.training_flights_) == sorted(model.training_flights_)
    # A weight error common to all flights is absorbed by the coefficient: same predictions.
    f = e[0]
    np.testing.assert_allclose(exact.simulate(f), model.simulate(f), atol=1e-8)
