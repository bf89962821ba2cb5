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
- :func:`identified_variants`: the basic NARX of phase (a) without pooling and a linear model of
  the same inputs, built by the identification stage with variants of the model's configuration.
- :func:`study_configs`: the model with the exact (instead of the FMS) gross weight, and the
  paper's Table-1 configuration, both fitted on the same flights.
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
#: The FMS (measured) gross weight (``aoa_vs.flightgen.sensors``).
FMS_WEIGHT_COLUMN = "gross_weight_fms_lbs"


def _column(flight: Flight, name: str) -> np.ndarray:
    if name not in flight.data.columns:
        raise ModelError(f"{flight.source}: missing column {name!r} needed by the baseline")
    return flight.data[name].to_numpy(dtype=float)


def gross_weight(flight: Flight) -> np.ndarray:
    """Gross weight per sample (lbs) as the aircraft knows it.

    The FMS weight (``gross_weight_fms_lbs``, with its per-flight error) when the flight has it,
    so the lift-equation baselines use the same weight as the virtual sensor; else the logged
    ``gross_weight_lbs`` (flight-test data: the recorded weight); else the drawn condition.
    """
    if FMS_WEIGHT_COLUMN in flight.data.columns:
        return flight.data[FMS_WEIGHT_COLUMN].to_numpy(dtype=float)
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


def _lift_signals(flight: Flight, controls: Sequence[str], pitch_rate: bool,
                  mach_term: bool) -> list[np.ndarray]:
    nz = _column(flight, AZ_COLUMN)
    qbar = _column(flight, "qbar_psf")
    if np.any(qbar <= 0.0):
        raise ModelError(f"{flight.source}: qbar_psf <= 0, the lift equation is undefined")
    sig = [gross_weight(flight) * nz / qbar]
    sig += [_column(flight, c) for c in controls]
    if pitch_rate:
        # q c / 2V up to the constant c/2: the pitch-rate lift term CL_q q-hat.
        sig.append(_column(flight, "q_dps") / _column(flight, "tas_kt"))
    if mach_term:
        sig.append(_column(flight, "mach_mach"))
    return sig


def _lift_regressors(flight: Flight, controls: Sequence[str] = (), pitch_rate: bool = False,
                     mach_term: bool = False, lags: int = 0) -> np.ndarray:
    """Rows t = lags..N-1 of [1, s(t), s(t-1), ..., s(t-lags)] for each lift signal s."""
    n = len(flight)
    cols = [np.ones(n - lags)]
    for s in _lift_signals(flight, controls, pitch_rate, mach_term):
        cols += [s[lags - k : n - k] for k in range(lags + 1)]
    return np.column_stack(cols)


@dataclass
class LiftEquationAoA:
    """Synthetic AoA from the lift equation solved for AoA.

    ``CL = W Nz / (qbar S) = CL_0 + CL_alpha alpha + sum_c CL_c c + CL_q q c/2V`` gives
    ``alpha = a + b W Nz / qbar + sum_c k_c c + k_q q / V`` (+ a Mach term), linear in its
    coefficients, fitted by least squares. With no controls, no pitch rate and no lag it is
    the classic two-parameter synthetic AoA ``a + b W Nz / qbar``.

    Parameters
    ----------
    target : column the coefficients are fitted to (the model's own target).
    controls : surface-position columns whose lift enters (elevator, stabilizer).
    pitch_rate : add the pitch-rate lift term ``q_dps / tas_kt``.
    mach_term : add a Mach term (compressibility shifts the lift slope).
    lags : also use each signal at t-1..t-lags (compensates sensor lags, as NARX lags do).
    """

    target: str = "alpha_vane_deg"
    controls: tuple[str, ...] = ()
    pitch_rate: bool = False
    mach_term: bool = False
    lags: int = 0
    name: str = "lift equation a + b W Nz/qbar"

    def _x(self, flight: Flight) -> np.ndarray:
        if len(flight) <= self.lags:
            raise ModelError(f"{flight.source}: {len(flight)} sample(s), lift-equation "
                             f"baseline needs more than {self.lags}")
        return _lift_regressors(flight, self.controls, self.pitch_rate, self.mach_term,
                                self.lags)

    def fit(self, structure_flights: Sequence[Flight], estimation_flights: Sequence[Flight]):
        flights = [*structure_flights, *estimation_flights]
        if not flights:
            raise ModelError("lift-equation baseline: no training flights")
        x = np.vstack([self._x(f) for f in flights])
        y = np.concatenate([_column(f, self.target)[self.lags :] for f in flights])
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        self.coef_ = coef
        self.training_flights_ = [f.flight_id for f in flights]
        self.max_lag_ = self.lags
        cols = [AZ_COLUMN, "qbar_psf", *self.controls]
        cols += ["q_dps", "tas_kt"] * self.pitch_rate + ["mach_mach"] * self.mach_term
        self.required_columns_ = tuple(cols)
        self.n_parameters_ = int(coef.size)
        return self

    def simulate(self, flight: Flight) -> np.ndarray:
        return self._x(flight) @ self.coef_


#: The full lift equation: elevator and stabilizer lift, pitch-rate lift, one lag of each.
FULL_LIFT = {"controls": ("elevator_deg", "stabilizer_deg"), "pitch_rate": True, "lags": 1}


def identified_variants(model) -> tuple[tuple[str, dict], ...]:
    """(key, FitConfig overrides) of the baselines built by the identification stage.

    ``narx``: the model's own selected structure (fixed ``terms``) estimated without pooling,
    i.e. the basic NARX of phase (a); ``linear``: every degree-1 regressor of the same inputs.
    """
    narx: dict = {"scheduling": {}}
    if model.terms_:
        narx["terms"] = tuple(model.terms_)
    return (
        ("narx", narx),
        ("linear", {"scheduling": {}, "degree": 1, "selection": "all", "terms": ()}),
    )


def _uses(cfg, column: str) -> bool:
    return column in cfg.inputs or any(column in e for e in cfg.derived.values())


def study_configs(cfg) -> tuple[tuple[str, object], ...]:
    """(key, FitConfig) of the study rows fitted beside the model on the same flights.

    ``exact-weight``: the model's configuration with the FMS gross weight replaced by the true
    one (only when the model uses the FMS weight): what a perfect load sheet would give.
    ``table1``: the paper's own Table-1 configuration (the ident defaults: 7 inputs, SDC with
    22 terms, pooled on ax and TAS), fitted to the model's target so the rows compare.
    """
    from ..ident import FitConfig

    out: list[tuple[str, object]] = []
    if _uses(cfg, FMS_WEIGHT_COLUMN):
        swap = {k: e.replace(FMS_WEIGHT_COLUMN, WEIGHT_COLUMN) for k, e in cfg.derived.items()}
        inputs = tuple(WEIGHT_COLUMN if c == FMS_WEIGHT_COLUMN else c for c in cfg.inputs)
        out.append(("exact-weight", cfg.replace(derived=swap, inputs=inputs)))
    out.append(("table1", FitConfig.paper_table1(target=cfg.target)))
    return tuple(out)
