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

from ..dataset import SPLITS
from ..fields import Fields
from ..tomlfile import Table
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
        f = Fields(self)
        kind = f.string("kind", FAULT_KINDS)
        f.number("onset_s", 0.0)
        size = f.number("size")
        f.number("duration_s", 0.0, lo_open=True, optional=True)
        f.that(kind not in ("noise", "lag") or size >= 0, "size",
               f"a {kind} fault's size ({SIZE_KEYS[kind]}) must be >= 0, got {size:g}")
        f.number("frequency_hz", 0.0, lo_open=True, optional=True)
        f.that(kind != "oscillation" or self.frequency_hz is not None, "frequency_hz",
               "an oscillation fault needs a frequency > 0")
        f.number("value_deg", optional=True)
        f.that(self.value_deg is None or kind == "stuck", "value_deg",
               f"applies to stuck faults only, not {kind!r}")
        f.integer("seed", optional=True)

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
    """How one fault kind is drawn: its weight among the kinds and its parameter ranges
    (``size_range`` in :data:`SIZE_UNITS` ``[kind]``; ``frequency_range_hz`` for oscillations,
    ``value_range_deg`` for faults stuck at an absolute angle)."""

    kind: str
    weight: float
    size_range: tuple[float, float]
    duration_range_s: tuple[float, float] | None = None
    frequency_range_hz: tuple[float, float] | None = None
    value_range_deg: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        f = Fields(self)
        kind = f.string("kind", FAULT_KINDS)
        f.number("weight", 0.0)
        f.range("size_range", None if kind in SIGNED_KINDS else 0.0)
        f.range("duration_range_s", 0.0, lo_open=True, optional=True)
        f.range("frequency_range_hz", 0.0, lo_open=True, optional=True)
        f.that((self.frequency_range_hz is not None) == (kind == "oscillation"),
               "frequency_range_hz", "an oscillation fault needs a [min, max] frequency range"
               if kind == "oscillation" else "applies to oscillation faults only")
        f.range("value_range_deg", optional=True)
        f.that(self.value_range_deg is None or kind == "stuck", "value_range_deg",
               "applies to stuck faults only")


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

    def __post_init__(self) -> None:
        f = Fields(self)
        f.number("probability", 0.0, 1.0)
        f.range("onset_range_s", 0.0)
        kinds = tuple(self.kinds)
        object.__setattr__(self, "kinds", kinds)
        f.that(bool(kinds), "kinds", f"names no fault kind (sub-tables of "
                                     f"{', '.join(FAULT_KINDS)})")
        for k in kinds:
            f.that(isinstance(k, KindDraw), "kinds", f"expected KindDraw entries, got {k!r}")
        names = [k.kind for k in kinds]
        f.that(len(set(names)) == len(names), "kinds", "lists a kind twice")
        f.that(sum(k.weight for k in kinds) > 0, "kinds", "the kinds' weights sum to 0")
        f.strings("splits", choices=SPLITS, nonempty=True)

    def applies_to(self, split: str) -> bool:
        return split in self.splits


def parse_fault_config(t: Table) -> FaultCampaign:
    """A scenario's ``[faults]`` table (a :class:`~aoa_vs.tomlfile.Table`); errors name the
    file and the key.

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

    Every range may be a single number (``onset_s = 5.0`` is ``[5.0, 5.0]``).
    """
    if t.has("kinds"):
        names = list(dict.fromkeys(t.strings("kinds", unique=False, choices=FAULT_KINDS)))
    else:
        names = [k for k in FAULT_KINDS if t.has(k)]
    return t.make(FaultCampaign, keys={"onset_range_s": "onset_s"},
                  probability=t.number("probability", 1.0),
                  onset_range_s=t.range("onset_s", scalar=True),
                  kinds=tuple(_kind(t.table(k, required=True), k) for k in names),
                  splits=t.strings("splits", ("validation",)))


def _kind(t: Table, kind: str) -> KindDraw:
    size_key = SIZE_KEYS[kind]
    # A stuck vane frozen at an absolute angle needs no offset.
    no_size = (0.0, 0.0) if kind == "stuck" and t.has("value_deg") else None
    size = (t.range(size_key, scalar=True) if no_size is None
            else t.range(size_key, no_size, scalar=True))
    keys = {"size_range": size_key, "duration_range_s": "duration_s",
            "frequency_range_hz": "frequency_hz", "value_range_deg": "value_deg"}
    return t.make(
        KindDraw, keys=keys, kind=kind, weight=t.number("weight", 1.0), size_range=size,
        duration_range_s=t.range("duration_s", None, scalar=True),
        frequency_range_hz=(t.range("frequency_hz", None, scalar=True)
                            if kind == "oscillation" else None),
        value_range_deg=t.range("value_deg", None, scalar=True) if kind == "stuck" else None)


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
