"""Small scenario files for the flight-generation tests (the project aircraft rj90)."""

from __future__ import annotations

from pathlib import Path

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
