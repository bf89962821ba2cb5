"""Phase (b) work of one estimation flight: read it, reduce it to its pooling block, drop it.

A pure function of the flight and a :class:`BlockSpec` (the structure and scaling from phase
(a)), so it runs wherever the flight is (a process pool, a Dask worker); the fit only combines
the small triangular blocks (eq. 18), and memory does not grow with the number of flights.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..dataset import Flight, FlightMeta
from .candidates import Lagged, Monomial, Scaling, lagged_matrix, max_lag, monomial_matrix
from .config import FitConfig
from .flights import as_flights, digest, flight_series
from .pooling import basis_matrix, pooled_block


@dataclass(frozen=True)
class BlockSpec:
    """What a worker needs to turn one estimation flight into its pooling block."""

    config: FitConfig
    signals: tuple[Lagged, ...]
    monos: tuple[Monomial, ...]
    scaling: Scaling
    sched_scaling: Scaling


@dataclass(frozen=True)
class BlockResult:
    """One estimation flight reduced: triangular factor of ``[Omega_k | y_k]`` (eq. 17)."""

    meta: FlightMeta
    block: np.ndarray
    n_rows: int
    ymax: float  # largest |scaled target|, for the divergence bound
    digest: str  # sha256 of the flight's signals, for the model's data fingerprint


def estimation_block(flight: Flight | pd.DataFrame | str | Path, spec: BlockSpec
                     ) -> BlockResult:
    """Phase (b) work of one flight (a pure function of the flight: runs anywhere)."""
    cfg = spec.config
    f = as_flights([flight], columns=cfg.columns)[0]
    lag = max_lag(spec.signals)
    arr = flight_series(f, cfg, lag)
    s = {n: spec.scaling.apply(n, arr[n]) for n in [cfg.target, *cfg.inputs]}
    z = {n: spec.sched_scaling.apply(n, arr[n][lag:]) for n in cfg.scheduling}
    p = monomial_matrix(lagged_matrix(s, spec.signals, lag), spec.monos)
    ell = basis_matrix(z, cfg.scheduling, len(p))
    y = s[cfg.target]
    return BlockResult(f.meta, pooled_block(p, ell, y[lag:]), len(p),
                       float(np.abs(y).max()), digest(f.flight_id, arr, cfg.signal_names))
