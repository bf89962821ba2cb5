"""The mapping file: how the channels of a family of flight logs become contract columns.

A mapping is a TOML file (see ``mappings/attas.toml`` and ``mappings/citation.toml``)::

    name = "attas"
    aircraft = "DLR ATTAS (VFW-614)"

    [source]                          # how to read the files (all keys optional)
    format = "auto"                   # auto (folder or suffix) | csv | ascii | mat | channels
    channel_names = ["T", "AXCG"]     # names of the columns of files without a header line
    encoding = "latin-1"              # text files
    delimiter = ","                   # csv
    variable = "data"                 # .mat: the variable holding the samples x channels array
    sample_rate_hz = 10.0             # gives the time where the log has no time channel, and
                                      # checks it where it has one
    ignore = ["*.md"]                 # channel folders: files that are not channels (globs)

    [constants]                       # names expressions may use besides channels
    wing_area_m2 = 30.0               # a value ...
    ramp_mass_kg = "ramp mass, kg"    # ... or a description only: each log needs a value (an
                                      # override or --set NAME=VALUE), else a one-line error

    [columns]                         # one entry per target column (name ends in its unit)
    time_s = { channel = "T", unit = "s" }
    theta_deg = { channel = 11, unit = "deg" }               # by 1-based position
    az_g = { expr = "-AZCG", unit = "m/s^2", note = "..." }  # an expression over channels
    qbar_psf = { expr = "0.5 * RHO * VTASCG**2", unit = "Pa" }

    [select]                          # which samples to import (optional)
    where = "ALT > 3000 and TAS > 90" # a condition over channels and constants
    min_duration_s = 60.0             # contiguous parts shorter than this are dropped

    [[overrides]]                     # per-log changes, applied in order when `match` fits
    match = "*.mat"                   # glob on the file (or channel folder) name
    columns.altitude_ft = { unit = "ft" }   # merged into the entry above
    constants.ramp_mass_kg = 6689.0

Column keys: ``channel`` (name or 1-based position) or ``expr``; ``unit`` (what the source
is in; the contract unit comes from the column name's suffix); optional ``note``, ``varies``
(the signal is expected to move: a constant channel is an error; default true for the paper's
inputs and targets except the stabilizer), ``optional`` (skip the column where the channel is
absent), ``range = [lo, hi]`` (plausible range in contract units, replaces the default),
``lowpass_hz`` (Butterworth low-pass of that cut-off, ``lowpass_order`` 2 by default, applied
after any resampling; causal, i.e. what an on-board sensor can do, unless ``zero_phase = true``
for post-flight reconstruction).
Channel names match exactly, else case-insensitively where that is unique (``GPS_long`` finds
``Gps_long``; the flight metadata records it). Each contiguous run of selected samples becomes
a flight, named as the parts of a log split at time gaps are (``<id>_part<k>``, numbered over
the parts kept).
An override may also set ``flight_id``, ``split_at_gaps``, ``[source]`` keys, ``constants``,
``select`` keys and ``[conditions]`` (known flight conditions, stored in the flight metadata).
A top-level ``[checks]`` table can switch off the cross-checks between columns
(``consistency = false``, e.g. for logs whose altitude is not a pressure or geometric height
the climb rate can use); the per-column checks always run.
"""

from __future__ import annotations

import fnmatch
import hashlib
import math
import re
import tomllib
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..dataset import REQUIRED_COLUMNS, unit_of
from ..errors import ConfigError, DataError
from .expr import Expression, parse_expression
from .units import dimension_of, get_unit

FORMATS = ("auto", "csv", "ascii", "mat", "channels")
_TOP_KEYS = {"name", "aircraft", "description", "source", "columns", "overrides", "conditions",
             "split_at_gaps", "checks", "constants", "select"}
#: Checks a mapping may switch off (``[checks] consistency = false``), each on by default.
CHECK_KEYS = ("consistency",)
_SOURCE_KEYS = {"format", "channel_names", "encoding", "delimiter", "variable", "sample_rate_hz",
                "ignore"}
