from __future__ import annotations

import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import list_flight_files, read_manifest
from tests.flightgen.scenarios import write_scenario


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


def test_dask_executor_gives_the_same_bytes(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    scen = write_scenario(tmp_path, structure=1, estimation=1, duration=3.0)
    main(["generate", str(scen), "--out", str(tmp_path / "local"), "--jobs", "1"])
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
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
