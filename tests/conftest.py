"""Shared fixtures: small synthetic flights that satisfy the dataset contract."""

from __future__ import annotations

import contextlib

import numpy as np
import pandas as pd
import pytest

from aoa_vs.dataset import REQUIRED_COLUMNS, FlightMeta


def make_frame(n: int = 200, rate_hz: float = 50.0, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    data = {"time_s": np.arange(n) / rate_hz}
    for col in REQUIRED_COLUMNS[1:]:
        data[col] = rng.normal(size=n)
    return pd.DataFrame(data)


def make_meta(flight_id: str = "f0000", regime: str = "landing", split: str = "estimation",
              rate_hz: float = 50.0) -> FlightMeta:
    return FlightMeta(flight_id=flight_id, regime=regime, split=split, sample_rate_hz=rate_hz,
                      aircraft="test", seed=1, conditions={"gross_weight_lbs": 80000.0})


@pytest.fixture
def frame() -> pd.DataFrame:
    return make_frame()


@pytest.fixture
def meta() -> FlightMeta:
    return make_meta()


@contextlib.contextmanager
def _in_process_cluster(n_workers: int = 2, **kwargs):
    """A Dask ``LocalCluster`` whose workers are threads of the test process.

    Those threads share this process's one BLAS pool; every task the stages send to a worker
    runs inside :func:`aoa_vs.threads.blas_threads`, whose process-wide count keeps the pool
    at one thread while any worker is inside a block, as a worker process would have it (a
    task run outside one would show, now and then, as a bytes difference in these tests).
    """
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=False,
                                  dashboard_address=None, **kwargs) as cluster:
        yield cluster


@pytest.fixture
def dask_cluster():
    """``with dask_cluster(n_workers, **LocalCluster options) as cluster:`` (skips without
    distributed)."""
    return _in_process_cluster
