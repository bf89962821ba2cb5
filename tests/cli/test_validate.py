"""``aoa-vs validate`` end to end on a tiny real JSBSim campaign: generate -> fit -> validate."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from aoa_vs.assess.validate import PREDICTION_COLUMNS
from aoa_vs.dataset import load_flights

SCENARIO = """
name = "tiny-landing"
aircraft = "fokker100"
regime = "landing"
seed = 11

[splits.structure]
flights = 2
duration_s = 25.0

[splits.estimation]
flights = 3
duration_s = 25.0

[splits.validation]
flights = 2
duration_s = 25.0

[turbulence]
level = "light"
"""


def aoa_vs(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "aoa_vs", *map(str, args)],
                          capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise AssertionError(f"aoa-vs {args[0]} failed ({proc.returncode}):\n{proc.stderr}")
    return proc


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp("e2e")
    (base / "tiny.toml").write_text(SCENARIO)
    aoa_vs("generate", base / "tiny.toml", "--out", base / "data", "--jobs", "1")
    aoa_vs("fit", base / "data", "--out", base / "models")
    return base


@pytest.fixture(scope="module")
def report(campaign):
    out = campaign / "report"
    proc = aoa_vs("validate", campaign / "models" / "landing.json", campaign / "data",
                  "--out", out)
    return out, proc


def test_validate_writes_the_report(report, campaign):
    out, proc = report
    assert "landing validation:   2 flights" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["target_column"] == "alpha_true_deg"
    cell = summary["regimes"]["landing"]["validation"]
    flights = load_flights(campaign / "data", "landing", "validation")
    errs = []
    for f in flights:
        df = pd.read_parquet(out / "predictions" / "landing" / f"{f.flight_id}.parquet")
        assert tuple(df.columns) == PREDICTION_COLUMNS
        assert len(df) == len(f) - summary["models"]["landing"]["max_lag"]
        errs.append(df["alpha_true_deg"].to_numpy() - df["alpha_vs_deg"].to_numpy())
    assert cell["max_mean_abs_error_deg"] == pytest.approx(
        max(np.mean(np.abs(e)) for e in errs), rel=1e-12)
    assert cell["max_peak_abs_error_deg"] == pytest.approx(
        max(np.max(np.abs(e)) for e in errs), rel=1e-12)
    # A real JSBSim flight: the sensor tracks AoA to within a fraction of its range.
    assert cell["max_mean_abs_error_deg"] < 0.25 * cell["alpha_range_deg"]
    # Every baseline was fitted on the model's own training flights.
    model = json.loads((campaign / "models" / "landing.json").read_text())
    trained = sorted(_training_ids(model))
    bls = summary["models"]["landing"]["baselines"]
    assert set(bls) == {"narx", "linear", "lift", "lift-full", "kinematic"}
    for info in bls.values():
        assert info["training_flights"] == trained
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(summary["figures"]) >= 9
    assert len(pd.read_parquet(out / "flights.parquet")) == 5


def _training_ids(model_doc):
    tf = model_doc["training_flights"]
    if isinstance(tf, dict):
        return {i for v in tf.values() for i in v}
    return set(tf)


def test_against_vane(campaign, tmp_path):
    out = tmp_path / "vane"
    aoa_vs("validate", campaign / "models" / "landing.json", campaign / "data", "--out", out,
           "--against", "vane", "--no-baselines", "--no-figures", "--split", "structure",
           "--split", "validation")
    s = json.loads((out / "summary.json").read_text())
    assert s["against"] == "vane" and s["target_column"] == "alpha_vane_deg"
    assert sorted(s["regimes"]["landing"]) == ["structure", "validation"]
    assert s["figures"] == [] and s["models"]["landing"]["baselines"] == {}
    assert "measured AoA vane" in (out / "report.html").read_text()


def _one_line_error(proc, *needles):
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("aoa-vs: error: "), proc.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def test_bad_input_one_line_and_report_untouched(campaign, tmp_path):
    out = tmp_path / "report"
    out.mkdir()
    (out / "keep.txt").write_text("previous")
    doc = json.loads((campaign / "models" / "landing.json").read_text())
    doc["regime"] = "clean"
    clean = tmp_path / "clean.json"
    clean.write_text(json.dumps(doc))
    _one_line_error(aoa_vs("validate", clean, campaign / "data", "--out", out, check=False),
                    "regime 'clean'", "landing")
    broken = tmp_path / "broken.json"
    broken.write_text("{not json")
    _one_line_error(aoa_vs("validate", broken, campaign / "data", "--out", out, check=False),
                    "broken.json")
    _one_line_error(aoa_vs("validate", campaign / "models" / "landing.json", campaign / "data",
                           "--out", out, "--extra", "moderate", check=False), "LABEL=DIR")
    _one_line_error(aoa_vs("validate", campaign / "models" / "landing.json", tmp_path / "nope",
                           "--out", out, check=False), "nope")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.json", "clean.json", "report"]
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
