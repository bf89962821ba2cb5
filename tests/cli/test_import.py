import numpy as np
import pytest

from aoa_vs import dataset
from aoa_vs.cli import main
from tests.ingest.flight_test_data import ATTAS, CITATION, needs
from tests.ingest.synth import (
    FOLDER_MAPPING_TOML,
    synth_log,
    write_channel_folder,
    write_csv,
    write_mapping,
    write_mat,
)


def run(argv, capsys):
    try:
        main(argv)
        code = 0
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_import_writes_the_dataset(tmp_path, capsys):
    m = write_mapping(tmp_path / "m.toml")
    a = write_csv(tmp_path / "a.csv", synth_log())
    b = write_mat(tmp_path / "b.mat", synth_log(seed=2))
    out = tmp_path / "data"
    code, stdout, _ = run(["import", str(a), str(b), "--mapping", str(m), "--out", str(out),
                           "--regime", "clean", "--split", "validation"], capsys)
    assert code == 0
    assert "a: 500 samples at 25 Hz (19.96 s, AoA 1.5 to 4.5 deg) from a.csv, written" in stdout
    assert "imported 2 flight(s) from 2 file(s)" in stdout
    assert [f.flight_id for f in dataset.load_flights(out, "clean", "validation")] == ["a", "b"]


@pytest.mark.parametrize(
    ("edit_log", "edit_mapping", "message"),
    [
        (lambda log: log["AZ"].__setitem__(3, float("nan")), None,
         "a.csv: column 'az_g' (from -AZ in m/s^2) has 1 NaN/inf"),
        (None, lambda t: t.replace('unit = "deg" }', 'unit = "deg", colour = 1 }', 1),
         "unknown key 'columns.alpha_true_deg.colour'"),
        (None, lambda t: t.replace('unit = "m/s^2" }', 'unit = "g" }', 1),
         "(m/s^2 declared as g?)"),
    ],
)
def test_bad_input_is_one_line_and_nothing_is_written(tmp_path, capsys, edit_log, edit_mapping,
                                                      message):
    log = synth_log()
    if edit_log:
        edit_log(log)
    m = write_mapping(tmp_path / "m.toml")
    if edit_mapping:
        m.write_text(edit_mapping(m.read_text()))
    src = write_csv(tmp_path / "a.csv", log)
    out = tmp_path / "data"
    code, stdout, err = run(["import", str(src), "--mapping", str(m), "--out", str(out),
                             "--regime", "clean", "--split", "estimation"], capsys)
    assert code == 2
    assert err.startswith("aoa-vs: error: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists() or dataset.list_flight_files(out) == []


def test_unknown_regime_is_a_usage_error(tmp_path, capsys):
    code, _, err = run(["import", "x.csv", "--mapping", "m.toml", "--out", str(tmp_path),
                        "--regime", "cruise", "--split", "estimation"], capsys)
    assert code == 2 and "cruise" in err


def test_dry_run_checks_and_writes_nothing(tmp_path, capsys):
    m = write_mapping(tmp_path / "m.toml")
    a = write_csv(tmp_path / "a.csv", synth_log())
    out = tmp_path / "data"
    code, stdout, _ = run(["import", str(a), "--mapping", str(m), "--out", str(out),
                           "--regime", "clean", "--split", "validation", "--dry-run"], capsys)
    assert code == 0 and "a.csv, checked" in stdout and "nothing written" in stdout
    assert not out.exists()


FOLDER_EXTRA = """
[constants]
mass_kg = "ramp mass, kg"

[select]
where = "H > 3000"
min_duration_s = 2.0
"""


def test_channel_folder_with_set_and_selection(tmp_path, capsys):
    log = synth_log()
    log["H"] = np.where(log["T"] < 5.0, 4000.0, 1000.0)
    folder = write_channel_folder(tmp_path / "flt12", log, skip=("T",))
    m = tmp_path / "m.toml"
    m.write_text(FOLDER_MAPPING_TOML.replace(
        "[columns]\n", '[columns]\nweight_lbs = { expr = "mass_kg * g0", unit = "N" }\n')
        + FOLDER_EXTRA)
    out = tmp_path / "data"
    args = ["import", str(folder), "--mapping", str(m), "--out", str(out), "--regime", "clean",
            "--split", "estimation"]
    code, stdout, err = run(args, capsys)
    assert code == 2 and err.count("\n") == 1
    assert "flt12: constant 'mass_kg' (ramp mass, kg) has no value for this log" in err
    code, stdout, err = run([*args, "--set", "mass_kg=6700"], capsys)
    assert code == 0, err
    assert "flt12: kept 5 s of 20 s (25.0%) in 1 part(s) where H > 3000" in stdout
    assert "flt12: 125 samples at 25 Hz (4.96 s" in stdout
    f = dataset.load_flights(out, "clean", "estimation")[0]
    assert f.data["weight_lbs"].iloc[0] == pytest.approx(6700 * 9.80665 / 4.4482216152605)
    for bad, message in (("mass_kg", "expected NAME=NUMBER"), ("mass_kg=heavy", "NAME=NUMBER"),
                         ("mass=1", "uses no constant 'mass'")):
        code, _, err = run([*args, "--set", bad, "--overwrite"], capsys)
        assert code == 2 and message in err and err.count("\n") == 1
    code, _, err = run([*args, "--set", "mass_kg=1", "--set", "mass_kg=2"], capsys)
    assert code == 2 and "'mass_kg' given twice" in err


def test_a_shipped_mapping_by_name(tmp_path, capsys):
    """``--mapping NAME`` is the shipped file; an unknown name lists the shipped ones."""
    src = write_csv(tmp_path / "a.csv", synth_log())
    args = [str(src), "--out", str(tmp_path / "d"), "--regime", "clean", "--split", "validation"]
    code, _, err = run(["import", *args, "--mapping", "nope"], capsys)
    assert code == 2 and err.count("\n") == 1
    assert "unknown mapping 'nope' (a file path, or one of: attas, citation)" in err
    assert not (tmp_path / "d").exists()
    # the synthetic log has none of the ATTAS channels: the shipped mapping was read
    code, _, err = run(["import", *args, "--mapping", "attas"], capsys)
    assert code != 0 and err.count("\n") == 1 and "a.csv" in err
    assert not (tmp_path / "d").exists()


@needs(ATTAS, "ATTAS")
def test_attas_by_name(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, stdout, err = run(["import", str(ATTAS / "fAttasElv1.mat"), "--mapping", "attas",
                             "--out", "d", "--regime", "clean", "--split", "validation"], capsys)
    assert code == 0, err
    assert "fAttasElv1: 626 samples at 25 Hz (25 s" in stdout


@needs(CITATION, "Citation")
def test_citation_by_name_beside_a_folder_of_that_name(tmp_path, capsys, monkeypatch):
    """Run where the delivery is (a folder named citation/): the name is still the mapping."""
    monkeypatch.chdir(CITATION.parent)
    code, stdout, err = run(["import", "citation/b23-2019", "--mapping", "citation", "--out",
                             str(tmp_path / "d"), "--regime", "clean", "--split", "validation",
                             "--dry-run"], capsys)
    assert code == 0, err
    assert "b23-2019: 37783 samples at 10 Hz" in stdout
