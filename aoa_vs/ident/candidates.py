"""Candidate regressors of the polynomial NARX model (paper eq. 1).

The lagged signals ``phi`` are the AR lags ``y[t-1..t-ny]`` and, per input, ``u_i[t-d_i ..
t-d_i-nu_i]``. The candidates are the constant and every monomial of degree <= ``l`` of the
``phi``'s. Everything here works on one flight at a time: the first ``max_lag`` samples of a flight
only serve as history, so no regressor row ever uses samples of two flights.

A monomial is a sorted tuple of indices into the list of lagged signals (``()`` is the constant);
its printed form is ``az_g[t-1]*tas_kt[t]``, ``ax_g[t]^2`` or ``1``.
"""

from __future__ import annotations

import itertools
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import AoaVsError, ModelError
from .config import FitConfig

if TYPE_CHECKING:
    import pandas as pd

#: (signal name, lag in samples)
Lagged = tuple[str, int]
Monomial = tuple[int, ...]


def lagged_signals(cfg: FitConfig) -> list[Lagged]:
    """The ``phi``'s: AR lags of the target first, then each input's lags in config order."""
    out: list[Lagged] = [(cfg.target, k) for k in range(1, cfg.ny + 1)]
    for name in cfg.inputs:
        d = cfg.delay_of(name)
        out += [(name, d + k) for k in range(cfg.nu_of(name) + 1)]
    return out


def max_lag(signals: Sequence[Lagged]) -> int:
    """Largest lag in samples (0 for a static model)."""
    return max((lag for _, lag in signals), default=0)


def monomials(n_signals: int, degree: int, constant: bool = True) -> list[Monomial]:
    """All monomials of degree <= ``degree`` in ``n_signals`` variables, by degree then index."""
    out: list[Monomial] = [()] if constant else []
    for d in range(1, degree + 1):
        out += list(itertools.combinations_with_replacement(range(n_signals), d))
    return out


def lagged_name(sig: Lagged) -> str:
    name, lag = sig
    return f"{name}[t]" if lag == 0 else f"{name}[t-{lag}]"


def term_name(mono: Monomial, signals: Sequence[Lagged]) -> str:
    """Readable monomial: ``az_g[t-1]*tas_kt[t]``, ``ax_g[t]^2``; ``1`` for the constant."""
    if not mono:
        return "1"
    parts = []
    for idx, group in itertools.groupby(mono):
        power = len(list(group))
        s = lagged_name(signals[idx])
        parts.append(s if power == 1 else f"{s}^{power}")
    return "*".join(parts)


_FACTOR_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[t(?:-(\d+))?\](?:\^(\d+))?$")


def parse_term(text: str) -> list[Lagged]:
    """Inverse of :func:`term_name`: the lagged factors of a monomial, repeated by power."""
    if text == "1":
        return []
    factors: list[Lagged] = []
    for part in text.split("*"):
        m = _FACTOR_RE.match(part)
        if m is None:
            raise ModelError(f"cannot parse regressor {text!r} (factor {part!r})")
        lag = int(m.group(2) or 0)
        factors += [(m.group(1), lag)] * int(m.group(3) or 1)
    return factors


def monomial_of(factors: Sequence[Lagged], signals: Sequence[Lagged]) -> Monomial:
    """Index form of a factor list, given the lagged-signal list."""
    index = {s: i for i, s in enumerate(signals)}
    try:
        return tuple(sorted(index[f] for f in factors))
    except KeyError as exc:
        raise ModelError(f"regressor factor {lagged_name(exc.args[0])} is not a model signal") \
            from None


@dataclass(frozen=True)
class Scaling:
    """Affine scaling ``(x - center) / scale`` per signal, for conditioning."""

    center: dict[str, float]
    scale: dict[str, float]

    def apply(self, name: str, x: np.ndarray) -> np.ndarray:
        return (x - self.center[name]) / self.scale[name]

    def invert(self, name: str, z: np.ndarray) -> np.ndarray:
        return z * self.scale[name] + self.center[name]

    def to_dict(self) -> dict[str, dict[str, float]]:
        return {n: {"center": self.center[n], "scale": self.scale[n]} for n in self.center}

    @classmethod
    def from_dict(cls, d: Mapping[str, Mapping[str, float]]) -> Scaling:
        return cls(center={n: float(v["center"]) for n, v in d.items()},
                   scale={n: float(v["scale"]) for n, v in d.items()})


