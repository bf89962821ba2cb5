"""Shared fixtures: small synthetic flights that satisfy the dataset contract."""

from __future__ import annotations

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
