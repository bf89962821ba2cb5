"""A model file read for on-board use: the FP-NARX sensor as plain arrays, without pandas.

:func:`load_spec` reads the ``aoa-vs/fp-narx`` JSON that :meth:`aoa_vs.ident.FPNARX.save`
writes and checks it; :class:`SensorSpec` holds what evaluating the model needs, in the form
the per-sample runtime (:mod:`.sensor`) and the C writer (:mod:`aoa_vs.export`) use:

* the **input columns** (data columns, derived signals replaced by what they read), in one
  fixed order: the order of the runtime's input vector and of the C ``in[]`` array;
* the **regressor signals** (target first when its lags are fed back, then the inputs) and
  the **scheduling signals**, each with its scaling and, for a derived one, its expression;
* the **regressors** as tuples of indices into the model's lagged-signal list (eq. 1) and
  the pooled coefficients ``a_i`` over the basis ``ell`` (eqs. 7, 10, 12), scaled units.

The model is ``y = scale_y * sum_i (ell(z_sched) . a_i) * prod z_factors + center_y`` with
``z = (x - center) / scale`` (the model file's ``to_dict`` docstring).
"""

from __future__ import annotations

import dataclasses
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import AoaVsError, ModelError

MODEL_SCHEMA = "aoa-vs/fp-narx"
#: The model-file versions this runtime evaluates.
MODEL_SCHEMA_VERSIONS = (1,)
#: Columns taken as the aircraft's gross weight when the model file names none
#: (``weight_columns``): the sensitivity d alpha / d ln W is taken with respect to them.
WEIGHT_PREFIX = "gross_weight"

_FACTOR = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[t(?:-(\d+))?\](?:\^(\d+))?$")


@dataclass(frozen=True)
class Signal:
    """One signal the model reads: a data column or a derived expression over columns.

    ``center``/``scale`` are the model's scaling of it (``z = (x - center) / scale``);
    ``expression`` is the derived signal's text (``None`` for a column).
    """

    name: str
    center: float
    scale: float
    expression: str | None = None


@dataclass(frozen=True)
class EnvelopeLimits:
    """Training-envelope limits (physical units), from ``Envelope.to_dict()`` of
    :mod:`aoa_vs.assess.envelope`: a sample is outside when a signal lies beyond
    ``low - margin * span`` or ``high + margin * span`` (the same rule as
    :func:`aoa_vs.assess.envelope.outside`)."""

    signals: tuple[str, ...]
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    derived: Mapping[str, str] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str) -> EnvelopeLimits:
        try:
            sig = d["signals"]
            margin = float(d.get("margin_of_span", 0.0))
            names, lo, hi = [], [], []
            for name, b in sig.items():
                low, high = float(b["low"]), float(b["high"])
                names.append(str(name))
                lo.append(low - margin * (high - low))
                hi.append(high + margin * (high - low))
            derived = {str(k): str(v) for k, v in dict(d.get("derived", {})).items()}
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ModelError(f"{source}: not a training envelope ({exc!r})") from None
        if not names:
            raise ModelError(f"{source}: the training envelope names no signal")
        return cls(tuple(names), tuple(lo), tuple(hi), derived)


@dataclass(frozen=True)
class SensorSpec:
    """Everything needed to evaluate one FP-NARX model file sample by sample."""

    source: str
    schema_version: int
    fingerprint: str
    regime: str
    sample_rate_hz: float
    target: Signal
    lagged: tuple[tuple[str, int], ...]  # the model's phi list: (signal name, lag)
    terms: tuple[str, ...]  # regressor names, e.g. "cls_norm[t-3]"
    monomials: tuple[tuple[int, ...], ...]  # indices into ``lagged``
    regressor_signals: tuple[Signal, ...]  # signals with a history (target first if fed back)
    scheduling: tuple[Signal, ...]
    orders: tuple[int, ...]  # polynomial order of each scheduling signal (eq. 7)
    basis: tuple[str, ...]
    coef: np.ndarray  # (n_terms, n_basis), scaled units
    max_lag: int
    bound_scaled: float
    columns: tuple[str, ...]  # the input vector: data columns, in order
    weight_columns: tuple[str, ...]
    envelope: EnvelopeLimits | None = None
    #: the model file's whole document (e.g. for a calibration stage reading its design)
    document: Mapping[str, Any] = field(default_factory=dict, repr=False)

    @property
    def ny(self) -> int:
        """Largest output lag fed back (0 for a model without output feedback)."""
        return max((k for n, k in self.lagged if n == self.target.name), default=0)

    @property
    def feedback(self) -> bool:
        return any(self.lagged[i][0] == self.target.name for m in self.monomials for i in m)

    @property
    def degree(self) -> int:
        return max((len(m) for m in self.monomials), default=0)

    @property
    def signals(self) -> tuple[Signal, ...]:
        """Regressor and scheduling signals, each once (the regressors' scaling first)."""
        seen = {s.name for s in self.regressor_signals}
        return self.regressor_signals + tuple(s for s in self.scheduling if s.name not in seen)

    def with_envelope(self, envelope: EnvelopeLimits | None) -> SensorSpec:
        """The same sensor with a training envelope (checked against its signals)."""
        if envelope is not None:
            known = {s.name for s in self.signals} | set(self.columns)
            unknown = [s for s in envelope.signals if s not in known]
            if unknown:
                raise ModelError(f"{self.source}: training envelope signal(s) "
                                 f"{', '.join(unknown)} are not signals of the model")
        return dataclasses.replace(self, envelope=envelope)

    def with_weight_columns(self, columns: Sequence[str]) -> SensorSpec:
        bad = [c for c in columns if c not in self.columns]
        if bad:
            raise ModelError(f"{self.source}: weight column(s) {', '.join(bad)} are not model "
                             f"inputs ({', '.join(self.columns)})")
        return dataclasses.replace(self, weight_columns=tuple(columns))