_SELECT_KEYS = {"where", "min_duration_s"}
_COLUMN_KEYS = {"channel", "expr", "unit", "note", "varies", "optional", "range", "lowpass_hz",
                "lowpass_order", "zero_phase"}
_OVERRIDE_KEYS = {"match", "columns", "source", "conditions", "flight_id", "split_at_gaps",
                  "constants", "select"}
#: Columns expected to move during a manoeuvre (a constant one means a dead channel).
_VARYING_BY_DEFAULT = frozenset(REQUIRED_COLUMNS) - {"stabilizer_deg"}
_FLIGHT_ID_RE = re.compile(r"[^A-Za-z0-9_.-]+")
_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class SourceOptions:
    """How to read one file (see the module docstring)."""

    format: str = "auto"
    channel_names: tuple[str, ...] | None = None
    encoding: str = "latin-1"
    delimiter: str = ","
    variable: str | None = None
    sample_rate_hz: float | None = None
    ignore: tuple[str, ...] = ()


@dataclass(frozen=True)
class ColumnSpec:
    """Where one target column comes from, and in which unit."""

    name: str
    unit: str
    channel: str | int | None = None
    expr: Expression | None = None
    note: str | None = None
    varies: bool = False
    optional: bool = False
    range: tuple[float, float] | None = None
    lowpass_hz: float | None = None
    lowpass_order: int = 2
    zero_phase: bool = False

    @property
    def source_text(self) -> str:
        """The channel or expression, as written in the mapping."""
        if self.expr is not None:
            return self.expr.text
        return f"#{self.channel}" if isinstance(self.channel, int) else str(self.channel)

    def describe(self) -> dict[str, Any]:
        """What the flight metadata records about this column."""
        d: dict[str, Any] = {"from": self.source_text, "unit_from": self.unit,
                             "unit_to": unit_of(self.name)}
        d["kind"] = "expr" if self.expr is not None else "channel"
        if self.lowpass_hz is not None:
            d["lowpass"] = {"hz": self.lowpass_hz, "order": self.lowpass_order,
                            "zero_phase": self.zero_phase}
        if self.note:
            d["note"] = self.note
        return d


@dataclass(frozen=True)
class Selection:
    """Which samples of a log to import: ``where`` true, in runs of ``min_duration_s`` or more."""

    where: Expression
    min_duration_s: float = 0.0


@dataclass(frozen=True)
class Constant:
    """A named number for expressions: ``value`` (None: declared, each log must give one),
    where the value came from, and the mapping's description."""

    name: str
    value: float | None
    origin: str
    description: str | None = None


