"""AoA vane fault injection: fault descriptions, the `[faults]` table, the faulty signal.

Everything here is a pure function of its arguments (the noise burst draws from its own seed),
so a flight with a fault is as reproducible as one without. The generator produces the
fault-free vane signal, draws a :class:`FaultSpec` per flight with :func:`draw_fault` and logs
``alpha_vane_nofault_deg`` next to the faulty ``alpha_vane_deg`` from :func:`apply_vane_fault`.

Fault kinds and the unit of ``size``:

========== =================================================================== ==========
kind       faulty vane signal from ``onset_s`` on                              size unit
========== =================================================================== ==========
stuck      frozen at ``value_deg`` or, if unset, at its onset value + ``size``  deg
bias       offset by ``size``                                                   deg
drift      offset growing at ``size`` deg/s                                     deg/s
noise      plus white noise of standard deviation ``size``                     deg
oscillation plus ``size`` * sin(2 pi ``frequency_hz`` (t - onset))              deg
lag        passed through an extra first-order lag of time constant ``size``   s
========== =================================================================== ==========

Each fault lasts ``duration_s`` (``None``: to the end of the flight); after a finite fault the
vane returns to its fault-free signal.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from .sensors import first_order_lag

FAULT_KINDS = ("stuck", "bias", "drift", "noise", "oscillation", "lag")

#: The unit of :attr:`FaultSpec.size` per kind, and the scenario key that gives its range.
SIZE_UNITS: dict[str, str] = {
    "stuck": "deg",
    "bias": "deg",
    "drift": "deg/s",
    "noise": "deg",
    "oscillation": "deg",
    "lag": "s",
}
SIZE_KEYS: dict[str, str] = {
    "stuck": "offset_deg",
    "bias": "size_deg",
    "drift": "rate_dps",
    "noise": "std_deg",
    "oscillation": "amplitude_deg",
    "lag": "tau_s",
}
#: Kinds whose size gets a random sign (both directions are equally likely failures).
SIGNED_KINDS = frozenset({"stuck", "bias", "drift"})


@dataclass(frozen=True)
class FaultSpec:
    """One injected vane fault.

    ``size`` is in :data:`SIZE_UNITS` ``[kind]``. ``value_deg`` (stuck only) freezes the vane
    at an absolute angle instead of its onset value + ``size``. ``frequency_hz`` is the
    oscillation frequency; ``seed`` seeds the noise burst.
    """

    kind: str
    onset_s: float
    size: float = 0.0
    duration_s: float | None = None
    value_deg: float | None = None
    frequency_hz: float | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ConfigError(f"fault kind {self.kind!r} unknown (one of {', '.join(FAULT_KINDS)})")
        if not math.isfinite(self.onset_s) or self.onset_s < 0:
            raise ConfigError(f"fault onset_s must be a finite time >= 0, got {self.onset_s!r}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ConfigError(f"fault duration_s must be > 0, got {self.duration_s!r}")
        if self.kind == "noise" and self.size < 0:
            raise ConfigError(f"noise fault std_deg must be >= 0, got {self.size!r}")
        if self.kind == "lag" and self.size < 0:
            raise ConfigError(f"lag fault tau_s must be >= 0, got {self.size!r}")
        if self.kind == "oscillation" and not (self.frequency_hz and self.frequency_hz > 0):
            raise ConfigError("oscillation fault needs frequency_hz > 0")
        if self.value_deg is not None and self.kind != "stuck":
            raise ConfigError(f"value_deg applies to stuck faults only, not {self.kind!r}")

    @property
    def size_unit(self) -> str:
        return SIZE_UNITS[self.kind]

    @property
    def end_s(self) -> float:
        return math.inf if self.duration_s is None else self.onset_s + self.duration_s

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready record (for FlightMeta.extra and the manifest)."""
        d = asdict(self)
        d["size_unit"] = self.size_unit
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FaultSpec:
        keys = {"kind", "onset_s", "size", "duration_s", "value_deg", "frequency_hz", "seed"}
        return cls(**{k: v for k, v in d.items() if k in keys})


def fault_active(time_s: np.ndarray, spec: FaultSpec) -> np.ndarray:
    """Boolean mask of the samples during which ``spec`` acts."""
    t = np.asarray(time_s, dtype=float)
    return (t >= spec.onset_s) & (t < spec.end_s)


def apply_vane_fault(
    time_s: np.ndarray, alpha_vane_deg: np.ndarray, spec: FaultSpec | None
) -> np.ndarray:
    """Return the vane signal with ``spec`` injected (a new array; the input is not changed)."""
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(alpha_vane_deg, dtype=float)
    if t.shape != x.shape or t.ndim != 1:
        raise ValueError(f"time_s {t.shape} and alpha_vane_deg {x.shape} must be equal 1-D shapes")
    y = x.copy()
    if spec is None:
        return y
    on = fault_active(t, spec)
    if not on.any():
        return y
    idx = np.flatnonzero(on)
    tau = t[idx] - spec.onset_s
    kind = spec.kind
    if kind == "stuck":
        frozen = spec.value_deg if spec.value_deg is not None else x[idx[0]] + spec.size
        y[idx] = frozen
    elif kind == "bias":
        y[idx] += spec.size
    elif kind == "drift":
        y[idx] += spec.size * tau
    elif kind == "noise":
        rng = np.random.default_rng(spec.seed)
        y[idx] += rng.normal(0.0, spec.size, size=idx.size)
    elif kind == "oscillation":
        y[idx] += spec.size * np.sin(2.0 * np.pi * spec.frequency_hz * tau)
    elif kind == "lag":
        y[idx] = _extra_lag(t[idx], x[idx], spec.size)
    return y