def load_spec(path: str | Path, envelope: str | Path | Mapping[str, Any] | None = None
              ) -> SensorSpec:
    """Read and check a model file (and optionally a training envelope); :class:`ModelError`
    naming the file otherwise. ``envelope``: a JSON file with ``Envelope.to_dict()`` content or
    a ``validate`` ``summary.json`` (its entry for the model's regime), or such a mapping."""
    path = Path(path)
    spec = spec_from_dict(read_json(path, "model")[0], str(path))
    if envelope is not None:
        spec = spec.with_envelope(read_envelope(envelope, spec.regime))
    return spec


def read_envelope(src: str | Path | Mapping[str, Any], regime: str) -> EnvelopeLimits:
    """Training envelope from a file or mapping (see :func:`load_spec`)."""
    name = str(src) if not isinstance(src, Mapping) else "envelope"
    d = read_json(Path(src), "envelope")[0] if not isinstance(src, Mapping) else dict(src)
    if isinstance(d.get("envelope"), Mapping):  # a validate summary.json
        per = d["envelope"].get(regime)
        if not isinstance(per, Mapping) or not per.get("available", True):
            raise ModelError(f"{name}: no training envelope for regime {regime!r}")
        d = dict(per)
    return EnvelopeLimits.from_dict(d, name)


def read_json(path: str | Path, what: str) -> tuple[dict[str, Any], bytes]:
    """A JSON object file and its bytes; :class:`ModelError` naming the file otherwise."""
    path = Path(path)
    try:
        raw = path.read_bytes()
        d = json.loads(raw.decode("utf-8"))
    except FileNotFoundError:
        raise ModelError(f"{path}: no such {what} file") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ModelError(f"{path}: not a readable JSON {what} file ({exc})") from None
    if not isinstance(d, dict):
        raise ModelError(f"{path}: not an aoa-vs {what} file")
    return d, raw


def spec_from_dict(d: Mapping[str, Any], source: str = "model",
                   weight_columns: Sequence[str] | None = None) -> SensorSpec:
    """Check a model document and turn it into a :class:`SensorSpec`."""
    if d.get("schema") != MODEL_SCHEMA:
        raise ModelError(f"{source}: not an aoa-vs FP-NARX model (schema {d.get('schema')!r})")
    if d.get("schema_version") not in MODEL_SCHEMA_VERSIONS:
        raise ModelError(f"{source}: model schema version {d.get('schema_version')!r}, this "
                         f"runtime reads version(s) {', '.join(map(str, MODEL_SCHEMA_VERSIONS))}")
    try:
        return _build(d, source, weight_columns)
    except KeyError as exc:
        raise ModelError(f"{source}: model file lacks key {exc.args[0]!r}") from None
    except AoaVsError as exc:
        raise ModelError(f"{source}: {exc}") from None
    except (TypeError, ValueError, AttributeError, IndexError) as exc:
        raise ModelError(f"{source}: malformed model file ({exc})") from None


