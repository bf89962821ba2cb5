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

The dataclasses below check their own values on construction (:mod:`aoa_vs.fields`); the file
is read through :mod:`aoa_vs.tomlfile`, so every mistake names the file and the dotted key (an
override's own key, ``overrides[1].columns.az_g.unit``, where the override gave the value).
"""

from __future__ import annotations

import fnmatch
import hashlib
import re
from collections.abc import Mapping as AbcMapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..dataset import REQUIRED_COLUMNS, unit_of
from ..errors import ConfigError, DataError
from ..fields import Fields, Invalid, as_boolean, as_glob
from ..tomlfile import Table, make_layered, read_toml
from .expr import CONSTANTS, Expression, parse_expression
from .units import dimension_of, get_unit

FORMATS = ("auto", "csv", "ascii", "mat", "channels")
#: Checks a mapping may switch off (``[checks] consistency = false``), each on by default.
CHECK_KEYS = ("consistency",)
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

    def __post_init__(self) -> None:
        f = Fields(self)
        f.string("format", FORMATS)
        if self.channel_names is not None:
            f.strings("channel_names")
        f.string("encoding")
        f.string("delimiter")
        f.string("variable", optional=True)
        f.number("sample_rate_hz", 0.0, lo_open=True, optional=True)
        for glob in f.strings("ignore", unique=False):
            try:
                as_glob(glob)
            except Invalid as exc:
                raise f.error("ignore", str(exc)) from None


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

    def __post_init__(self) -> None:
        f = Fields(self)
        name = f.string("name")
        try:
            target_unit = unit_of(name)
        except DataError as exc:
            raise f.error("name", str(exc)) from None
        f.that((self.channel is None) != (self.expr is None), "channel",
               "needs exactly one of 'channel' or 'expr'")
        ch = self.channel
        f.that(ch is None or isinstance(ch, str)
               or (isinstance(ch, int) and not isinstance(ch, bool) and ch >= 1), "channel",
               f"expected a channel name or a 1-based position, got {ch!r}")
        f.instance("expr", Expression, optional=True)
        unit = f.string("unit")
        try:
            have, need = dimension_of(unit), dimension_of(target_unit)
        except ConfigError as exc:
            raise f.error("unit", str(exc)) from None
        f.that(have == need, "unit", f"{unit} is {_a(have)}, {name} needs {_a(need)}")
        f.string("note", optional=True)
        for key in ("varies", "optional", "zero_phase"):
            f.boolean(key)
        f.that(not (self.optional and name in REQUIRED_COLUMNS), "optional",
               f"{name} is a required contract column, cannot be optional")
        lo_hi = f.range("range", optional=True)
        f.that(lo_hi is None or lo_hi[0] < lo_hi[1], "range",
               "expected [low, high] with low < high")
        f.number("lowpass_hz", 0.0, lo_open=True, optional=True)
        f.integer("lowpass_order", 1, 8)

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


def _a(word: str) -> str:
    return f"{'an' if word[:1] in 'aeiou' else 'a'} {word}"


@dataclass(frozen=True)
class Selection:
    """Which samples of a log to import: ``where`` true, in runs of ``min_duration_s`` or more."""

    where: Expression
    min_duration_s: float = 0.0

    def __post_init__(self) -> None:
        f = Fields(self)
        where = f.instance("where", Expression)
        f.that(where.condition, "where", f"{where.text!r} is not a condition")
        f.number("min_duration_s", 0.0)


@dataclass(frozen=True)
class Constant:
    """A named number for expressions: ``value`` (None: declared, each log must give one),
    where the value came from, and the mapping's description."""

    name: str
    value: float | None
    origin: str
    description: str | None = None

    def __post_init__(self) -> None:
        f = Fields(self)
        name = f.string("name")
        f.that(bool(_NAME_RE.fullmatch(name)), "name", "a constant's name must be an identifier")
        f.that(name not in CONSTANTS, "name", f"{name!r} is a built-in constant")
        f.number("value", optional=True)
        f.string("origin")
        f.string("description", optional=True)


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

    def __post_init__(self) -> None:
        f = Fields(self)
        f.instance("source", SourceOptions)
        columns = f.mapping("columns")
        for name, spec in columns.items():
            f.that(isinstance(spec, ColumnSpec) and spec.name == name, f"columns.{name}",
                   f"expected the ColumnSpec of {name}, got {spec!r}")
        missing = [c for c in REQUIRED_COLUMNS if c not in columns]
        f.that(not missing, "columns", f"lacks contract column(s) {', '.join(missing)}")
        f.string("flight_id", nonempty=True)
        f.boolean("split_at_gaps")
        f.mapping("conditions")
        f.strings("overrides", unique=False)
        f.mapping("checks")
        f.keys("checks", CHECK_KEYS)
        for key in self.checks:
            f.item("checks", key, as_boolean)
        for name, c in f.mapping("constants").items():
            f.that(isinstance(c, Constant) and c.name == name, f"constants.{name}",
                   f"expected the Constant {name}, got {c!r}")
        f.instance("select", Selection, optional=True)

    def with_constants(self, values: AbcMapping[str, float], origin: str) -> FileMapping:
        """A copy with ``values`` set (they win over the mapping's), e.g. from ``--set``."""
        merged = dict(self.constants)
        for name, value in values.items():
            old = merged.get(name)
            merged[name] = Constant(name, float(value), origin,
                                    old.description if old is not None else None)
        return replace(self, constants=merged)


# --- the file: one layer for the top level and one per [[overrides]] entry -----------------

@dataclass(frozen=True)
class _Layer:
    """The keys one table of a mapping gives (the top level, or an override), typed, with the
    tables they came from (so that an error names the key that gave the value)."""

    table: Table
    match: str | None  # None: the top level, which applies to every file
    source: tuple[Table, dict[str, Any]]
    columns: dict[str, tuple[Table, dict[str, Any]]]
    constants: dict[str, Constant]
    select: tuple[Table, dict[str, Any]]
    conditions: dict[str, Any]
    flight_id: str | None
    split_at_gaps: bool | None


@dataclass(frozen=True)
class Mapping:
    """A parsed mapping file. Use :func:`load_mapping` or :meth:`from_dict`."""

    name: str
    aircraft: str
    layers: tuple[_Layer, ...] = field(repr=False)
    checks: dict[str, bool] = field(default_factory=dict)
    path: str | None = None
    sha256: str | None = None
    description: str | None = None

    @classmethod
    def from_dict(cls, d: AbcMapping[str, Any], source: str = "<mapping>",
                  sha256: str | None = None) -> Mapping:
        """Validate a mapping given as a dict (the parsed TOML); errors name the key."""
        return read_mapping(Table(d, source), sha256)

    @property
    def source(self) -> str:
        return self.path or f"<mapping {self.name}>"

    def resolve(self, filename: str) -> FileMapping:
        """The mapping for file ``filename`` (a name or path): base plus matching overrides."""
        base_name = Path(filename).name
        layers = [x for x in self.layers
                  if x.match is None or fnmatch.fnmatchcase(base_name, x.match)]
        top = self.layers[0]
        constants: dict[str, Constant] = {}
        conditions: dict[str, Any] = {}
        for x in layers:
            conditions.update(x.conditions)
            for name, c in x.constants.items():
                old = constants.get(name)
                keep = c.description is None and old is not None
                constants[name] = replace(c, description=old.description) if keep else c
        given = [(x.table, {k: v for k, v in (("flight_id", x.flight_id),
                                              ("split_at_gaps", x.split_at_gaps))
                            if v is not None}) for x in layers]
        selects = [x.select for x in layers if x.select[1]]
        return make_layered(FileMapping, [(top.table, {
            "source": make_layered(SourceOptions, [x.source for x in layers], top.source[0]),
            "columns": _columns(layers),
            "flight_id": _FLIGHT_ID_RE.sub("_", Path(base_name).stem) or "flight",
            "conditions": conditions,
            "overrides": tuple(x.match for x in layers[1:]),
            "checks": {**dict.fromkeys(CHECK_KEYS, True), **self.checks},
            "constants": constants,
            "select": make_layered(Selection, selects, selects[0][0]) if selects else None,
        }), *given], top.table)

    def constant_names(self, declared_only: bool = False) -> set[str]:
        """Every name ``--set`` may give: the declared constants (``[constants]`` and the
        overrides') and, unless ``declared_only``, the bare names the expressions read (a name
        no log has as a channel must be a constant)."""
        names: set[str] = set()
        for x in self.layers:
            names.update(x.constants)
            if not declared_only:
                exprs = [e["expr"] for _, e in x.columns.values() if "expr" in e]
                if "where" in x.select[1]:
                    exprs.append(x.select[1]["where"])
                names.update(c for e in exprs for c in e.channels if isinstance(c, str))
        return names


def _columns(layers: list[_Layer]) -> dict[str, ColumnSpec]:
    """Every column's spec: its entries in the layers merged in order (a later ``channel``
    replaces an earlier ``expr`` and the other way round)."""
    out: dict[str, ColumnSpec] = {}
    names = list(dict.fromkeys(n for x in layers for n in x.columns))
    for name in names:
        parts: list[tuple[Table, dict[str, Any]]] = []
        for x in layers:
            if name not in x.columns:
                continue
            table, entry = x.columns[name]
            for a, b in (("channel", "expr"), ("expr", "channel")):
                if a in entry:
                    parts = [(t, {k: v for k, v in e.items() if k != b}) for t, e in parts]
            parts.append((table, entry))
        base = parts[0][0]
        defaults = {"name": name, "varies": name in _VARYING_BY_DEFAULT}
        out[name] = make_layered(ColumnSpec, [(base, defaults), *parts], base,
                                 keys={"name": ""})
    return out


def load_mapping(path: str | Path) -> Mapping:
    """Read and validate a mapping TOML file."""
    path = Path(path)
    table = read_toml(path, "mapping file")
    return read_mapping(table, hashlib.sha256(path.read_bytes()).hexdigest())


def read_mapping(top: Table, sha256: str | None = None) -> Mapping:
    """The mapping of a TOML :class:`~aoa_vs.tomlfile.Table` (its top level)."""
    source = top.source
    name = top.string("name", Path(source).stem)
    layers = [_layer(top, None)]
    for ov in top.tables("overrides"):
        layers.append(_layer(ov, ov.glob("match")))
        ov.done()
    t = top.table("checks")
    checks = {k: t.boolean(k) for k in CHECK_KEYS if t.has(k)}
    t.done()
    m = Mapping(name=name, aircraft=top.string("aircraft", name), layers=tuple(layers),
                checks=checks, path=None if source.startswith("<") else source, sha256=sha256,
                description=top.string("description", None))
    if not top.has("columns"):
        raise ConfigError(f"{source}: missing table [columns]")
    top.done()
    # Resolve once for a file no override matches, and once per override, so every
    # mistake surfaces at load time with its key.
    m.resolve("")
    for x in layers[1:]:
        m.resolve(x.match.replace("*", "x").replace("?", "x"))
    return m


#: How each [source] key is read (the values are checked by SourceOptions itself).
_SOURCE_GETTERS = {
    "format": Table.string, "encoding": Table.string, "delimiter": Table.string,
    "variable": Table.string, "sample_rate_hz": Table.number, "ignore": Table.globs,
    "channel_names": lambda t, k: t.strings(k, unique=False),
}


def _layer(t: Table, match: str | None) -> _Layer:
    s = t.table("source")
    source = {k: get(s, k) for k, get in _SOURCE_GETTERS.items() if s.has(k)}
    s.done()
    c = t.table("columns")
    columns = {name: _column(c.table(name)) for name in c.keys()}
    c.done()
    sel = t.table("select")
    select = {}
    if sel.has("where"):
        select["where"] = parse_expression(sel.string("where"), sel.where("where"),
                                           condition=True)
    if sel.has("min_duration_s"):
        select["min_duration_s"] = sel.number("min_duration_s")
    sel.done()
    return _Layer(table=t, match=match, source=(s, source), columns=columns,
                  constants=_constants(t.table("constants"), match), select=(sel, select),
                  conditions=dict(t.table("conditions").data),
                  flight_id=t.string("flight_id", None) if match is not None else None,
                  split_at_gaps=t.boolean("split_at_gaps", None))


def _column(e: Table) -> tuple[Table, dict[str, Any]]:
    """The keys one ``columns.<name>`` entry gives, typed."""
    out: dict[str, Any] = {}
    if e.has("channel"):
        out["channel"] = e.raw("channel")  # a name or a 1-based position: ColumnSpec checks
    if e.has("expr"):
        out["expr"] = parse_expression(e.string("expr"), e.where("expr"))
    if e.has("unit"):
        try:
            out["unit"] = get_unit(e.string("unit")).name
        except ConfigError as exc:
            raise e.error("unit", str(exc)) from None
    for key, get in (("note", e.string), ("range", e.range), ("lowpass_hz", e.number),
                     ("lowpass_order", e.integer), ("varies", e.boolean),
                     ("optional", e.boolean), ("zero_phase", e.boolean)):
        if e.has(key):
            out[key] = get(key)
    e.done()
    return e, out


def _constants(t: Table, match: str | None) -> dict[str, Constant]:
    """A ``[constants]`` table: name = number, or = "description" (declared without a value,
    only at the top level)."""
    origin = "mapping" if match is None else f"override {match!r}"
    out = {}
    for name in t.keys():
        v = t.raw(name)
        if isinstance(v, str) and match is None:
            value, description = None, v
        elif match is None and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise t.error(name, f"expected a finite number or a description string, got {v!r}")
        else:
            value, description = t.number(name), None
        out[name] = t.checked(Constant, keys=dict.fromkeys(("name", "value"), name), name=name,
                              value=value, origin=origin, description=description)
    t.done()
    return out
