"""Reading model files for on-board use: what is checked, and the one-line errors."""

from __future__ import annotations

import json

import pytest

from aoa_vs.errors import ModelError
from aoa_vs.runtime import load_spec, read_envelope, spec_from_dict


@pytest.fixture
def doc(demo):
    return json.loads(demo.models["paper"].read_text())


def test_spec_of_the_recommended_sensor(demo):
    spec = load_spec(demo.models["paper"])
    assert spec.columns == ("gross_weight_fms_lbs", "az_g", "qbar_psf", "elevator_deg",
                            "stabilizer_deg", "q_dps", "ax_g", "mach_mach")
    assert spec.target.name == "alpha_true_deg" and not spec.feedback
    assert spec.sample_rate_hz == 50.0 and spec.fingerprint.startswith("sha256:")
    assert spec.coef.shape == (len(spec.terms), 2) and spec.envelope is None


def _fails(d, words):
    with pytest.raises(ModelError) as exc:
        spec_from_dict(d, "m.json")
    msg = str(exc.value)
    assert msg.startswith("m.json: ") and words in msg and "\n" not in msg, msg


@pytest.mark.parametrize("change, words", [
    (lambda d: d.update(schema="other"), "not an aoa-vs FP-NARX model"),
    (lambda d: d.update(schema_version=2), "schema version 2"),
    (lambda d: d.pop("coefficients"), "lacks key 'coefficients'"),
    (lambda d: d["coefficients"]["values"].pop(), "coefficients are"),
    (lambda d: d["regressors"].__setitem__(1, "nope[t-1]"), "not a lagged signal"),
    (lambda d: d["regressors"].__setitem__(1, "cls_norm[t+1]"), "cannot parse regressor"),
    (lambda d: d["scheduling"].update(basis=["1", "ax_g"]), "does not follow"),
    (lambda d: d["scaling"].pop("ax_g"), "no scaling for signal ax_g"),
    (lambda d: d["config"]["derived"].update(cls_norm="W *"), "cannot parse expression"),
    (lambda d: d["config"]["derived"].update(cls_norm="log(ch(3))"), "positional channel"),
    (lambda d: d.update(weight_columns=["nope_lbs"]), "weight column(s) nope_lbs"),
])
def test_bad_model_documents_are_one_line_errors(doc, change, words):
    change(doc)
    _fails(doc, words)


def test_bad_files_name_the_file(tmp_path):
    with pytest.raises(ModelError, match="nope.json: no such model file"):
        load_spec(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(ModelError, match="bad.json: not a readable JSON model file"):
        load_spec(bad)


def test_weight_columns_named_by_the_model_file(doc):
    doc["weight_columns"] = []
    assert spec_from_dict(doc).weight_columns == ()
    doc["weight_columns"] = ["gross_weight_fms_lbs"]
    assert spec_from_dict(doc).weight_columns == ("gross_weight_fms_lbs",)


def test_envelope_from_a_validate_summary(doc, tmp_path):
    env = {"signals": {"mach_mach": {"low": 0.20, "high": 0.40}}, "margin_of_span": 0.05}
    summary = tmp_path / "summary.json"
    summary.write_text(json.dumps({"envelope": {"landing": {"available": True, **env}}}))
    lim = read_envelope(summary, "landing")
    assert lim.signals == ("mach_mach",) and lim.lower == pytest.approx((0.19,)) \
        and lim.upper == pytest.approx((0.41,))
    with pytest.raises(ModelError, match="no training envelope for regime 'clean'"):
        read_envelope(summary, "clean")
    spec = spec_from_dict(doc).with_envelope(lim)
    assert spec.envelope == lim
    with pytest.raises(ModelError, match="theta_deg are not signals of the model"):
        spec.with_envelope(read_envelope({"signals": {"theta_deg": {"low": 0, "high": 1}}},
                                         "landing"))
