"""Per-flight random draws that depend on (scenario seed, split, flight index, attempt) alone.

Every flight gets its own :class:`numpy.random.SeedSequence` keyed by those four integers, and
spawns independent child streams for its conditions, turbulence, pilot programme, sensor errors
and optional sections (faults). The draws therefore do not depend on how many flights a split
has, how many jobs run, or the order in which flights finish. A rejected flight is replaced by
the next ``attempt`` of the same index.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..dataset import SPLITS
from .airframe import Regime
from .scenario import Range, Scenario

KT_TO_FPS = 1.6878098571011957

#: Stream order inside a flight's SeedSequence (append only: reordering changes every flight).
STREAMS = ("conditions", "turbulence", "pilot", "sensors", "sections")

#: JSBSim's generator treats seed 0 like seed 1 and its seed property is a C int, so derived
#: seeds are drawn from [2, 2**31 - 1).
_JSBSIM_SEED_LO = 2
_JSBSIM_SEED_HI = 2**31 - 1


def flight_seed_sequence(seed: int, split: str, index: int, attempt: int) -> np.random.SeedSequence:
    """The root entropy of one attempt at one flight."""
    return np.random.SeedSequence([seed, SPLITS.index(split), index, attempt])


def jsbsim_seed(ss: np.random.SeedSequence) -> int:
    """A JSBSim random seed derived from ``ss``, never 0 or 1 (which give the same stream)."""
    word = int(ss.generate_state(1, dtype=np.uint64)[0])
    return _JSBSIM_SEED_LO + word % (_JSBSIM_SEED_HI - _JSBSIM_SEED_LO)


@dataclass(frozen=True)
class FlightDraw:
    """Everything random about one attempt at one flight."""

    split: str
    index: int
    attempt: int
    gross_weight_lbs: float
    cg_pct_mac: float
    altitude_ft: float
    kcas: float
    isa_dev_degc: float
    wind_speed_kt: float
    wind_from_deg: float
    turbulence_seed: int
    pilot_seed: int
    sensor_seed: int
    sections_seed: int

    @property
    def wind_north_fps(self) -> float:
        # "from" direction: a wind from the north (0 deg) blows towards the south.
        return -self.wind_speed_kt * KT_TO_FPS * math.cos(math.radians(self.wind_from_deg))

    @property
    def wind_east_fps(self) -> float:
        return -self.wind_speed_kt * KT_TO_FPS * math.sin(math.radians(self.wind_from_deg))

    def conditions(self) -> dict[str, Any]:
        """The drawn conditions with units in the key names (for metadata and manifest)."""
        return {
            "gross_weight_lbs": self.gross_weight_lbs,
            "cg_pct_mac": self.cg_pct_mac,
            "altitude_ft": self.altitude_ft,
            "kcas_kt": self.kcas,
            "isa_dev_degc": self.isa_dev_degc,
            "wind_speed_kt": self.wind_speed_kt,
            "wind_from_deg": self.wind_from_deg,
            "wind_north_fps": self.wind_north_fps,
            "wind_east_fps": self.wind_east_fps,
        }

    def seeds(self) -> dict[str, int]:
        return {"turbulence": self.turbulence_seed, "pilot": self.pilot_seed,
                "sensors": self.sensor_seed, "sections": self.sections_seed}


def condition_ranges(scenario: Scenario, regime: Regime) -> dict[str, Range]:
    """The draw range of each condition: the scenario's, else the aircraft regime's."""
    c = scenario.conditions

    def pick(own: Range | None, reg: Any) -> Range:
        return own if own is not None else (reg.lo, reg.hi)

    return {
        "gross_weight_lbs": pick(c.gross_weight_lbs, regime.gross_weight_lbs),
        "cg_pct_mac": pick(c.cg_pct_mac, regime.cg_pct_mac),
        "altitude_ft": pick(c.altitude_ft, regime.altitude_ft),
        "kcas": pick(c.kcas, regime.kcas),
        "isa_dev_degc": c.isa_dev_degc,
        "wind_speed_kt": c.wind_speed_kt,
        "wind_from_deg": c.wind_from_deg,
    }


def draw_flight(scenario: Scenario, regime: Regime, split: str, index: int,
                attempt: int = 0) -> FlightDraw:
    """Draw one attempt at flight ``index`` of ``split`` (uniform within each range)."""
    root = flight_seed_sequence(scenario.seed, split, index, attempt)
    children = dict(zip(STREAMS, root.spawn(len(STREAMS)), strict=True))
    rng = np.random.default_rng(children["conditions"])
    ranges = condition_ranges(scenario, regime)
    # One uniform per condition in a fixed order, so adding a range never shifts the others.
    u = rng.random(len(ranges))
    vals = {k: lo + ui * (hi - lo) for ui, (k, (lo, hi)) in zip(u, ranges.items(), strict=True)}
    return FlightDraw(
        split=split, index=index, attempt=attempt,
        **{k: float(v) for k, v in vals.items()},
        turbulence_seed=jsbsim_seed(children["turbulence"]),
        pilot_seed=int(children["pilot"].generate_state(1, dtype=np.uint64)[0]),
        sensor_seed=int(children["sensors"].generate_state(1, dtype=np.uint64)[0]),
        sections_seed=int(children["sections"].generate_state(1, dtype=np.uint64)[0]),
    )