def _extra_lag(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """First-order lag starting from the onset value (no jump at onset)."""
    if tau_s <= 0 or x.size < 2:
        return x.copy()
    rate_hz = 1.0 / float(np.median(np.diff(t)))
    return first_order_lag(x, tau_s, rate_hz, sample_delay=True)


# ---------------------------------------------------------------------------------------------
# The scenario's [faults] table


@dataclass(frozen=True)
class KindDraw:
    """How one fault kind is drawn: its weight among the kinds and its parameter ranges."""

    kind: str
    weight: float
    size_range: tuple[float, float]
    duration_range_s: tuple[float, float] | None = None
    frequency_range_hz: tuple[float, float] | None = None
    value_range_deg: tuple[float, float] | None = None


@dataclass(frozen=True)
class FaultCampaign:
    """The ``[faults]`` table of a scenario: which flights get which faults.

    A flight of one of ``splits`` is faulty with ``probability``; its kind is drawn with the
    kinds' weights, its onset uniformly in ``onset_range_s`` and its parameters uniformly in
    each kind's ranges.
    """

    probability: float
    onset_range_s: tuple[float, float]
    kinds: tuple[KindDraw, ...]
    splits: tuple[str, ...] = ("validation",)

    def applies_to(self, split: str) -> bool:
        return split in self.splits


_TOP_KEYS = {"probability", "onset_s", "splits", "kinds"}
_KIND_KEYS = {
    kind: {"weight", SIZE_KEYS[kind], "duration_s"}
    | ({"frequency_hz"} if kind == "oscillation" else set())
    | ({"value_deg"} if kind == "stuck" else set())
    for kind in FAULT_KINDS
}


def parse_fault_config(table: Mapping[str, Any], source: str) -> FaultCampaign:
    """Validate a scenario's ``[faults]`` table; raise :class:`ConfigError` naming the key.

    Example (TOML)::

        [faults]
        probability = 0.5            # share of flights with a fault
        splits = ["validation"]      # splits that get faults
        onset_s = [20.0, 70.0]       # onset drawn uniformly in this range
        kinds = ["stuck", "drift"]   # optional: defaults to the kinds given as sub-tables
        [faults.stuck]
        offset_deg = [2.0, 6.0]      # |offset| from the onset value (random sign)
        [faults.drift]
        rate_dps = [0.5, 2.0]
        duration_s = [5.0, 30.0]     # optional: default lasts to the end of the flight
    """
    from ..dataset import SPLITS

    where = f"{source}: [faults]"
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where} must be a table")
    unknown = sorted(set(table) - _TOP_KEYS - set(FAULT_KINDS))
    if unknown:
        raise ConfigError(f"{where} unknown key(s) {', '.join(unknown)}")
    probability = _number(table, "probability", where, default=1.0)
    if not 0.0 <= probability <= 1.0:
        raise ConfigError(f"{where}.probability must be in [0, 1], got {probability!r}")
    if "onset_s" not in table:
        raise ConfigError(f"{where}.onset_s missing (a [min, max] range in seconds)")
    onset = _range(table["onset_s"], f"{where}.onset_s", lower=0.0)
    splits = table.get("splits", ["validation"])
    if (
        not isinstance(splits, list)
        or not splits
        or any(not isinstance(s, str) or s not in SPLITS for s in splits)
    ):
        raise ConfigError(f"{where}.splits must be a non-empty list of {', '.join(SPLITS)}")
    kinds_given = [k for k in FAULT_KINDS if k in table]
    if "kinds" in table:
        names = table["kinds"]
        if not isinstance(names, list) or not names:
            raise ConfigError(f"{where}.kinds must be a non-empty list of fault kinds")
        for n in names:
            if n not in FAULT_KINDS:
                raise ConfigError(
                    f"{where}.kinds: unknown fault kind {n!r} (one of {', '.join(FAULT_KINDS)})"
                )
        missing = [n for n in names if n not in table]
        if missing:
            raise ConfigError(f"{where}.{missing[0]} missing (kind listed in kinds)")
        kinds_given = list(dict.fromkeys(names))
    if not kinds_given:
        raise ConfigError(f"{where} names no fault kind (sub-tables of {', '.join(FAULT_KINDS)})")
    draws = tuple(_parse_kind(table[k], k, f"{where}.{k}") for k in kinds_given)
    if sum(d.weight for d in draws) <= 0:
        raise ConfigError(f"{where}: the kinds' weights sum to 0")
    return FaultCampaign(
        probability=probability,
        onset_range_s=onset,
        kinds=draws,
        splits=tuple(splits),
    )


