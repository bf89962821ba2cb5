"""`aoa-vs export`: the folder it writes, and its one-line errors."""

from __future__ import annotations

import json

from aoa_vs.cli import main
from tests.runtime.campaigns import demo, faults  # noqa: F401  (session fixtures)


def _run(args, capsys):
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    return code, capsys.readouterr()


def test_export_writes_sensor_monitor_and_check_program(faults, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "c"
    code, printed = _run(["export", faults.models["paper"], "--monitor", faults.monitor,
                          "--out", out], capsys)
    assert code == 0, printed.err
    assert sorted(p.name for p in out.iterdir()) == [
        "aoa_vs_check.c", "aoa_vs_export.json", "aoa_vs_monitor.c", "aoa_vs_monitor.h",
        "aoa_vs_sensor.c", "aoa_vs_sensor.h"]
    assert "inputs: gross_weight_fms_lbs, az_g, qbar_psf" in printed.out
    assert "cc -std=c99 -O2 *.c -lm -o aoa_vs_check" in printed.out
    man = json.loads((out / "aoa_vs_export.json").read_text())
    assert man["model"]["data_fingerprint"].startswith("sha256:")
    assert man["weight_columns"] == ["gross_weight_fms_lbs"]


def test_bad_input_is_one_line_and_writes_nothing(demo, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "c"
    bad = tmp_path / "future.json"
    doc = json.loads(demo.models["paper"].read_text())
    doc["schema_version"] = 2
    bad.write_text(json.dumps(doc))
    for args, words in (([tmp_path / "nope.json"], "nope.json: no such model file"),
                        ([bad], "future.json: model schema version 2"),
                        ([demo.models["paper"], "--monitor", tmp_path / "m.json"],
                         "m.json: no such monitor file")):
        code, printed = _run(["export", *args, "--out", out], capsys)
        lines = printed.err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and words in lines[0], printed.err
        assert lines[0].startswith("aoa-vs: error:")
        assert not out.exists()
    out.mkdir()
    (out / "keep.txt").write_text("x")
    code, printed = _run(["export", demo.models["paper"], "--out", out], capsys)
    assert code == 2 and "holds other files (keep.txt)" in printed.err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


def test_without_sensitivity(demo, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "c"
    code, _ = _run(["export", demo.models["paper"], "--no-sensitivity", "--out", out], capsys)
    assert code == 0
    header = (out / "aoa_vs_sensor.h").read_text()
    assert "#define AOA_VS_HAS_SENSITIVITY 0" in header
    assert "dalpha_vs_dlnw_deg" not in (out / "aoa_vs_check.c").read_text()


def test_calibrated_model_exports_its_calibration(demo, tmp_path, capsys):  # noqa: F811
    out = tmp_path / "c"
    code, printed = _run(["export", demo.models["calibrated"], "--out", out], capsys)
    assert code == 0, printed.err
    assert {"aoa_vs_calibration.c", "aoa_vs_calibration.h"} <= {p.name for p in out.iterdir()}
    assert "in-flight calibration: 30 s window, reads alpha_vane_deg, q_dps, tas_kt" in \
        printed.out
    code, printed = _run(["export", demo.models["calibrated"], "--no-sensitivity", "--out",
                          tmp_path / "d"], capsys)
    assert code == 2 and "needs d alpha / d ln W" in printed.err
    assert not (tmp_path / "d").exists()
    code, _ = _run(["export", demo.models["calibrated"], "--no-calibration", "--out",
                    tmp_path / "e"], capsys)
    assert code == 0 and not (tmp_path / "e" / "aoa_vs_calibration.c").exists()
