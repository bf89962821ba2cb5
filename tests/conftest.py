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

    Those threads share this process's one BLAS pool. The limited blocks of
    :mod:`aoa_vs.threads` keep it at one thread while any worker is inside one, but some
    tasks of ``validate`` run outside any block (an airframe's in-flight calibration,
    ``aoa_vs.assess.calibrated.calibrate_airframe``; a figure, ``render_figure``): on a
    worker thread their pool would have one thread or the test process's several depending
    on whether the other worker is inside a block at that moment. So the one-thread setting
    is put in force for the whole cluster, and a bytes comparison does not depend on timing.
    """
    distributed = pytest.importorskip("distributed")
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"), distributed.LocalCluster(
            n_workers=n_workers, threads_per_worker=1, processes=False,
            dashboard_address=None, **kwargs) as cluster:
        yield cluster


@pytest.fixture
def dask_cluster():
    """``with dask_cluster(n_workers, **LocalCluster options) as cluster:`` (skips without
    distributed)."""
    return _in_process_cluster