def _parse_kind(sub: Any, kind: str, where: str) -> KindDraw:
    if not isinstance(sub, Mapping):
        raise ConfigError(f"{where} must be a table")
    unknown = sorted(set(sub) - _KIND_KEYS[kind])
    if unknown:
        raise ConfigError(
            f"{where} unknown key(s) {', '.join(unknown)} (allowed: "
            f"{', '.join(sorted(_KIND_KEYS[kind]))})"
        )
    weight = _number(sub, "weight", where, default=1.0)
    if weight < 0:
        raise ConfigError(f"{where}.weight must be >= 0, got {weight!r}")
    size_key = SIZE_KEYS[kind]
    if kind == "stuck" and "value_deg" in sub:
        size = (0.0, 0.0) if size_key not in sub else _range(sub[size_key], f"{where}.{size_key}")
        value = _range(sub["value_deg"], f"{where}.value_deg")
    else:
        if size_key not in sub:
            raise ConfigError(f"{where}.{size_key} missing (a [min, max] range)")
        lower = None if kind in SIGNED_KINDS else 0.0
        size = _range(sub[size_key], f"{where}.{size_key}", lower=lower)
        value = None
    duration = (
        _range(sub["duration_s"], f"{where}.duration_s", lower=0.0, positive=True)
        if "duration_s" in sub
        else None
    )
    freq = None
    if kind == "oscillation":
        if "frequency_hz" not in sub:
            raise ConfigError(f"{where}.frequency_hz missing (a [min, max] range)")
        freq = _range(sub["frequency_hz"], f"{where}.frequency_hz", lower=0.0, positive=True)
    return KindDraw(kind, weight, size, duration, freq, value)


def _number(table: Mapping[str, Any], key: str, where: str, *, default: float) -> float:
    v = table.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ConfigError(f"{where}.{key} must be a number, got {v!r}")
    return float(v)


def _range(
    v: Any, where: str, *, lower: float | None = None, positive: bool = False
) -> tuple[float, float]:
    if isinstance(v, int | float) and not isinstance(v, bool):
        v = [v, v]
    if (
        not isinstance(v, list | tuple)
        or len(v) != 2
        or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v)
        or not all(math.isfinite(x) for x in v)
    ):
        raise ConfigError(f"{where} must be a number or a [min, max] pair of numbers, got {v!r}")
    lo, hi = float(v[0]), float(v[1])
    if lo > hi:
        raise ConfigError(f"{where}: min {lo:g} > max {hi:g}")
    if lower is not None and lo < lower:
        raise ConfigError(f"{where}: values must be >= {lower:g}, got {lo:g}")
    if positive and lo <= 0:
        raise ConfigError(f"{where}: values must be > 0, got {lo:g}")
    return lo, hi


def draw_fault(campaign: FaultCampaign | None, rng: np.random.Generator) -> FaultSpec | None:
    """Draw one flight's fault (or ``None`` for a fault-free flight).

    The number of values drawn from ``rng`` does not depend on the outcome, so drawing a fault
    never shifts the random numbers that later draws of the same generator see.
    """
    if campaign is None:
        return None
    u = rng.random(8)
    seed = int(rng.integers(0, 2**31 - 1))
    if u[0] >= campaign.probability:
        return None
    weights = np.array([k.weight for k in campaign.kinds], dtype=float)
    cum = np.cumsum(weights) / weights.sum()
    kd = campaign.kinds[min(int(np.searchsorted(cum, u[1], side="right")), len(cum) - 1)]
    onset = _lerp(campaign.onset_range_s, u[2])
    size = _lerp(kd.size_range, u[3])
    if kd.kind in SIGNED_KINDS and u[4] < 0.5:
        size = -size
    duration = _lerp(kd.duration_range_s, u[5]) if kd.duration_range_s else None
    freq = _lerp(kd.frequency_range_hz, u[6]) if kd.frequency_range_hz else None
    value = _lerp(kd.value_range_deg, u[7]) if kd.value_range_deg else None
    return FaultSpec(
        kind=kd.kind,
        onset_s=round(onset, 6),
        size=round(size, 6),
        duration_s=None if duration is None else round(duration, 6),
        value_deg=None if value is None else round(value, 6),
        frequency_hz=None if freq is None else round(freq, 6),
        seed=seed if kd.kind == "noise" else None,
    )


def _lerp(r: tuple[float, float], u: float) -> float:
    return r[0] + (r[1] - r[0]) * float(u)


#: The manifest's fault columns (one row per flight; None on a fault-free flight).
MANIFEST_COLUMNS = ("kind", "onset_s", "size", "size_unit", "duration_s", "value_deg",
                    "frequency_hz")


def manifest_columns(extra: Mapping[str, Any]) -> dict[str, Any]:
    """``fault_*`` manifest columns from a flight's metadata ``extra`` (``{}`` if the scenario
    has no ``[faults]`` table, so fault-free campaigns keep their manifest unchanged)."""
    if "faults" not in extra:
        return {}
    rec = extra.get("faults") or {}
    return {f"fault_{k}": rec.get(k) for k in MANIFEST_COLUMNS}
