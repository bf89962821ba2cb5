from __future__ import annotations

import io

import pandas as pd
import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import list_flight_files, read_flight, read_manifest, read_meta
from aoa_vs.flightgen.airframe import load_airframe
from tests.flightgen.scenarios import copy_rj90, write_scenario


def test_generate_writes_dataset_and_summary(tmp_path, capsys):
    scen = write_scenario(tmp_path, structure=1, estimation=1, duration=3.0)
    out = tmp_path / "data"
    main(["generate", str(scen), "--out", str(out), "--jobs", "1"])
    captured = capsys.readouterr()
    assert "2 planned, 2 generated" in captured.out and "realtime factor" in captured.out
    assert "JSBSim" not in captured.out  # native banner silenced
    assert len(list_flight_files(out)) == 2 and len(read_manifest(out)) >= 2
    main(["generate", str(scen), "--out", str(out), "--jobs", "1"])
    assert "0 generated, 2 already present" in capsys.readouterr().out


@pytest.mark.parametrize("text, words", [
    ("aircraft = 'rj90'\nregime = 'takeoff'\nseed = 1\n[splits.structure]\nflights = 1\n"
     "duration_s = 3\nwat = 1\n", "unknown key 'splits.structure.wat'"),
    ("aircraft = 'no-such-plane'\nregime = 'takeoff'\nseed = 1\n[splits.structure]\n"
     "flights = 1\nduration_s = 3\n", "unknown aircraft"),
])
def test_bad_scenario_is_one_line_error(tmp_path, capsys, text, words):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(SystemExit) as exc:
        main(["generate", str(p), "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("aoa-vs: error:") and words in err[0]
    assert not (tmp_path / "o").exists()


def test_dask_executor_gives_the_same_bytes(tmp_path, capsys, dask_cluster):
    scen = write_scenario(tmp_path, structure=1, estimation=1, duration=3.0)
    main(["generate", str(scen), "--out", str(tmp_path / "local"), "--jobs", "1"])
    with dask_cluster(1) as cluster:
        main(["generate", str(scen), "--out", str(tmp_path / "dask"), "--dask",
              cluster.scheduler_address])
    a = {p.name: p.read_bytes() for p in list_flight_files(tmp_path / "local")}
    b = {p.name: p.read_bytes() for p in list_flight_files(tmp_path / "dask")}
    assert a == b and len(a) == 2


def test_same_bytes_whatever_the_path_to_the_scenario(tmp_path, monkeypatch, capsys):
    scen = write_scenario(tmp_path, structure=1, estimation=0, duration=3.0)
    main(["generate", str(scen), "--out", str(tmp_path / "abs"), "--jobs", "1"])
    monkeypatch.chdir(tmp_path)
    main(["generate", scen.name, "--out", "rel", "--jobs", "1"])
    a = {p.name: p.read_bytes() for p in list_flight_files(tmp_path / "abs")}
    b = {p.name: p.read_bytes() for p in list_flight_files(tmp_path / "rel")}
    assert a == b and len(a) == 1


def test_force_replaces_another_scenarios_flights_of_the_regime(tmp_path, capsys):
    first = write_scenario(tmp_path, name="first", seed=11, structure=1, estimation=0,
                           duration=3.0)
    second = write_scenario(tmp_path, name="second", seed=12, structure=1, estimation=0,
                            duration=3.0)
    out = tmp_path / "data"
    main(["generate", str(first), "--out", str(out), "--jobs", "1"])
    (old,) = list_flight_files(out)
    before = old.read_bytes()
    capsys.readouterr()
    # without --force: refused in one line naming the other scenario, nothing changed
    with pytest.raises(SystemExit) as exc:
        main(["generate", str(second), "--out", str(out), "--jobs", "1"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) <= 5 and err[-1].startswith("aoa-vs: error:"), err
    assert str(out) in err[-1] and "flights of scenario 'first'" in err[-1] and "--force" in err[-1]
    assert list_flight_files(out) == [old] and old.read_bytes() == before
    # with --force: the first scenario's flight is gone, the second's is what a clean run gives
    main(["generate", str(second), "--out", str(out), "--jobs", "1", "--force"])
    assert "1 planned, 1 generated" in capsys.readouterr().out
    (new,) = list_flight_files(out)
    assert not old.exists() and read_meta(new).scenario == "second"
    assert set(read_manifest(out)["flight_id"]) == {new.stem}
    main(["generate", str(second), "--out", str(tmp_path / "clean"), "--jobs", "1"])
    (ref,) = list_flight_files(tmp_path / "clean")
    assert new.read_bytes() == ref.read_bytes()


def test_an_edited_aircraft_is_refused_then_replaced_with_force(tmp_path, capsys):
    desc = copy_rj90(tmp_path / "aircraft")
    scen = write_scenario(tmp_path, structure=1, estimation=0, duration=3.0)
    out = tmp_path / "data"
    cmd = ["generate", str(scen), "--out", str(out), "--jobs", "1",
           "--aircraft-dir", str(desc.parent)]
    main(cmd)
    (path,) = list_flight_files(out)
    before = path.read_bytes()
    main(cmd)  # the same description: kept
    assert "0 generated, 1 already present" in capsys.readouterr().out
    desc.write_text(desc.read_text() + "# edited\n")
    with pytest.raises(SystemExit) as exc:
        main(cmd)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("aoa-vs: error:") and str(out) in err[-1], err
    assert "flights of another version of aircraft 'rj90'" in err[-1] and "--force" in err[-1]
    assert path.read_bytes() == before
    main([*cmd, "--force"])
    assert "1 planned, 1 generated" in capsys.readouterr().out
    assert read_meta(path).extra["aircraft_sha256"] == load_airframe(desc).sha256
    # only the metadata changed: the edit (a comment) does not change the flight
    assert read_flight(path).data.equals(pd.read_parquet(io.BytesIO(before)))
