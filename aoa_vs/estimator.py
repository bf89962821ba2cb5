"""The model contract: what every AoA estimator and every fitted virtual sensor provides.

The assessment, the monitor and the runtime take models through these protocols, never by
probing attributes: :class:`aoa_vs.ident.FPNARX` satisfies :class:`VirtualSensor`, the
baselines of :mod:`aoa_vs.assess.baselines` satisfy :class:`AoAEstimator`. Learned state has a
trailing underscore (the scikit-learn convention); a simulation of flight ``f`` returns
``len(f) - max_lag_`` samples aligned with ``f.data.iloc[max_lag_:]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

if TYPE_CHECKING:
    import numpy as np

    from .dataset import Flight
    from .ident.config import FitConfig


@runtime_checkable
class AoAEstimator(Protocol):
    """An AoA estimator fitted on (structure, estimation) flights and run on a flight."""

    max_lag_: int
    required_columns_: Sequence[str]
    training_flights_: Sequence[str]
    n_parameters_: int

    def fit(self, structure_flights: Sequence[Flight],
            estimation_flights: Sequence[Flight]) -> Any: ...

    def simulate(self, flight: Flight) -> np.ndarray: ...


@runtime_checkable
class VirtualSensor(AoAEstimator, Protocol):
    """A fitted virtual sensor of one regime, as ``validate``, ``monitor`` and the runtime
    take it.

    ``config_`` is the fit configuration it was built with; ``None`` for a sensor that cannot
    be refitted (then no identified baselines and no cross-validated monitor calibration).
    ``required_signals_`` are the signals it reads (derived ones by name), ``target_`` the
    column it reconstructs.
    """

    regime_: str
    target_: str
    sample_rate_hz_: float
    terms_: Sequence[str]
    required_signals_: Sequence[str]
    structure_flights_: Sequence[str]
    estimation_flights_: Sequence[str]
    config_: FitConfig | None