@dataclass(frozen=True)
class FileMapping:
    """The mapping as it applies to one file (overrides merged)."""

    source: SourceOptions
    columns: dict[str, ColumnSpec]
    flight_id: str
    split_at_gaps: bool = False
    conditions: dict[str, Any] = field(default_factory=dict)
    overrides: tuple[str, ...] = ()
    checks: dict[str, bool] = field(default_factory=lambda: dict.fromkeys(CHECK_KEYS, True))
    constants: dict[str, Constant] = field(default_factory=dict)
    select: Selection | None = None

    def with_constants(self, values: AbcMapping[str, float], origin: str) -> FileMapping:
        """A copy with ``values`` set (they win over the mapping's), e.g. from ``--set``."""
        merged = dict(self.constants)
        for name, value in values.items():
            old = merged.get(name)
            merged[name] = Constant(name, float(value), origin,
                                    old.description if old is not None else None)
        return replace(self, constants=merged)


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file. Use :func:`load_mapping` or :meth:`from_dict`."""

    name: str
    aircraft: str
    raw: dict[str, Any]
    path: str | None = None
    sha256: str | None = None
    description: str | None = None

    @classmethod
    def from_dict(cls, d: AbcMapping[str, Any], source: str = "<mapping>",
                  sha256: str | None = None) -> Mapping:
        """Validate a mapping given as a dict (the parsed TOML); errors name the key."""
        d = dict(d)
        _unknown(d, _TOP_KEYS, source, "")
        if "columns" not in d or not isinstance(d["columns"], dict):
            raise ConfigError(f"{source}: missing table [columns]")
        overrides = d.get("overrides", [])
        if not isinstance(overrides, list):
            raise ConfigError(f"{source}: 'overrides' must be an array of tables [[overrides]]")
        for i, ov in enumerate(overrides):
            where = f"overrides[{i}]"
            if not isinstance(ov, dict):
                raise ConfigError(f"{source}: {where} must be a table")
            _unknown(ov, _OVERRIDE_KEYS, source, where + ".")
            if not isinstance(ov.get("match"), str):
                raise ConfigError(f"{source}: {where}.match must be a glob string")
        name = str(d.get("name", Path(source).stem))
        m = cls(name=name, aircraft=str(d.get("aircraft", name)), raw=d,
                path=None if source.startswith("<") else source, sha256=sha256,
                description=d.get("description"))
        # Resolve once for a file no override matches, and once per override, so every
        # mistake surfaces at load time with its key.
        m.resolve("")
        for ov in overrides:
            m.resolve(ov["match"].replace("*", "x").replace("?", "x"))
        return m

    @property
    def source(self) -> str:
        return self.path or f"<mapping {self.name}>"

    def resolve(self, filename: str) -> FileMapping:
        """The mapping for file ``filename`` (a name or path): base plus matching overrides."""
        base_name = Path(filename).name
        src = dict(self.raw.get("source", {}))
        cols = {k: dict(v) if isinstance(v, dict) else v
                for k, v in self.raw["columns"].items()}
        conditions = dict(self.raw.get("conditions", {}))
        flight_id = _FLIGHT_ID_RE.sub("_", Path(base_name).stem) or "flight"
        split_at_gaps = self.raw.get("split_at_gaps", False)
        constants = _constants(self.raw.get("constants", {}), "mapping", self.source,
                               "constants", {})
        select = _table(self.raw.get("select", {}), self.source, "select")
        matched: list[str] = []
        for i, ov in enumerate(self.raw.get("overrides", [])):
            if not fnmatch.fnmatchcase(base_name, ov["match"]):
                continue
            matched.append(ov["match"])
            src.update(ov.get("source", {}))
            conditions.update(ov.get("conditions", {}))
            constants = _constants(ov.get("constants", {}), f"override {ov['match']!r}",
                                   self.source, f"overrides[{i}].constants", constants)
            select.update(_table(ov.get("select", {}), self.source, f"overrides[{i}].select"))
            if "flight_id" in ov:
                flight_id = str(ov["flight_id"])
            split_at_gaps = ov.get("split_at_gaps", split_at_gaps)
            ov_cols = ov.get("columns", {})
            if not isinstance(ov_cols, dict):
                raise ConfigError(f"{self.source}: overrides[{i}].columns must be a table")
            for col, entry in ov_cols.items():
                if not isinstance(entry, dict):
                    raise ConfigError(f"{self.source}: overrides[{i}].columns.{col} must be a "
                                      "table")
                merged = dict(cols.get(col, {}))
                if "channel" in entry:
                    merged.pop("expr", None)
                if "expr" in entry:
                    merged.pop("channel", None)
                merged.update(entry)
                cols[col] = merged
        if not isinstance(split_at_gaps, bool):
            raise ConfigError(f"{self.source}: split_at_gaps must be true or false")
        checks = self.raw.get("checks", {})
        if not isinstance(checks, dict):
            raise ConfigError(f"{self.source}: [checks] must be a table")
        _unknown(checks, set(CHECK_KEYS), self.source, "checks.")
        for key, value in checks.items():
            if not isinstance(value, bool):
                raise ConfigError(f"{self.source}: checks.{key} must be true or false")
        missing = [c for c in REQUIRED_COLUMNS if c not in cols]
        if missing:
            raise ConfigError(f"{self.source}: [columns] lacks contract column(s) "
                              f"{', '.join(missing)}")
        return FileMapping(
            source=_source_options(src, self.source),
            columns={c: _column_spec(c, e, self.source) for c, e in cols.items()},
            flight_id=flight_id,
            split_at_gaps=split_at_gaps,
            conditions=conditions,
            overrides=tuple(matched),
            checks={**dict.fromkeys(CHECK_KEYS, True), **checks},
            constants=constants,
            select=_selection(select, self.source),
        )

    def constant_names(self, declared_only: bool = False) -> set[str]:
        """Every name ``--set`` may give: the declared constants (``[constants]`` and the
        overrides') and, unless ``declared_only``, the bare names the expressions read (a name
        no log has as a channel must be a constant)."""
        names: set[str] = set()
        for t in [self.raw, *self.raw.get("overrides", [])]:
            names.update(t.get("constants", {}))
            if not declared_only:
                names.update(_expression_names(t.get("columns", {}), t.get("select", {})))
        return names


def _table(d: Any, source: str, where: str) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise ConfigError(f"{source}: {where} must be a table")
    return dict(d)


def _constants(d: Any, origin: str, source: str, where: str,
               base: dict[str, Constant]) -> dict[str, Constant]:
    """``base`` updated by the ``[constants]`` table ``d``: name = number, or = "description"
    (declared without a value, only at the top level)."""
    from .expr import CONSTANTS

    out = dict(base)
    for name, value in _table(d, source, where).items():
        key = f"{where}.{name}"
        if not _NAME_RE.fullmatch(name):
            raise ConfigError(f"{source}: {key}: a constant's name must be an identifier")
        if name in CONSTANTS:
            raise ConfigError(f"{source}: {key}: {name!r} is a built-in constant")
        old = out.get(name)
        if isinstance(value, str) and origin == "mapping":
            out[name] = Constant(name, None, origin, value)
        elif isinstance(value, int | float) and not isinstance(value, bool) \
                and math.isfinite(value):
            out[name] = Constant(name, float(value), origin,
                                 old.description if old is not None else None)
        else:
            what = "a finite number or a description string" if origin == "mapping" else \
                "a finite number"
            raise ConfigError(f"{source}: {key} must be {what}, got {value!r}")
    return out


def _selection(d: dict[str, Any], source: str) -> Selection | None:
    if not d:
        return None
    _unknown(d, _SELECT_KEYS, source, "select.")
    if not isinstance(d.get("where"), str):
        raise ConfigError(f"{source}: select.where must be a condition string, e.g. "
                          "\"ALT > 3000 and TAS > 100\"")
    minimum = d.get("min_duration_s", 0.0)
    if isinstance(minimum, bool) or not isinstance(minimum, int | float) or minimum < 0:
        raise ConfigError(f"{source}: select.min_duration_s must be a number of seconds >= 0")
    where = parse_expression(d["where"], f"{source}: select.where", condition=True)
    return Selection(where=where, min_duration_s=float(minimum))


def _expression_names(columns: Any, select: Any) -> set[str]:
    texts = [(e["expr"], False) for e in columns.values() if isinstance(e, dict) and "expr" in e
             ] if isinstance(columns, dict) else []
    if isinstance(select, dict) and isinstance(select.get("where"), str):
        texts.append((select["where"], True))
    names: set[str] = set()
    for text, condition in texts:
        expr = parse_expression(text, "", condition=condition)  # checked when resolved
        names.update(c for c in expr.channels if isinstance(c, str))
    return names


def load_mapping(path: str | Path) -> Mapping:
    """Read and validate a mapping TOML file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such mapping file")
    raw = path.read_bytes()
    try:
        d = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    return Mapping.from_dict(d, str(path), sha256=hashlib.sha256(raw).hexdigest())


