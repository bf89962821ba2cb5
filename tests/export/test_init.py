"""What the exporter refuses, and that it writes nothing then."""

from __future__ import annotations

import json

import pytest

from aoa_vs.errors import ModelError
from aoa_vs.export import FILES, export, render


def _refused(src, out, words, **kw):
    with pytest.raises(ModelError) as exc:
        export(src, out, **kw)
    msg = str(exc.value)
    assert words in msg and "\n" not in msg, msg
    return msg


def test_unknown_schema_and_unsupported_features(demo, tmp_path):
    doc = json.loads(demo.models["paper"].read_text())
    bad = tmp_path / "bad.json"
    for change, words in ((lambda d: d.update(schema="aoa-vs/other"), "not an aoa-vs FP-NARX"),
                          (lambda d: d.update(schema_version=3), "schema version 3"),
                          (lambda d: d.update(calibration={"window_s": 30}),
                           "not an aoa-vs calibration entry"),
                          (lambda d: d.update(lookahead={"s": 1}),
                           "model feature(s) lookahead not supported")):
        d = json.loads(json.dumps(doc))
        change(d)
        bad.write_text(json.dumps(d))
        out = tmp_path / "out"
        assert _refused(bad, out, words).startswith(str(bad))
        assert not out.exists()


def test_an_existing_folder_is_replaced_only_if_it_is_an_export(demo, tmp_path):
    out = tmp_path / "c"
    export(demo.models["paper"], out)
    (out / "aoa_vs_check").write_bytes(b"built")  # a build product may go
    export(demo.models["paper"], out)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        n for n in FILES if "monitor" not in n and "calibration" not in n)
    (out / "notes.txt").write_text("mine")
    _refused(demo.models["paper"], out, "holds other files (notes.txt)")
    assert (out / "notes.txt").read_text() == "mine"


def test_calibration_is_exported_unless_asked_not_to(demo, tmp_path):
    files = render(demo.models["calibrated"])
    assert {"aoa_vs_calibration.h", "aoa_vs_calibration.c"} <= set(files)
    man = json.loads(files["aoa_vs_export.json"])
    assert man["calibration"]["columns"] == ["alpha_vane_deg", "q_dps", "tas_kt"]
    assert '#include "aoa_vs_calibration.h"' in files["aoa_vs_check.c"]
    plain = render(demo.models["calibrated"], calibration=False)
    assert "aoa_vs_calibration.c" not in plain and plain["aoa_vs_sensor.c"] == \
        files["aoa_vs_sensor.c"]
    out = tmp_path / "c"
    _refused(demo.models["calibrated"], out, "the calibration needs d alpha / d ln W",
             sensitivity=False)
    assert not out.exists()


def test_monitor_and_envelope_are_part_of_the_export(faults, demo, tmp_path):
    files = render(faults.models["paper"], faults.monitor,
                   envelope={"signals": {"mach_mach": {"low": 0.18, "high": 0.22}}})
    assert {"aoa_vs_monitor.h", "aoa_vs_monitor.c"} <= set(files)
    assert "#define AOA_VS_HAS_ENVELOPE 1" in files["aoa_vs_sensor.h"]
    man = json.loads(files["aoa_vs_export.json"])
    assert man["monitor"]["file"] == "monitor.json" and man["envelope"] is True
    with pytest.raises(ModelError, match="not signals of the model"):
        render(demo.models["paper"], envelope={"signals": {"beta_deg": {"low": 0, "high": 1}}})
