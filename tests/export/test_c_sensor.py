"""The exported C sensor, compiled with the system compiler, against the Python runtime."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from aoa_vs.export import export
from aoa_vs.runtime import OnboardSensor

from .cbuild import CC, build, needs_cc, python_output, run_check

pytestmark = needs_cc


@pytest.fixture(scope="module")
def builds(demo, tmp_path_factory):
    root = tmp_path_factory.mktemp("c-sensor")
    out = {}
    for name, path in demo.models.items():
        folder = root / name
        export(path, folder)
        out[name] = (build(folder), build(folder, single=True), folder)
    return out


@pytest.mark.parametrize("name", ["paper", "feedback", "table1"])
def test_c_double_and_float_match_python_on_validation_flights(demo, builds, name):
    exe, exe_float, _ = builds[name]
    onboard = OnboardSensor.from_files(demo.models[name])
    worst = {"double": 0.0, "float": 0.0, "d_double": 0.0, "d_float": 0.0}
    for f in demo.flights("validation"):
        py = python_output(onboard, f.data)
        ok = py["sensor_status"] == "ok"
        assert ok.sum() == len(f) - onboard.sensor.spec.max_lag
        for kind, e in (("double", exe), ("float", exe_float)):
            c = run_check(e, f.data)
            assert list(c.columns) == list(py.columns)
            assert (c["sensor_status"] == py["sensor_status"]).all()
            np.testing.assert_array_equal(c["time_s"], py["time_s"])
            assert c["alpha_vs_deg"][~ok].isna().all()
            worst[kind] = max(worst[kind], float(np.abs(c["alpha_vs_deg"] - py["alpha_vs_deg"])
                                                 [ok].max()))
            if "dalpha_vs_dlnw_deg" in py:
                d = np.abs(c["dalpha_vs_dlnw_deg"] - py["dalpha_vs_dlnw_deg"])[ok].max()
                worst["d_" + kind] = max(worst["d_" + kind], float(d))
    print(f"\nC vs Python, {name}: " + ", ".join(f"{k} {v:.3g}" for k, v in worst.items()))
    assert worst["double"] <= 1e-9 and worst["float"] <= 1e-3, worst
    assert worst["d_double"] <= 1e-9 and worst["d_float"] <= 1e-2, worst


def test_the_documented_build_command_works(builds):
    folder = builds["paper"][2]
    r = subprocess.run(f"{CC} -std=c99 -O2 *.c -lm -o aoa_vs_check_doc", shell=True, cwd=folder,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (folder / "aoa_vs_check_doc").is_file()


def test_missing_column_and_bad_lines_are_one_line_errors(demo, builds):
    exe = builds["paper"][0]
    f = demo.flights("validation")[0].data.iloc[:30]

    def run(text):
        return subprocess.run([str(exe)], input=text, capture_output=True, text=True)

    r = run(f.drop(columns=["qbar_psf"]).to_csv(index=False))
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        "aoa_vs_check: input lacks the model's column(s) qbar_psf"]
    text = f.to_csv(index=False).splitlines()
    r = run("\n".join(text[:5] + ["1.0,2.0"] + text[5:]) + "\n")
    assert r.returncode == 2 and "stdin line 6: not as many fields" in r.stderr
    r = run("alpha_true_deg,time_s\n1,2\n")
    assert r.returncode == 2 and "time_s first" in r.stderr


def test_generated_code_carries_the_model_identity_and_is_reproducible(demo, builds, tmp_path):
    import json

    folder = builds["paper"][2]
    doc = json.loads(demo.models["paper"].read_text())
    header = (folder / "aoa_vs_sensor.h").read_text()
    assert f'#define AOA_VS_MODEL_FINGERPRINT "{doc["data_fingerprint"]}"' in header
    assert "#define AOA_VS_MODEL_SCHEMA_VERSION 1" in header
    assert "#define AOA_VS_IN_GROSS_WEIGHT_FMS_LBS 0" in header
    again = tmp_path / "again"
    export(demo.models["paper"], again)
    for name in ("aoa_vs_sensor.h", "aoa_vs_sensor.c", "aoa_vs_check.c", "aoa_vs_export.json"):
        assert (again / name).read_bytes() == (folder / name).read_bytes(), name
    # no heap, no mutable file-scope state in the sensor
    src = (folder / "aoa_vs_sensor.c").read_text()
    assert "malloc" not in src and "static aoa_vs_real" not in src
    assert all(ln.startswith(("static const", "#")) for ln in src.splitlines()
               if ln.startswith("static ") and "(" not in ln)


def test_envelope_flag_in_c_is_the_pythons(demo, tmp_path):
    from aoa_vs.assess.envelope import envelope_of
    from aoa_vs.ident import load_model

    env = envelope_of(load_model(demo.models["paper"]), demo.flights("estimation")[:2]).to_dict()
    folder = tmp_path / "env"
    export(demo.models["paper"], folder, envelope=env)
    exe = build(folder)
    onboard = OnboardSensor.from_files(demo.models["paper"], envelope=env)
    seen = set()
    for f in demo.flights("validation"):
        py, c = python_output(onboard, f.data), run_check(exe, f.data)
        np.testing.assert_array_equal(c["envelope_outside_bool"], py["envelope_outside_bool"])
        seen |= set(py["envelope_outside_bool"])
    assert seen == {0, 1}