def fit_scaling(series: Sequence[Mapping[str, np.ndarray]], names: Sequence[str],
                center: bool = False) -> Scaling:
    """Scaling of each signal pooled over flights.

    ``center=False`` (regressor signals): divide by the RMS, no offset, because centring would
    change which monomials a model needs (``(u - c) * v`` is two raw monomials); a sparse raw
    structure stays sparse. ``center=True`` (scheduling signals, whose polynomial basis is
    affine-invariant): subtract the mean and divide by the standard deviation.
    """
    centers, scales = {}, {}
    for n in names:
        x = np.concatenate([np.asarray(s[n], dtype=np.float64) for s in series])
        c = float(np.mean(x)) if center else 0.0
        sd = float(np.sqrt(np.mean((x - c) ** 2)))
        centers[n] = c
        scales[n] = sd if sd > 1e-12 * max(1.0, abs(c)) else 1.0
    return Scaling(centers, scales)


def signal_arrays(
    data: pd.DataFrame | Mapping[str, np.ndarray],
    names: Sequence[str],
    source: str,
    error: type[AoaVsError] = ModelError,
    derived: Mapping[str, str] | None = None,
) -> dict[str, np.ndarray]:
    """Float64 signals of a flight table (a DataFrame or column -> array), derived signals
    computed from their expressions.

    Raises ``error`` naming ``source`` for a missing column or a NaN/inf value.
    """
    from .config import expand_derived, parsed_derived

    derived = derived or {}
    raw = expand_derived(names, derived)
    present: Any = data.columns if hasattr(data, "columns") else data
    missing = [n for n in raw if n not in present]
    if missing:
        raise error(f"{source}: missing column(s) {', '.join(missing)}")
    out = {}
    for n in raw:
        col = data[n]
        x = np.ascontiguousarray(col.to_numpy(dtype=np.float64) if hasattr(col, "to_numpy")
                                 else np.asarray(col, dtype=np.float64))
        if not np.isfinite(x).all():
            raise error(f"{source}: column {n!r} has NaN/inf values")
        out[n] = x
    n_rows = len(data) if hasattr(data, "columns") else len(next(iter(out.values()), ()))
    exprs = parsed_derived({n: derived[n] for n in names if n in derived})
    for n, expr in exprs.items():
        x = np.ascontiguousarray(expr.evaluate(out.__getitem__, out.__contains__), np.float64)
        x = np.broadcast_to(x, (n_rows,)).copy()
        if not np.isfinite(x).all():
            raise error(f"{source}: derived signal {n!r} = {derived[n]!r} has NaN/inf values")
        out[n] = x
    return {n: out[n] for n in names}


def lagged_matrix(scaled: Mapping[str, np.ndarray], signals: Sequence[Lagged], lag: int
                  ) -> np.ndarray:
    """``Phi`` (N - lag, n_signals): row ``r`` holds the signals at ``t = lag + r``
    (Fortran-ordered: each signal one contiguous column, as the monomials read them)."""
    n = len(next(iter(scaled.values())))
    out = np.empty((n - lag, len(signals)), order="F")
    for j, (name, k) in enumerate(signals):
        out[:, j] = scaled[name][lag - k: n - k]
    return out


def monomial_matrix(phi: np.ndarray, monos: Sequence[Monomial]) -> np.ndarray:
    """Candidate matrix ``P`` (rows of ``phi``, len(monos)), Fortran-ordered (one contiguous
    column per monomial); a monomial whose prefix is already a column costs one product."""
    phi = np.asfortranarray(phi)
    p = np.empty((phi.shape[0], len(monos)), order="F")
    done: dict[Monomial, int] = {}
    for j, m in enumerate(monos):
        col = p[:, j]
        if not m:
            col[:] = 1.0
        elif len(m) == 1:
            col[:] = phi[:, m[0]]
        elif m[:-1] in done:
            np.multiply(p[:, done[m[:-1]]], phi[:, m[-1]], out=col)
        else:
            np.multiply(phi[:, m[0]], phi[:, m[1]], out=col)
            for f in m[2:]:
                col *= phi[:, f]
        done[m] = j
    return p
