"""Simpler AoA estimators the virtual sensor is compared with, fitted on the same flights.

Every estimator here follows the same small contract as the identified FP-NARX model
(:class:`aoa_vs.ident.FPNARX`): ``fit(structure_flights, estimation_flights)``, then
``simulate(flight)`` returns an array of length ``N - max_lag_`` aligned with
``flight.data.iloc[max_lag_:]``; ``required_columns_`` lists what a flight must carry.

- :class:`KinematicAoA`: no parameter, AoA = atan(Nx/Nz). In steady flight the body-x specific
  force is thrust minus drag plus lift tilted by AoA, and with thrust close to drag it is
  ``L sin(alpha)``, while the body-z one is ``L cos(alpha)``.
- :class:`LiftEquationAoA`: the classic "synthetic AoA" from the lift equation,
  ``CL = W Nz / (qbar S)`` and ``alpha = alpha_0 + CL / CL_alpha``, so AoA = a + b W Nz / qbar
  (optionally + c Mach), fitted by least squares.
- :func:`identified_baselines`: the basic NARX of phase (a) without pooling and a linear model of
  the same inputs, built by the identification stage with variants of the model's configuration.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..dataset import Flight
from ..errors import ModelError

#: Sign convention of the logs (README "Flight generation"): ``az_g`` is the normal load factor
#: (+1 g in level flight, positive up the body z axis towards the cockpit roof) and ``ax_g`` the
#: body-x specific force, positive forward. AoA positive nose-up relative to the airflow then has
#: tan(alpha) ~ ax_g / az_g.
AX_COLUMN = "ax_g"
AZ_COLUMN = "az_g"
WEIGHT_COLUMN = "gross_weight_lbs"


def _column(flight: Flight, name: str) -> np.ndarray:
    if name not in flight.data.columns:
        raise ModelError(f"{flight.source}: missing column {name!r} needed by the baseline")
    return flight.data[name].to_numpy(dtype=float)


def gross_weight(flight: Flight) -> np.ndarray:
    """Gross weight per sample (lbs): the logged column, else the drawn condition (constant)."""
    if WEIGHT_COLUMN in flight.data.columns:
        return flight.data[WEIGHT_COLUMN].to_numpy(dtype=float)
    w = flight.meta.conditions.get(WEIGHT_COLUMN)
    if w is None:
        raise ModelError(
            f"{flight.source}: no {WEIGHT_COLUMN!r} column or condition (the lift-equation "
            "baseline needs the gross weight)"
        )
    return np.full(len(flight), float(w))


def kinematic_alpha_deg(ax_g: np.ndarray, az_g: np.ndarray) -> np.ndarray:
    """AoA estimate atan(Nx/Nz) in degrees from body-axis specific forces in g.

    The principal value (|estimate| < 90 deg), so a push-over through zero g does not flip the
    estimate by 180 deg. In steady flight the specific force is minus gravity, so this reads the
    pitch attitude, i.e. AoA + flight-path angle: exact only in level flight.
    """
    ax = np.asarray(ax_g, float)
    az = np.asarray(az_g, float)
    return np.degrees(np.arctan2(ax * np.sign(az), np.abs(az)))


@dataclass
class KinematicAoA:
    """Parameter-free AoA = atan(ax_g / az_g); ``fit`` only records the flights it was given."""

    name: str = "kinematic atan(Nx/Nz)"

    def fit(self, structure_flights: Sequence[Flight], estimation_flights: Sequence[Flight]):
        self.training_flights_ = [f.flight_id for f in (*structure_flights, *estimation_flights)]
        self.max_lag_ = 0
        self.required_columns_ = (AX_COLUMN, AZ_COLUMN)
        self.n_parameters_ = 0
        return self

    def simulate(self, flight: Flight) -> np.ndarray:
        return kinematic_alpha_deg(_column(flight, AX_COLUMN), _column(flight, AZ_COLUMN))


def _lift_regressors(flight: Flight, mach_term: bool) -> np.ndarray:
    nz = _column(flight, AZ_COLUMN)
    qbar = _column(flight, "qbar_psf")
    if np.any(qbar <= 0.0):
        raise ModelError(f"{flight.source}: qbar_psf <= 0, the lift equation is undefined")
    cols = [np.ones(len(flight)), gross_weight(flight) * nz / qbar]
    if mach_term:
        cols.append(_column(flight, "mach_mach"))
    return np.column_stack(cols)


@dataclass
class LiftEquationAoA:
    """Synthetic AoA from the lift equation: alpha = a + b W Nz / qbar (+ c Mach).

    Parameters
    ----------
    target : column the coefficients are fitted to (the model's own target).
    mach_term : add a Mach term (compressibility shifts the lift slope), if logs carry Mach.
    """

    target: str = "alpha_vane_deg"
    mach_term: bool = False
    name: str = "lift equation a + b W Nz/qbar"

    def fit(self, structure_flights: Sequence[Flight], estimation_flights: Sequence[Flight]):
        flights = [*structure_flights, *estimation_flights]
        if not flights:
            raise ModelError("lift-equation baseline: no training flights")
        x = np.vstack([_lift_regressors(f, self.mach_term) for f in flights])
        y = np.concatenate([_column(f, self.target) for f in flights])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        self.coef_ = coef
        self.training_flights_ = [f.flight_id for f in flights]
        self.max_lag_ = 0
        self.required_columns_ = (AZ_COLUMN, "qbar_psf") + (("mach_mach",) * self.mach_term)
        self.n_parameters_ = int(coef.size)
        return self

    def simulate(self, flight: Flight) -> np.ndarray:
        return _lift_regressors(flight, self.mach_term) @ self.coef_


#: (key, label, FitConfig overrides) of the baselines built by the identification stage.
IDENTIFIED_VARIANTS = (
    ("narx", "basic NARX, no pooling", {"scheduling": {}}),
    ("linear", "linear, same inputs", {"scheduling": {}, "degree": 1, "selection": "all"}),
)


def model_config(model):
    """The :class:`aoa_vs.ident.FitConfig` a fitted model was built with."""
    for attr in ("config", "config_", "cfg"):
        cfg = getattr(model, attr, None)
        if cfg is not None and hasattr(cfg, "replace"):
            return cfg
    raise ModelError(f"model for regime {model.regime_!r} does not expose its FitConfig")
