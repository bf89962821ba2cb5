"""Sanity checks on an imported log, in contract units, before anything is written.

Each check raises :class:`DataError` with one line naming the file, the column, the source
channel it came from and the problem. The magnitude checks are what catch a wrong unit in the
mapping: an AZ channel in m/s^2 declared as g gives a median load factor near 9.8, a TAS in m/s
declared as kt gives an air density (from qbar and TAS) far from any atmosphere, a static
pressure in hPa declared as Pa gives a pressure no aircraft flies in.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from ..dataset import unit_of
from ..errors import DataError
from .units import FT_M, KT_MPS, LBF_N

#: Plausible [low, high] for every sample, in contract units, by column name.
RANGES: dict[str, tuple[float, float]] = {
    "alpha_true_deg": (-30.0, 60.0),
    "alpha_vane_deg": (-30.0, 60.0),
    "az_g": (-5.0, 10.0),
    "ax_g": (-2.0, 2.0),
    "ay_g": (-3.0, 3.0),
    "qbar_psf": (0.0, 2000.0),
    "tas_kt": (0.0, 1200.0),
    "cas_kt": (0.0, 1000.0),
    "elevator_deg": (-45.0, 45.0),
    "stabilizer_deg": (-30.0, 30.0),
    "theta_deg": (-90.0, 90.0),
    "phi_deg": (-180.0, 180.0),
    "psi_deg": (-360.0, 360.0),
    "beta_deg": (-45.0, 45.0),
    "altitude_ft": (-2000.0, 70000.0),
    "mach_mach": (0.0, 4.0),
    "pstat_psf": (50.0, 2300.0),  # 20 km to below sea level on a high-pressure day
}
#: Fallback ranges by unit suffix, for columns not listed above.
SUFFIX_RANGES: dict[str, tuple[float, float]] = {
    "_dps": (-500.0, 500.0),
    "_g": (-10.0, 10.0),
    "_deg": (-360.0, 360.0),
    "_degc": (-100.0, 80.0),
    "_pct": (-5.0, 150.0),
    "_mach": (0.0, 4.0),
    "_kt": (0.0, 1200.0),
    "_fps": (-2000.0, 2000.0),
}
#: Plausible range of the median: a flight's typical value, not its excursions.
MEDIAN_RANGES: dict[str, tuple[float, float]] = {
    "az_g": (0.3, 3.0),  # normal load factor: +1 in level flight
    "qbar_psf": (1.0, 2000.0),
    "tas_kt": (30.0, 1200.0),
}
#: Any atmosphere an aircraft flies in (kg/m^3): sea level on a cold day to 20 km.
RHO_RANGE = (0.08, 1.5)

Describe = Callable[[str], str]


def _say(describe: Describe | None, col: str) -> str:
    return f"column {col!r}" + (f" ({describe(col)})" if describe else "")


def check_finite(columns: Mapping[str, np.ndarray], time_s: np.ndarray, source: str,
                 describe: Describe | None = None) -> None:
    """No NaN or inf in any column."""
    for col, x in columns.items():
        bad = ~np.isfinite(x)
        if bad.any():
            i = int(np.argmax(bad))
            at = f"time {time_s[i]:.6g} s" if np.isfinite(time_s[i]) else f"sample {i + 1}"
            raise DataError(f"{source}: {_say(describe, col)} has {int(bad.sum())} NaN/inf "
                            f"value(s), first at {at}")


def check_time(t: np.ndarray, source: str) -> None:
    """Time strictly increasing."""
    if len(t) < 2:
        raise DataError(f"{source}: only {len(t)} sample(s)")
    dt = np.diff(t)
    if (dt <= 0).any():
        i = int(np.argmax(dt <= 0))
        raise DataError(f"{source}: time is not increasing at sample {i + 2} "
                        f"({t[i]:.6g} s then {t[i + 1]:.6g} s)")


def check_varies(columns: Mapping[str, np.ndarray], expected: set[str], source: str,
                 describe: Describe | None = None) -> None:
    """Columns in ``expected`` must not be constant (a dead or unmapped channel)."""
    for col in sorted(expected & set(columns)):
        x = columns[col]
        if np.ptp(x) <= 1e-12 * max(1.0, float(np.abs(x).max())):
            raise DataError(f"{source}: {_say(describe, col)} is constant at {x[0]:.6g}; "
                            "a signal is expected (dead channel or wrong mapping?)")


def plausible_range(col: str, override: tuple[float, float] | None = None
                    ) -> tuple[float, float] | None:
    """The plausible range of ``col`` in its contract unit, or None if none is known."""
    if override is not None:
        return override
    if col in RANGES:
        return RANGES[col]
    for suffix, rng in SUFFIX_RANGES.items():
        if col.endswith(suffix):
            return rng
    return None


def check_magnitudes(columns: Mapping[str, np.ndarray], source: str,
                     describe: Describe | None = None,
                     overrides: Mapping[str, tuple[float, float]] | None = None) -> None:
    """Every sample inside its plausible range, every typical value plausible for the unit."""
    overrides = overrides or {}
    for col, x in columns.items():
        unit = unit_of(col)
        # The typical value first: it says more about a wrong unit than a single excursion.
        if col in MEDIAN_RANGES and col not in overrides:
            lo, hi = MEDIAN_RANGES[col]
            med = float(np.median(x))
            if not lo <= med <= hi:
                hint = ""
                if col == "az_g" and -hi <= med <= -lo:
                    hint = " (az_g is the normal load factor, +1 in level flight: flip the sign)"
                elif col == "az_g" and med > hi:
                    hint = " (m/s^2 declared as g?)"
                raise DataError(f"{source}: {_say(describe, col)} has median {med:.4g} {unit}, "
                                f"not plausible for a flight ({lo:g}..{hi:g}){hint}")
        rng = plausible_range(col, overrides.get(col))
        if rng is not None:
            lo, hi = rng
            if x.min() < lo or x.max() > hi:
                worst = x.min() if x.min() < lo else x.max()
                raise DataError(f"{source}: {_say(describe, col)} reaches {worst:.6g} {unit}, "
                                f"outside the plausible {lo:g}..{hi:g} {unit}; is the unit "
                                "right?")


def check_consistency(columns: Mapping[str, np.ndarray], source: str,
                      describe: Describe | None = None) -> None:
    """Cross-checks between columns that catch unit mistakes a range check cannot."""
    if "qbar_psf" in columns and "tas_kt" in columns:
        v = columns["tas_kt"] * KT_MPS
        fast = v > 20.0  # m/s; on the ground the ratio means nothing
        if fast.sum() >= 2:
            rho = 2.0 * columns["qbar_psf"][fast] * LBF_N / FT_M**2 / v[fast] ** 2
            med = float(np.median(rho))
            if not RHO_RANGE[0] <= med <= RHO_RANGE[1]:
                raise DataError(
                    f"{source}: qbar_psf and tas_kt imply an air density of {med:.3g} kg/m^3 "
                    f"(plausible {RHO_RANGE[0]:g}..{RHO_RANGE[1]:g}); check the units of "
                    f"{_say(describe, 'tas_kt')} and {_say(describe, 'qbar_psf')}")
    if "cas_kt" in columns and "tas_kt" in columns:
        ratio = float(np.median(columns["cas_kt"] / np.maximum(columns["tas_kt"], 1e-9)))
        if not 0.25 <= ratio <= 1.15:  # CAS ~ TAS * sqrt(rho/rho0), at most TAS near sea level
            raise DataError(f"{source}: median CAS/TAS is {ratio:.3g} (plausible 0.25..1.15); "
                            f"check the units of {_say(describe, 'cas_kt')}")
    need = ("theta_deg", "alpha_true_deg", "tas_kt", "altitude_ft", "time_s")
    if all(c in columns for c in need):
        _check_flight_path(columns, source, describe)


def flight_path_mismatch_deg(columns: Mapping[str, np.ndarray]) -> float:
    """Median difference (deg) between the flight-path angle from attitude and AoA and the one
    from the climb rate, ``asin(hdot / V)``; near zero for consistent units."""
    rad = np.radians
    th, al = rad(columns["theta_deg"]), rad(columns["alpha_true_deg"])
    ph = rad(columns["phi_deg"]) if "phi_deg" in columns else np.zeros_like(th)
    be = rad(columns["beta_deg"]) if "beta_deg" in columns else np.zeros_like(th)
    sin_gamma = (np.cos(al) * np.cos(be) * np.sin(th)
                 - (np.sin(ph) * np.sin(be) + np.cos(ph) * np.sin(al) * np.cos(be)) * np.cos(th))
    v = columns["tas_kt"] * KT_MPS
    hdot = np.gradient(columns["altitude_ft"] * FT_M, columns["time_s"])
    gamma_h = np.arcsin(np.clip(hdot / np.maximum(v, 1.0), -1.0, 1.0))
    return float(np.degrees(np.median(np.arcsin(np.clip(sin_gamma, -1, 1)) - gamma_h)))


def _check_flight_path(columns: Mapping[str, np.ndarray], source: str,
                       describe: Describe | None) -> None:
    t = columns["time_s"]
    if t[-1] - t[0] < 10.0 or np.median(columns["tas_kt"]) < 40.0:
        return  # too short, or not airborne: hdot is all noise
    mismatch = flight_path_mismatch_deg(columns)
    if abs(mismatch) > 3.0:
        raise DataError(
            f"{source}: the flight-path angle from pitch, AoA, bank and sideslip differs from "
            f"the one from the climb rate by {mismatch:.2f} deg (median); an angle in rad "
            f"declared as deg? check {_say(describe, 'theta_deg')} and "
            f"{_say(describe, 'alpha_true_deg')}")


def sample_step(t: np.ndarray) -> float:
    """The nominal sample step: the median time step, rounded to 9 significant digits."""
    step = float(np.median(np.diff(t)))
    return float(f"{step:.9g}")


def find_gaps(t: np.ndarray, step: float) -> np.ndarray:
    """Indices ``i`` where ``t[i+1] - t[i]`` exceeds 1.5 nominal steps (a gap)."""
    return np.flatnonzero(np.diff(t) > 1.5 * step)


def check_uniform(t: np.ndarray, step: float, source: str, tol: float = 0.01) -> float:
    """Steps within ``tol`` (relative) of ``step``; returns the largest deviation (s).

    Jitter below ``tol`` is tolerated (the importer snaps time to the nominal grid and records
    the deviation); larger irregularity needs ``resample_hz``.
    """
    dev = np.abs(np.diff(t) - step)
    if (dev > tol * step).any():
        i = int(np.argmax(dev > tol * step))
        raise DataError(f"{source}: irregular time step at {t[i]:.6g} s ({t[i + 1] - t[i]:.6g} s,"
                        f" nominal {step:.6g} s); import with resample_hz (--resample-hz) to "
                        "interpolate onto a uniform grid")
    return float(dev.max()) if len(dev) else 0.0
