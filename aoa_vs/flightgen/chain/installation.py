"""Errors fixed per airframe: drawn once per campaign from the airframe seed, not per flight.

An airframe carries its installation and calibration residuals on every flight: the inertial
unit's pitch boresight, the residual of the air-data computer's vane calibration (gain and
offset) and of its static-source position-error correction, the last two per flap setting
(the calibration tables are per configuration). They are drawn from the chain's
``airframe_seed`` (default: the scenario's seed, so one campaign is one airframe) keyed by the
quantity and the flap setting, so that a campaign's flights share them and adding a quantity
never changes another. Per-flight errors (turn-on biases, noise) stay in ``sensors.py``.

Because training and validation flights of a campaign share the airframe, a model trained on
the truth learns these residuals away; on another airframe of the type they would return.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .spec import ChainSpec


@dataclass(frozen=True)
class Installation:
    """One airframe's fixed residuals (see the module docstring)."""

    imu_pitch_deg: float = 0.0
    vane_gain: float = 0.0
    vane_offset_deg: float = 0.0
    static_position_error: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _normal(seed: int, quantity: str, flap_deg: float | None) -> float:
    key = [seed, zlib.crc32(quantity.encode("utf-8"))]
    if flap_deg is not None:
        key.append(int(round(flap_deg * 100.0)))
    return float(np.random.default_rng(key).standard_normal())


def draw_installation(spec: ChainSpec, seed: int, flap_deg: float) -> Installation:
    """The residuals of the airframe ``seed`` in the flap setting ``flap_deg``."""
    return Installation(
        imu_pitch_deg=spec.imu_misalignment_std_deg * _normal(seed, "imu_pitch", None),
        vane_gain=spec.vane_gain_residual_std * _normal(seed, "vane_gain", flap_deg),
        vane_offset_deg=spec.vane_offset_residual_std_deg
        * _normal(seed, "vane_offset", flap_deg),
        static_position_error=spec.static_position_error_std
        * _normal(seed, "static_position_error", flap_deg),
    )
