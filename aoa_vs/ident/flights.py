"""Flights as the identification code takes them: Flight objects, DataFrames or file paths.

Also the per-flight signal extraction and data digest shared by the fit (structure flights, in
memory) and the per-flight pooling reduction (:mod:`.blocks`, possibly on another process).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..dataset import Flight, FlightMeta, read_flight
from ..errors import DataError, ModelError
from .candidates import signal_arrays
from .config import FitConfig

FlightLike = Flight | pd.DataFrame


def as_item(f: FlightLike | str | Path, i: int) -> Flight | str | Path:
    """Estimation items: paths stay paths (read where they are reduced), frames get a meta."""
    if isinstance(f, str | Path):
        return f
    return as_flights([f], index0=i)[0]


def as_flights(flights: Sequence[FlightLike | str | Path], rate: float | None = None,
                columns: Sequence[str] | None = None, index0: int = 0) -> list[Flight]:
    """Flights from Flight objects, DataFrames or flight-file paths (reading ``columns``);
    checks the sample rate against ``rate``."""
    out = []
    for i, f in enumerate(flights, start=index0):
        if isinstance(f, str | Path):
            f = read_flight(f, columns)
        if isinstance(f, pd.DataFrame):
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


def flight_series(f: Flight, cfg: FitConfig, lag: int) -> dict[str, np.ndarray]:
    arr = signal_arrays(f.data, cfg.signal_names, f.source, DataError, cfg.derived)
    if len(f.data) <= lag + 1:
        raise DataError(f"{f.source}: {len(f.data)} samples, the model lags need "
                        f"more than {lag + 1}")
    return arr
