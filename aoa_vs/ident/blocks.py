"""One flight reduced to its block: read it, build its regressors, factor them, drop it.

Phase (a) reduces each structure flight to the factor of ``[P_k | y_k]`` (the candidates),
phase (b) each estimation flight to the factor of ``[Omega_k | y_k]`` (eq. 17, ``Omega_k = P_k
kron ell_k``), both with :func:`.kernel.flight_block`. :func:`estimation_block` is a pure
function of the flight and a :class:`BlockSpec` (the structure and scaling from phase (a)), so
it runs wherever the flight is (a process pool, a Dask worker); the fit only combines the small
blocks (eq. 18), and memory does not grow with the number of flights.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..dataset import Flight, FlightMeta
from ..threads import blas_threads
from .candidates import Lagged, Monomial, Scaling, lagged_matrix, max_lag, monomial_matrix
from .config import FitConfig
from .flights import ArrayFlight, FlightSignals, digest, load_signals
from .kernel import NO_SCHEDULE, Schedule, flight_block
from .pooling import basis_matrix

if TYPE_CHECKING:
    import pandas as pd


@dataclass(frozen=True)
class BlockSpec:
    """What a worker needs to turn one estimation flight into its pooling block."""

    config: FitConfig
    signals: tuple[Lagged, ...]
    monos: tuple[Monomial, ...]
    scaling: Scaling
    sched_scaling: Scaling
    blas_threads: int | None = 1  # resolved where the fit started (aoa_vs.threads)


@dataclass(frozen=True)
class BlockResult:
    """One estimation flight reduced: triangular factor of ``[Omega_k | y_k]`` (eq. 17)."""

    meta: FlightMeta
    block: np.ndarray
    n_rows: int
    ymax: float  # largest |scaled target|, for the divergence bound
    digest: str  # sha256 of the flight's signals, for the model's data fingerprint


def schedule_of(scheduling: Mapping[str, int], signals: Sequence[Lagged], scaling: Scaling,
                sched_scaling: Scaling) -> Schedule:
    """The basis ``ell`` (eq. 10) as the kernel sees it: a scheduling signal that is also a
    regressor at lag 0 is an exact affine function of that lagged signal."""
    index = {s: j for j, s in enumerate(signals)}
    affine = []
    for name in scheduling:
        j = index.get((name, 0))
        if j is None or name not in scaling.scale:
            affine.append(None)
            continue
        # phi_j = (x - c) / s, z = (x - c') / s'  =>  z = (s / s') phi_j + (c - c') / s'
        c, s = scaling.center[name], scaling.scale[name]
        c2, s2 = sched_scaling.center[name], sched_scaling.scale[name]
        affine.append((j, s / s2, (c - c2) / s2))
    return Schedule(tuple(scheduling.values()), tuple(affine))


def scaled_signals(arrays: Mapping[str, np.ndarray], names: Sequence[str], scaling: Scaling
                   ) -> dict[str, np.ndarray]:
    return {n: scaling.apply(n, arrays[n]) for n in names}


def candidate_block(scaled: Mapping[str, np.ndarray], target: str, signals: Sequence[Lagged],
                    monos: Sequence[Monomial], lag: int) -> tuple[np.ndarray, np.ndarray]:
    """Phase (a) work of one flight: the candidate matrix ``P_k`` and the factor of
    ``[P_k | y_k]``."""
    phi = lagged_matrix(scaled, signals, lag)
    p = monomial_matrix(phi, monos)
    ones = np.ones((len(p), 1))
    return p, flight_block(phi, p, monos, ones, NO_SCHEDULE, scaled[target][lag:],
                           lag_pairs=lag_pairs(signals))


def lag_pairs(signals: Sequence[Lagged]) -> tuple[tuple[int, int], ...]:
    """``(j, i)`` for every lagged signal ``j`` that is the lag after ``i`` of one signal."""
    index = {s: k for k, s in enumerate(signals)}
    return tuple((j, index[(name, k - 1)]) for j, (name, k) in enumerate(signals)
                 if (name, k - 1) in index)


def pooled_block(sig: FlightSignals, spec: BlockSpec, lag: int) -> np.ndarray:
    """Phase (b) work of one flight: the factor of ``[Omega_k | y_k]`` (eqs. 8, 17)."""
    cfg = spec.config
    s = scaled_signals(sig.arrays, [cfg.target, *cfg.inputs], spec.scaling)
    z = {n: spec.sched_scaling.apply(n, sig.arrays[n][lag:]) for n in cfg.scheduling}
    phi = lagged_matrix(s, spec.signals, lag)
    p = monomial_matrix(phi, spec.monos)
    ell = basis_matrix(z, cfg.scheduling, len(p))
    schedule = schedule_of(cfg.scheduling, spec.signals, spec.scaling, spec.sched_scaling)
    free = np.column_stack([z[n] for n in cfg.scheduling]) if cfg.scheduling else None
    return flight_block(phi, p, spec.monos, ell, schedule, s[cfg.target][lag:], free)


def estimation_block(flight: Flight | ArrayFlight | pd.DataFrame | str | Path, spec: BlockSpec
                     ) -> BlockResult:
    """Phase (b) work of one flight (a pure function of the flight: runs anywhere)."""
    cfg = spec.config
    lag = max_lag(spec.signals)
    with blas_threads(spec.blas_threads):
        sig = load_signals(flight, cfg, lag)
        block = pooled_block(sig, spec, lag)
    y = spec.scaling.apply(cfg.target, sig.arrays[cfg.target])
    return BlockResult(sig.meta, block, len(y) - lag, float(np.abs(y).max()),
                       digest(sig.flight_id, sig.arrays, cfg.signal_names))
