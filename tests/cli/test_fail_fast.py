"""Bad input in one flight of a dataset fails before any work: at most 5 lines, naming the file.

For each command that reads a dataset, one flight (the last one it would reach) is made corrupt,
column-less, NaN-holding or of another sample rate. The command must exit non-zero, print at
most 5 lines whose last names that file, write nothing, and never have simulated a model.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from aoa_vs.cli import main
from aoa_vs.dataset import list_flight_files, read_flight, write_flight
from aoa_vs.ident.model import FPNARX

SCENARIO = """
aircraft = "rj90"
regime = "landing"
seed = 77
[splits.structure]
flights = 2
duration_s = 8.0
[splits.estimation]
flights = 3
duration_s = 8.0
[splits.validation]
flights = 12
duration_s = 4.0
[conditions]
kcas = [125.0, 135.0]
[turbulence]
level = "light"
"""


def _run(argv: list[str], capsys) -> tuple[int, list[str]]:
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    return int(exc.value.code), [line for line in err.splitlines() if line.strip()]


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    base = tmp_path_factory.mktemp("failfast")
    (base / "s.toml").write_text(SCENARIO)
    for argv in (["generate", str(base / "s.toml"), "--out", str(base / "data"), "--jobs", "1",
                  "--quiet"],
                 ["fit", str(base / "data"), "--out", str(base / "m.json"), "--config", "paper",
                  "--quiet"]):
        try:
            main(argv)
        except SystemExit as exc:
            assert exc.code in (0, None), argv
    return base


def _table(path: Path) -> pa.Table:
    return pq.read_table(path)


def corrupt(path: Path) -> None:
    path.write_bytes(b"PAR1 this is not a parquet file")


def drop_column(path: Path) -> None:
    t = _table(path)
    pq.write_table(t.drop(["qbar_psf"]), path)


def put_nan(path: Path) -> None:
    t = _table(path)
    col = t.column("az_g").to_numpy().copy()
    col[len(col) // 2] = np.nan
    pq.write_table(t.set_column(t.schema.get_field_index("az_g"), "az_g", pa.array(col)), path)


def other_rate(path: Path) -> None:
    f = read_flight(path)
    data = f.data.iloc[::2].reset_index(drop=True)
    data["time_s"] = np.arange(len(data)) / 25.0
    from dataclasses import replace

    write_flight(path, data, replace(f.meta, sample_rate_hz=25.0))


BREAK = {"corrupt": (corrupt, "Parquet"),
         "missing column": (drop_column, "missing column.*qbar_psf"),
         "NaN": (put_nan, "az_g.*NaN"),
         "sample rate": (other_rate, "25 Hz")}


@pytest.fixture
def no_work(monkeypatch):
    """Record (and refuse) any simulation or structure selection: the work a check precedes."""
    calls: list[str] = []

    def forbidden(self, *a, **k):
        calls.append("work")
        raise AssertionError("work started before the inputs were checked")

    for name in ("simulate", "simulate_many", "_select_structure"):
        monkeypatch.setattr(FPNARX, name, forbidden)
    return calls


#: command -> (the split whose last flight is broken, extra arguments)
COMMANDS = {
    "validate": ("validation", lambda c, d, o: ["validate", str(c / "m.json"), str(d)]),
    "monitor": ("validation", lambda c, d, o: ["monitor", str(c / "m.json"), str(d)]),
    "fit": ("estimation", lambda c, d, o: ["fit", str(d), "--config", "paper"]),
}


@pytest.mark.parametrize("kind", list(BREAK))
@pytest.mark.parametrize("command", list(COMMANDS))
def test_one_bad_flight_fails_before_any_work(campaign, tmp_path, capsys, no_work, command,
                                              kind):
    data = tmp_path / "data"
    shutil.copytree(campaign / "data", data)
    split, args = COMMANDS[command]
    victim = list_flight_files(data, "landing", split)[-1]
    breaker, message = BREAK[kind]
    breaker(victim)
    out = tmp_path / "out"
    code, lines = _run([*args(campaign, data, out), "--out", str(out), "--quiet"], capsys)
    assert code != 0
    assert 1 <= len(lines) <= 5, lines
    assert victim.name in lines[-1] and re.search(message, lines[-1]), lines
    assert not out.exists() and not no_work
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out")]


def test_generate_checks_every_scenario_before_flying(tmp_path, capsys):
    good, bad = tmp_path / "good.toml", tmp_path / "bad.toml"
    good.write_text(SCENARIO)
    bad.write_text(SCENARIO.replace('regime = "landing"', 'regime = "takeoff"')
                   .replace("[turbulence]", "[turbulence]\nlevle = 2"))
    out = tmp_path / "out"
    code, lines = _run(["generate", str(good), str(bad), "--out", str(out), "--quiet"], capsys)
    assert code != 0 and 1 <= len(lines) <= 5
    assert "bad.toml" in lines[-1] and "levle" in lines[-1], lines
    assert not out.exists()
