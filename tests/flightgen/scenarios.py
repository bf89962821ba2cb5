"""Small scenario files for the flight-generation tests (the project aircraft rj90)."""

from __future__ import annotations

import shutil
from pathlib import Path

from aoa_vs.resources import shipped_dir

BASE = """
aircraft = "rj90"
regime = "takeoff"
seed = {seed}

[simulation]
rate_hz = 100
settle_s = 2.0

[splits.structure]
flights = {structure}
duration_s = {duration}

[splits.estimation]
flights = {estimation}
duration_s = {duration}

[conditions]
gross_weight_lbs = [68000, 78000]
kcas = [160, 180]

[turbulence]
level = "{turbulence}"
"""


def scenario_text(seed: int = 11, structure: int = 1, estimation: int = 2,
                  duration: float = 10.0, turbulence: str = "light", extra: str = "") -> str:
    return BASE.format(seed=seed, structure=structure, estimation=estimation,
                       duration=duration, turbulence=turbulence) + extra


def write_scenario(directory: Path, name: str = "tiny", **kw) -> Path:
    path = directory / f"{name}.toml"
    path.write_text(scenario_text(**kw))
    return path


def copy_rj90(folder: Path) -> Path:
    """An aircraft folder holding a copy of the rj90 (description + JSBSim model folder), to
    pass as ``aircraft_dirs`` / ``--aircraft-dir`` and edit; returns its description file."""
    src = shipped_dir("aircraft")
    folder.mkdir(parents=True)
    shutil.copytree(src / "rj90", folder / "rj90", ignore=shutil.ignore_patterns("__pycache__"))
    return Path(shutil.copy2(src / "rj90.toml", folder / "rj90.toml"))