def _unknown(d: AbcMapping[str, Any], allowed: set[str], source: str, prefix: str) -> None:
    extra = sorted(set(d) - allowed)
    if extra:
        raise ConfigError(f"{source}: unknown key {prefix}{extra[0]} "
                          f"(allowed: {', '.join(sorted(allowed))})")


def _source_options(d: dict[str, Any], source: str) -> SourceOptions:
    _unknown(d, _SOURCE_KEYS, source, "source.")
    fmt = d.get("format", "auto")
    if fmt not in FORMATS:
        raise ConfigError(f"{source}: source.format {fmt!r} is not one of {', '.join(FORMATS)}")
    names = d.get("channel_names")
    if names is not None:
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise ConfigError(f"{source}: source.channel_names must be a list of strings")
        if len(set(names)) != len(names):
            dup = next(n for n in names if names.count(n) > 1)
            raise ConfigError(f"{source}: source.channel_names lists {dup!r} twice")
        names = tuple(names)
    for key in ("encoding", "delimiter", "variable"):
        if key in d and not isinstance(d[key], str):
            raise ConfigError(f"{source}: source.{key} must be a string")
    rate = d.get("sample_rate_hz")
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, int | float)
                             or not math.isfinite(rate) or rate <= 0):
        raise ConfigError(f"{source}: source.sample_rate_hz must be a positive number of Hz")
    ignore = d.get("ignore", [])
    if not isinstance(ignore, list) or not all(isinstance(g, str) for g in ignore):
        raise ConfigError(f"{source}: source.ignore must be a list of file-name globs")
    return replace(SourceOptions(), **{**d, "channel_names": names, "ignore": tuple(ignore),
                                       "sample_rate_hz": None if rate is None else float(rate)})


