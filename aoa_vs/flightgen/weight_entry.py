"""Gross-weight entry errors: the ``[weight_entry]`` scenario table.

A wrong weight typed into the FMS (a load-sheet or zero-fuel-weight slip) is a gross error of
several per cent, on top of the ordinary 1 % error of the FMS weight
(:func:`aoa_vs.flightgen.sensors.measure_weight`). With this table a share of the flights of
the named splits gets one::

    [weight_entry]
    share = 0.3                   # probability that a flight has an entry error
    error_pct = [5.0, 15.0]       # its size, uniform in this range, either sign
    splits = ["validation"]       # splits that get entry errors (default: validation)

The entered weight is ``gross_weight_fms_lbs * (1 + e)``; ``gross_weight_lbs`` stays the
truth. Every flight of such a scenario records in its metadata (``weight_entry``) and in the
manifest ``weight_entry_error_pct`` (the drawn ``100 e``, 0 without an entry error) and
``weight_fms_error_pct`` (the whole error of the entered weight, ``100 (W_fms / W - 1)``).

The draws come from their own stream, keyed by this table's name under the flight's section
seed (itself a function of scenario seed, split, index and attempt only), and their number
never depends on the outcome: enabling the table changes nothing else of a flight, and the
faults drawn for it are the same with or without it.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..tomlfile import Table
from .sensors import FMS_WEIGHT_COLUMN, TRUE_WEIGHT_COLUMN

NAME = "weight_entry"
#: Manifest columns (metadata key -> column).
MANIFEST_COLUMNS = {"error_pct": "weight_entry_error_pct",
                    "fms_error_pct": "weight_fms_error_pct"}


@dataclass(frozen=True)
class WeightEntry:
    """Share of flights with an entry error, its size range (%, either sign), the splits."""

    share: float = 0.0
    error_pct: tuple[float, float] = (5.0, 15.0)
    splits: tuple[str, ...] = ("validation",)


def parse_weight_entry(t: Table) -> WeightEntry:
    """Validate a ``[weight_entry]`` table; :class:`ConfigError` names the file and key."""
    from ..dataset import SPLITS

    spec = WeightEntry(share=t.number("share", 0.0, lo=0.0, hi=1.0),
                       error_pct=t.range("error_pct", (5.0, 15.0), lo=0.0, hi=99.0),
                       splits=t.strings("splits", ("validation",), choices=SPLITS))
    t.done(known=("share", "error_pct", "splits"))
    if not spec.splits:
        raise t.error("splits", "expected at least one split")
    return spec


def entry_stream(section_rng: np.random.Generator) -> np.random.Generator:
    """This table's own generator, a child of the flight's section seed keyed by the name."""
    root = section_rng.bit_generator.seed_seq
    return np.random.default_rng(np.random.SeedSequence(
        root.entropy, spawn_key=(zlib.crc32(NAME.encode("utf-8")),)))


def draw_entry_error(spec: WeightEntry, rng: np.random.Generator, split: str) -> float:
    """The relative entry error ``e`` of one flight (0.0 for most): three uniforms, always."""
    u = rng.random(3)
    if split not in spec.splits or u[0] >= spec.share:
        return 0.0
    lo, hi = spec.error_pct
    size = (lo + u[1] * (hi - lo)) / 100.0
    return -size if u[2] < 0.5 else size


def apply_weight_entry(columns: dict[str, np.ndarray], spec: WeightEntry,
                       rng: np.random.Generator, split: str) -> dict[str, float]:
    """Scale the entered weight by ``1 + e``; return the metadata record (module docstring)."""
    e = draw_entry_error(spec, entry_stream(rng), split)
    fms = columns[FMS_WEIGHT_COLUMN] * (1.0 + e)
    columns[FMS_WEIGHT_COLUMN] = fms
    ratio = float(np.median(fms / columns[TRUE_WEIGHT_COLUMN]))
    return {"error_pct": 100.0 * e, "fms_error_pct": 100.0 * (ratio - 1.0)}


def manifest_columns(extra: Mapping[str, Any]) -> dict[str, Any]:
    """The ``weight_*_pct`` manifest columns of a flight (``{}`` without the table)."""
    if NAME not in extra:
        return {}
    rec = extra.get(NAME) or {}
    return {col: rec.get(key) for key, col in MANIFEST_COLUMNS.items()}
