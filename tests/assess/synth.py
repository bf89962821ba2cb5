"""Synthetic flights with known answers, and a stand-in model with a known error.

The flights are built so that the kinematic estimate atan(ax/az) and the lift equation
alpha = A + B W Nz / qbar are both exact on the noise-free signals; the stand-in model reads
atan(ax/az) plus a known offset, so every metric of the report has a known value.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from aoa_vs.dataset import FlightMeta, flight_path, write_flight

RATE_HZ = 50.0
LIFT_A_DEG = -2.0
LIFT_B = 0.006  # deg per (lbs / psf)
TAS_PER_SQRT_QBAR = 17.19  # kt / sqrt(psf) at sea level


def flight_frame(n: int, seed: int, weight_lbs: float, noise_g: float = 0.0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    ph = rng.uniform(0, 2 * np.pi, 4)
    alpha = 5.0 + 2.5 * np.sin(0.4 * t + ph[0]) + 0.8 * np.sin(1.7 * t + ph[1])
    az = 1.0 + 0.15 * np.sin(0.9 * t + ph[2])
    ax = az * np.tan(np.radians(alpha))
    qbar = LIFT_B * weight_lbs * az / (alpha - LIFT_A_DEG)
    tas = TAS_PER_SQRT_QBAR * np.sqrt(qbar)
    df = pd.DataFrame(
        {
            "time_s": t,
            "alpha_true_deg": alpha,
            "alpha_vane_deg": alpha + 0.05 * rng.standard_normal(n),
            "az_g": az + noise_g * rng.standard_normal(n),
            "ax_g": ax + noise_g * rng.standard_normal(n),
            "qbar_psf": qbar,
            "tas_kt": tas,
            "elevator_deg": -2.0 + 0.5 * np.sin(0.7 * t + ph[3]),
            "stabilizer_deg": np.full(n, -1.0),
            "theta_deg": alpha + 1.0,
            "az_true_g": az,
            "ax_true_g": ax,
            "qbar_true_psf": qbar,
            "gross_weight_lbs": np.full(n, weight_lbs),
        }
    )
    return df


def write_dataset(
    root: Path,
    regimes=("landing",),
    counts=None,
    n: int = 400,
    noise_g: float = 0.0,
    seed0: int = 0,
) -> Path:
    """Write a small dataset (default 2 structure, 3 estimation, 3 validation flights)."""
    counts = counts or {"structure": 2, "estimation": 3, "validation": 3}
    k = seed0
    for regime in regimes:
        for split, m in counts.items():
            for i in range(m):
                k += 1
                fid = f"{regime[:1]}{split[:3]}{i:03d}"
                w = 70000.0 + 2000.0 * i
                meta = FlightMeta(
                    flight_id=fid, regime=regime, split=split, sample_rate_hz=RATE_HZ,
                    aircraft="synthetic", seed=k,
                    conditions={"gross_weight_lbs": w, "kcas": 130.0 + i, "altitude_ft": 1500.0},
                )
                write_flight(flight_path(root, regime, split, fid),
                             flight_frame(n, k, w, noise_g), meta)
    return root


class StandInModel:
    """Minimal object with the FP-NARX model's simulate contract: atan(ax/az) + offset.

    It uses ``ax_g[t-1]`` and ``az_g[t]`` so its ``max_lag_`` is 1, like the paper's model;
    on the synthetic flights (slowly varying AoA) its error is -offset plus a tiny lag term.
    """

    def __init__(self, regime: str, offset_deg: float, training_flights=(), lag: int = 0):
        self.regime_ = regime
        self.offset_deg = offset_deg
        self.target_ = "alpha_vane_deg"
        self.max_lag_ = 1
        self.lag = lag
        self.required_columns_ = ("ax_g", "az_g", "qbar_psf")
        self.required_signals_ = self.required_columns_
        self.training_flights_ = list(training_flights)
        # the flights it was "trained" on, by the split in their id (write_dataset's names)
        self.structure_flights_ = [i for i in training_flights if i[1:4] == "str"]
        self.estimation_flights_ = [i for i in training_flights if i[1:4] != "str"]
        self.sample_rate_hz_ = RATE_HZ
        self.terms_ = ["atan(ax_g/az_g)"]
        self.n_parameters_ = 1
        self.config_ = None  # not refittable: no identified baselines

    def simulate(self, flight) -> np.ndarray:
        d = flight.data if hasattr(flight, "data") else flight
        ax = d["ax_g"].to_numpy(float)
        az = d["az_g"].to_numpy(float)
        k = self.max_lag_
        a = ax[k - self.lag : len(ax) - self.lag]
        return np.degrees(np.arctan2(a, az[k:])) + self.offset_deg
