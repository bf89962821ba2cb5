"""Flights as the identification code takes them: Flight objects, DataFrames, file paths or
:class:`ArrayFlight` (some columns of a flight file as arrays).

Inside a fit a flight is a :class:`FlightSignals`: its metadata and the float64 signals the
fit configuration needs. Flight files are read column-selectively into arrays
(:func:`aoa_vs.dataset.read_columns`), so fitting from a dataset never builds a DataFrame (nor
imports pandas); an :class:`ArrayFlight` serves the same way wherever a Flight does (fit,
simulation, the calibration's learning). Also the data digest shared by the fit (structure
flights) and the per-flight pooling reduction (:mod:`.blocks`, possibly on another process).
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np

from ..dataset import ArrayFlight, Flight, FlightMeta, flight_table, read_flight
from ..errors import DataError, ModelError
from .candidates import signal_arrays
from .config import FitConfig

if TYPE_CHECKING:
    import pandas as pd

FlightLike: TypeAlias = "Flight | pd.DataFrame | ArrayFlight"


@dataclass(frozen=True)
class FlightSignals:
    """One flight inside a fit: metadata, what errors name, and the configuration's signals."""

    meta: FlightMeta
    source: str
    arrays: dict[str, np.ndarray]

    @property
    def flight_id(self) -> str:
        return self.meta.flight_id


def is_frame(obj: Any) -> bool:
    """A pandas DataFrame? (Without importing pandas: nobody made one if it is not loaded.)"""
    pd = sys.modules.get("pandas")
    return pd is not None and isinstance(obj, pd.DataFrame)


def as_item(f: FlightLike | str | Path, i: int) -> Flight | ArrayFlight | str | Path:
    """Estimation items: paths stay paths (read where they are reduced), frames get a meta."""
    if isinstance(f, str | Path | ArrayFlight):
        return f
    return as_flights([f], index0=i)[0]


def load_signals(item: Flight | ArrayFlight | pd.DataFrame | str | Path, cfg: FitConfig,
                 lag: int, index: int = 0) -> FlightSignals:
    """The configuration's signals of one flight (a file is read for its columns only)."""
    if isinstance(item, str | Path):
        item = ArrayFlight.read(item, cfg.columns)
    f = item if isinstance(item, ArrayFlight) else as_flights([item], index0=index)[0]
    table, _ = flight_table(f)
    meta, source = f.meta, f.source
    arrays = signal_arrays(table, cfg.signal_names, source, DataError, cfg.derived)
    n = len(arrays[cfg.target])
    if n <= lag + 1:
        raise DataError(f"{source}: {n} samples, the model lags need more than {lag + 1}")
    return FlightSignals(meta, source, arrays)


def as_flights(flights: Sequence[FlightLike | str | Path], rate: float | None = None,
               columns: Sequence[str] | None = None, index0: int = 0
               ) -> list[Flight | ArrayFlight]:
    """Flights from Flight objects, DataFrames, ArrayFlights or flight-file paths (reading
    ``columns``); checks the sample rate against ``rate``."""
    out: list[Flight | ArrayFlight] = []
    for i, f in enumerate(flights, start=index0):
        if isinstance(f, str | Path):
            f = read_flight(f, columns)
        if isinstance(f, ArrayFlight):
            pass
        elif is_frame(f):
            hz = rate_of(f)
            meta = FlightMeta(flight_id=f"frame{i}", regime="unknown", split="unknown",
                              sample_rate_hz=hz if hz is not None else (rate or 0.0),
                              aircraft="unknown")
            f = Flight(data=f, meta=meta)
        elif not isinstance(f, Flight):
            raise DataError(f"expected a Flight or a DataFrame, got {type(f).__name__}")
        if rate is not None and f.meta.sample_rate_hz and \
                abs(float(f.meta.sample_rate_hz) - rate) > 1e-9 * rate:
            raise ModelError(f"{f.source}: sampled at {f.meta.sample_rate_hz:g} Hz, the model "
                             f"was fitted at {rate:g} Hz (lags are in samples); resample first")
        out.append(f)
    return out


def rate_of(df: pd.DataFrame) -> float | None:
    if "time_s" not in df.columns or len(df) < 2:
        return None
    dt = float(np.median(np.diff(df["time_s"].to_numpy(dtype=float))))
    return 1.0 / dt if dt > 0 else None


def digest(fid: str, arr: dict[str, np.ndarray], cols: Sequence[str]) -> str:
    """sha256 of one flight's id and signals (combined over flights into the fingerprint)."""
    h = hashlib.sha256(fid.encode())
    for c in cols:
        h.update(c.encode())
        h.update(np.ascontiguousarray(arr[c], dtype="<f8").tobytes())
    return h.hexdigest()