def _build(d: Mapping[str, Any], source: str, weight_columns: Sequence[str] | None
           ) -> SensorSpec:
    target = str(d["target"]["name"])
    lagged = [(target, int(k)) for k in d["target"]["ar_lags"]]
    for inp in d["inputs"]:
        lagged += [(str(inp["name"]), int(k)) for k in inp["lags"]]
    if any(k < 0 for _, k in lagged) or any(k == 0 for n, k in lagged if n == target):
        raise ModelError("negative lag, or an output lag of 0")
    index = {s: i for i, s in enumerate(lagged)}
    terms = tuple(str(t) for t in d["regressors"])
    monos = tuple(_monomial(t, index) for t in terms)
    sched = {str(k): int(v) for k, v in d["scheduling"]["signals"].items()}
    if any(v < 0 for v in sched.values()):
        raise ModelError("negative scheduling order")
    basis = ["1"] + [n if j == 1 else f"{n}^{j}" for n, r in sched.items() for j in range(1, r + 1)]
    if list(d["scheduling"].get("basis", basis)) != basis:
        raise ModelError(f"scheduling basis {d['scheduling']['basis']} does not follow the "
                         f"orders {sched} (expected {basis})")
    coef = np.array(d["coefficients"]["values"], dtype=np.float64)
    if coef.shape != (len(terms), len(basis)):
        raise ModelError(f"coefficients are {coef.shape}, expected ({len(terms)}, {len(basis)})"
                         " (regressors x basis)")
    if not np.isfinite(coef).all():
        raise ModelError("non-finite coefficient")
    derived = {str(k): str(v) for k, v in dict(d["config"].get("derived", {})).items()}
    scaling, sched_scaling = d["scaling"], d["scheduling"]["scaling"]

    def signal(name: str, table: Mapping[str, Any]) -> Signal:
        if name not in table:
            raise ModelError(f"no scaling for signal {name}")
        c, s = float(table[name]["center"]), float(table[name]["scale"])
        if not (np.isfinite(c) and np.isfinite(s) and s != 0.0):
            raise ModelError(f"scaling of {name} is not usable (center {c}, scale {s})")
        return Signal(name, c, s, derived.get(name))

    used = {lagged[i][0] for m in monos for i in m}
    order = [target] + [n for n, _ in lagged if n != target]
    reg = tuple(signal(n, scaling) for n in dict.fromkeys(order) if n in used)
    sch = tuple(signal(n, sched_scaling) for n, r in sched.items() if r > 0)
    tgt = signal(target, scaling)
    if tgt.expression is not None:
        raise ModelError(f"target {target} is a derived signal")
    feedback = any(s.name == target for s in reg)
    columns = _columns([*([target] if feedback else []),
                        *(s.name for s in reg if s.name != target),
                        *(s.name for s in sch)], derived)
    max_lag = int(d["max_lag"])
    if max_lag != max((k for _, k in lagged), default=0):
        raise ModelError(f"max_lag {max_lag} differs from the largest lag of the signals")
    if weight_columns is None:
        named = d.get("weight_columns")
        design = dict(dict(d.get("calibration") or {}).get("design") or {})
        if named is None and "weight_column" in design:  # what the calibration scales
            named = [design["weight_column"]]
        weight_columns = (list(named) if named is not None else
                          [c for c in columns if c.startswith(WEIGHT_PREFIX)])
    spec = SensorSpec(
        source=source,
        schema_version=int(d["schema_version"]),
        fingerprint=str(d["data_fingerprint"]),
        regime=str(d["regime"]),
        sample_rate_hz=float(d["sample_rate_hz"]),
        target=tgt,
        lagged=tuple(lagged),
        terms=terms,
        monomials=monos,
        regressor_signals=reg,
        scheduling=sch,
        orders=tuple(r for r in sched.values() if r > 0),
        basis=tuple(basis),
        coef=np.ascontiguousarray(coef),
        max_lag=max_lag,
        bound_scaled=float(d["divergence_bound_scaled"]),
        columns=columns,
        weight_columns=(),
        document=d,
    )
    spec = spec.with_weight_columns(weight_columns)
    env = d.get("envelope")
    return spec.with_envelope(EnvelopeLimits.from_dict(env, source)) if env else spec


def _monomial(text: str, index: Mapping[tuple[str, int], int]) -> tuple[int, ...]:
    if text == "1":
        return ()
    out: list[int] = []
    for part in text.split("*"):
        m = _FACTOR.match(part)
        if m is None:
            raise ModelError(f"cannot parse regressor {text!r} (factor {part!r})")
        sig = (m.group(1), int(m.group(2) or 0))
        if sig not in index:
            raise ModelError(f"regressor {text!r}: {part} is not a lagged signal of the model")
        out += [index[sig]] * int(m.group(3) or 1)
    return tuple(sorted(out))


def _columns(names: Sequence[str], derived: Mapping[str, str]) -> tuple[str, ...]:
    """Data columns behind ``names`` (a derived signal by the columns its expression reads)."""
    from .expressions import parse

    out: list[str] = []
    for n in names:
        for c in (parse(derived[n], n).columns if n in derived else (n,)):
            if c not in out:
                out.append(c)
    return tuple(out)


__all__ = ["EnvelopeLimits", "MODEL_SCHEMA", "SensorSpec", "Signal", "load_spec",
           "read_envelope", "read_json", "spec_from_dict"]
