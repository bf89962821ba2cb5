"""Shipped files by name, user aircraft folders, and the wheel's package list."""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

import pytest
from click.testing import CliRunner

from aoa_vs.cli import cli
from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.airframe import find_airframe, known_airframes
from aoa_vs.resources import (
    AIRCRAFT_PATH_ENV,
    aircraft_dirs,
    fit_config_path,
    mapping_path,
    scenario_path,
    shipped_dir,
    shipped_names,
)

REPO = Path(__file__).resolve().parents[1]


def test_shipped_names_resolve_to_the_repository_files():
    assert scenario_path("landing") == shipped_dir("scenarios") / "landing.toml"
    assert scenario_path("landing").read_bytes() == (REPO / "scenarios/landing.toml").read_bytes()
    assert fit_config_path("paper").name == "fit-paper.toml"
    assert mapping_path("attas").name == "attas.toml"
    assert "landing" in shipped_names("scenarios") and "fit-paper" not in shipped_names("scenarios")
    assert "paper" in shipped_names("fit")


def test_paths_pass_through_and_unknown_names_list_the_known(tmp_path):
    own = tmp_path / "mine.toml"
    assert scenario_path(own) == own                      # a suffix: a path, even if absent
    assert scenario_path("sub/landing") == Path("sub/landing")
    with pytest.raises(ConfigError, match=r"unknown scenario 'landingx'.*\blanding\b.*takeoff"):
        scenario_path("landingx")
    with pytest.raises(ConfigError, match=r"unknown fit configuration 'nope'.*\bpaper\b"):
        fit_config_path("nope")
    with pytest.raises(ConfigError, match=r"unknown mapping 'nope'.*\battas\b"):
        mapping_path("nope")


def _own_aircraft(folder: Path, name: str) -> Path:
    """A copy of the rj90 under another name: description + JSBSim model folder."""
    folder.mkdir()
    src = shipped_dir("aircraft")
    shutil.copytree(src / "rj90", folder / "rj90")
    text = (src / "rj90.toml").read_text().replace('name = "rj90"', f'name = "{name}"')
    (folder / f"{name}.toml").write_text(text)
    return folder


def test_user_aircraft_folders_come_first(tmp_path, monkeypatch):
    mine = _own_aircraft(tmp_path / "mine", "myjet")
    monkeypatch.delenv(AIRCRAFT_PATH_ENV, raising=False)
    assert "myjet" not in known_airframes()
    assert aircraft_dirs([mine])[0] == mine
    assert find_airframe("myjet", aircraft_dirs([mine])) == mine / "myjet.toml"
    monkeypatch.setenv(AIRCRAFT_PATH_ENV, str(mine))
    assert "myjet" in known_airframes() and "rj90" in known_airframes()
    with pytest.raises(ConfigError, match="not a directory"):
        aircraft_dirs([tmp_path / "absent"])


def test_generate_flies_a_user_aircraft_given_by_option(tmp_path, monkeypatch):
    monkeypatch.delenv(AIRCRAFT_PATH_ENV, raising=False)
    mine = _own_aircraft(tmp_path / "mine", "myjet")
    scen = tmp_path / "s.toml"
    scen.write_text('aircraft = "myjet"\nregime = "landing"\nseed = 5\n'
                    "[splits.validation]\nflights = 1\nduration_s = 2.0\n"
                    '[conditions]\nkcas = [125.0, 130.0]\n[turbulence]\nlevel = "light"\n')
    run = CliRunner().invoke(cli, ["generate", str(scen), "--out", str(tmp_path / "d"),
                                   "--jobs", "1", "--aircraft-dir", str(mine)])
    assert run.exit_code == 0, run.output
    assert len(list((tmp_path / "d").rglob("*.parquet"))) == 2  # the flight + the manifest
    run = CliRunner().invoke(cli, ["generate", str(scen), "--out", str(tmp_path / "e")])
    assert run.exit_code != 0 and "unknown aircraft 'myjet'" in str(run.exception)


def test_the_wheel_lists_every_subpackage_and_aircraft_folder():
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    on_disk = {".".join(p.parent.relative_to(REPO).parts)
               for p in (REPO / "aoa_vs").rglob("__init__.py")}
    assert on_disk <= listed, f"add to pyproject.toml packages: {sorted(on_disk - listed)}"
    for folder in {p.parent for p in (REPO / "aircraft").rglob("*.xml")}:
        pkg = ".".join(("aoa_vs", "shipped", *folder.relative_to(REPO).parts))
        assert pkg in listed, f"aircraft folder {folder} is not shipped: add {pkg}"
        assert "*.xml" in cfg["package-data"][pkg]


def test_a_folder_of_the_same_name_does_not_hide_a_shipped_file(tmp_path, monkeypatch):
    (tmp_path / "citation").mkdir()  # a delivery folder named like the shipped mapping
    (tmp_path / "landing").mkdir()
    monkeypatch.chdir(tmp_path)
    assert mapping_path("citation") == shipped_dir("mappings") / "citation.toml"
    assert scenario_path("landing") == shipped_dir("scenarios") / "landing.toml"