def _column_spec(name: str, e: Any, source: str) -> ColumnSpec:
    where = f"columns.{name}"
    if not isinstance(e, dict):
        raise ConfigError(f"{source}: {where} must be a table like {{ channel = ..., unit = ... }}")
    _unknown(e, _COLUMN_KEYS, source, where + ".")
    try:
        target_unit = unit_of(name)
    except DataError as exc:
        raise ConfigError(f"{source}: {where}: {exc}") from None
    if ("channel" in e) == ("expr" in e):
        raise ConfigError(f"{source}: {where} needs exactly one of 'channel' or 'expr'")
    channel = e.get("channel")
    if channel is not None and (isinstance(channel, bool)
                                or not isinstance(channel, str | int)
                                or (isinstance(channel, int) and channel < 1)):
        raise ConfigError(f"{source}: {where}.channel must be a name or a 1-based position")
    expr = parse_expression(e["expr"], f"{source}: {where}.expr") if "expr" in e else None
    if "unit" not in e:
        raise ConfigError(f"{source}: {where}.unit is missing (the unit the source is in)")
    try:
        unit = get_unit(e["unit"]).name
        if dimension_of(unit) != dimension_of(target_unit):
            raise ConfigError(f"{unit} is a {dimension_of(unit)}, {name} needs a "
                              f"{dimension_of(target_unit)}")
    except ConfigError as exc:
        raise ConfigError(f"{source}: {where}.unit: {exc}") from None
    rng = e.get("range")
    if rng is not None:
        if (not isinstance(rng, list) or len(rng) != 2
                or not all(isinstance(v, int | float) for v in rng) or rng[0] >= rng[1]):
            raise ConfigError(f"{source}: {where}.range must be [low, high] with low < high")
        rng = (float(rng[0]), float(rng[1]))
    lowpass = e.get("lowpass_hz")
    if lowpass is not None and (isinstance(lowpass, bool) or not isinstance(lowpass, int | float)
                                or lowpass <= 0):
        raise ConfigError(f"{source}: {where}.lowpass_hz must be a positive number of Hz")
    order = e.get("lowpass_order", 2)
    if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
        raise ConfigError(f"{source}: {where}.lowpass_order must be an integer 1..8")
    for key in ("varies", "optional", "zero_phase"):
        if key in e and not isinstance(e[key], bool):
            raise ConfigError(f"{source}: {where}.{key} must be true or false")
    if name in REQUIRED_COLUMNS and e.get("optional", False):
        raise ConfigError(f"{source}: {where} is a required contract column, cannot be optional")
    return ColumnSpec(
        name=name, unit=unit, channel=channel, expr=expr,
        note=str(e["note"]) if "note" in e else None,
        varies=e.get("varies", name in _VARYING_BY_DEFAULT),
        optional=e.get("optional", False),
        range=rng,
        lowpass_hz=float(lowpass) if lowpass is not None else None,
        lowpass_order=order,
        zero_phase=e.get("zero_phase", False),
    )

