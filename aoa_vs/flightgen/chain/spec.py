"""The measurement chain's configuration: the ``[chain]`` table, its two presets, the buses.

A chain is a frozen :class:`ChainSpec`. Two presets exist by name:

* ``ideal``: the generator's first chain (kept for studies): accelerometers at the CG, every
  word sampled synchronously with the 50 Hz log, the vane a first-order lag on the local flow
  angle ``alpha - q l / V`` with no gust lead, air-data channels with independent errors, no
  per-airframe errors;
* ``realistic`` (the default): the inertial unit in the avionics bay, ARINC 429 refresh and
  latency with sample-and-hold, the vane meeting the gust field at its own station with
  second-order dynamics and a calibration residual, the air-data channels derived from one
  set of biased pressures and temperature, per-airframe installation errors.

The figures and their sources are in the module docstrings of :mod:`.imu`, :mod:`.vane`,
:mod:`.bus`, :mod:`.airdata`, :mod:`.installation` and in ``docs/simulation.md``. A scenario
picks a preset and overrides single keys::

    [chain]
    preset = "realistic"            # ideal | realistic
    imu_arm_ft = [20.0, 0.0, 3.0]   # IMU from the CG, body axes: forward, right, down
    [chain.bus.adc]
    refresh_hz = 16.0
    latency_s = 0.06
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from ...tomlfile import Table

#: Which bus carries each sensor channel (the sensors.py channel names; weight is not bussed:
#: the FMS gross weight changes by a few lbs per second, far below any hold's effect).
BUS_OF: dict[str, str] = {
    "accel": "irs", "rate": "irs", "attitude": "irs", "heading": "irs",
    "qbar": "adc", "airspeed": "adc", "mach": "adc", "altitude": "adc", "vane": "adc",
    "surface": "fcs",
}
BUSES = ("adc", "irs", "fcs")
AIRDATA_MODELS = ("independent", "pitot-static")
PRESETS = ("ideal", "realistic")


@dataclass(frozen=True)
class BusSpec:
    """One data bus: words refreshed at ``refresh_hz`` (``0``: every log sample, synchronous)
    and received ``latency_s`` after their source sampled the signal."""

    refresh_hz: float = 0.0
    latency_s: float = 0.0

    @property
    def synchronous(self) -> bool:
        return self.refresh_hz <= 0.0 and self.latency_s <= 0.0


@dataclass(frozen=True)
class ChainSpec:
    """Every setting of the measurement chain (see the module docstring for the presets)."""

    preset: str = "realistic"
    #: IMU position relative to the flight's mean CG, body axes (forward, right, down), ft.
    imu_arm_ft: tuple[float, float, float] = (20.0, 0.0, 3.0)
    #: Per-airframe IMU pitch boresight residual (std, deg): rotates ax/az, adds to theta.
    imu_misalignment_std_deg: float = 0.1
    #: The vane meets the gust field at its own station (frozen field, l / V ahead of the CG).
    vane_gust_lead: bool = True
    #: 1: the vane channel's first-order lag only; 2: second-order vane mechanics before it.
    vane_order: int = 2
    vane_natural_hz: float = 8.0
    vane_reference_keas: float = 150.0
    vane_damping: float = 0.3
    #: Per-airframe residuals the air-data computer's flap-dependent calibration leaves.
    vane_gain_residual_std: float = 0.02
    vane_offset_residual_std_deg: float = 0.2
    airdata: str = "pitot-static"
    #: Per-airframe static-source position-error residual after correction, fraction of qc.
    static_position_error_std: float = 0.003
    buses: Mapping[str, BusSpec] = field(default_factory=lambda: dict(REALISTIC_BUSES))
    #: Seed of the per-airframe draws; None: the scenario's seed (one airframe per campaign).
    airframe_seed: int | None = None

    def bus(self, channel: str) -> BusSpec:
        """The bus of a sensor channel (synchronous for channels without one)."""
        name = BUS_OF.get(channel)
        return self.buses.get(name, BusSpec()) if name else BusSpec()

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["imu_arm_ft"] = list(self.imu_arm_ft)
        d["buses"] = {k: asdict(v) for k, v in sorted(self.buses.items())}
        return d


#: ARINC 429 practice (see .bus): air data 16 Hz / 60 ms, inertial and surface words 50 Hz.
REALISTIC_BUSES: dict[str, BusSpec] = {
    "adc": BusSpec(refresh_hz=16.0, latency_s=0.06),
    "irs": BusSpec(refresh_hz=50.0, latency_s=0.02),
    "fcs": BusSpec(refresh_hz=50.0, latency_s=0.02),
}

IDEAL = ChainSpec(
    preset="ideal", imu_arm_ft=(0.0, 0.0, 0.0), imu_misalignment_std_deg=0.0,
    vane_gust_lead=False, vane_order=1, vane_gain_residual_std=0.0,
    vane_offset_residual_std_deg=0.0, airdata="independent", static_position_error_std=0.0,
    buses={b: BusSpec() for b in BUSES},
)
REALISTIC = ChainSpec()


def preset(name: str) -> ChainSpec:
    """The chain called ``name`` (``ideal`` or ``realistic``)."""
    if name not in PRESETS:
        raise KeyError(f"unknown chain preset {name!r} (one of {', '.join(PRESETS)})")
    return IDEAL if name == "ideal" else REALISTIC


_NUMBERS: dict[str, tuple[float, float]] = {
    "imu_misalignment_std_deg": (0.0, 5.0),
    "vane_natural_hz": (0.1, 200.0),
    "vane_reference_keas": (10.0, 1000.0),
    "vane_damping": (0.01, 5.0),
    "vane_gain_residual_std": (0.0, 0.5),
    "vane_offset_residual_std_deg": (0.0, 5.0),
    "static_position_error_std": (0.0, 0.1),
}


def parse_chain(t: Table) -> ChainSpec:
    """The ``[chain]`` table: a preset, then the keys given (errors name the file and key).

    ``t`` is a :class:`aoa_vs.tomlfile.Table` (or the scenario parser's reader, which has the
    same getters).
    """
    base = preset(t.string("preset", "realistic", choices=PRESETS))
    kw: dict[str, Any] = {}
    for key, (lo, hi) in _NUMBERS.items():
        if t.has(key):
            kw[key] = t.number(key, lo=lo, hi=hi)
    if t.has("imu_arm_ft"):
        v = t.raw("imu_arm_ft")
        if (not isinstance(v, list) or len(v) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)
                or any(abs(x) > 300.0 for x in v)):
            raise t.error("imu_arm_ft", f"expected [forward, right, down] in ft (|x| <= 300), "
                                        f"got {v!r}")
        kw["imu_arm_ft"] = tuple(float(x) for x in v)
    if t.has("vane_gust_lead"):
        kw["vane_gust_lead"] = t.boolean("vane_gust_lead")
    if t.has("vane_order"):
        kw["vane_order"] = t.integer("vane_order", lo=1, hi=2)
    if t.has("airdata"):
        kw["airdata"] = t.string("airdata", choices=AIRDATA_MODELS)
    if t.has("airframe_seed"):
        kw["airframe_seed"] = t.integer("airframe_seed", lo=0, hi=2**63 - 1)
    if t.has("bus"):
        kw["buses"] = _buses(t.table("bus"), base.buses)
    t.done()
    return replace(base, **kw)


def _buses(t: Table, base: Mapping[str, BusSpec]) -> dict[str, BusSpec]:
    out = dict(base)
    for name in list(t.data):
        if name not in BUSES:
            raise t.error(name, f"unknown bus (one of {', '.join(BUSES)})")
        b = t.table(name)
        d = out.get(name, BusSpec())
        out[name] = BusSpec(refresh_hz=b.number("refresh_hz", d.refresh_hz, lo=0.0, hi=1000.0),
                            latency_s=b.number("latency_s", d.latency_s, lo=0.0, hi=2.0))
        b.done()
    t.done()
    return out
