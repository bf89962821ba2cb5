"""One reader for every TOML file of the project, with one wording of errors.

Scenarios, aircraft descriptions, channel mappings, fault tables and fit configurations are all
read through :func:`read_toml` and a :class:`Table`: typed getters that name the file and the
dotted key in every error, and :meth:`Table.done`, which refuses keys nobody read (a misspelt
key is an error, never a silent default). Every message has the form::

    <file>: key '<dotted.key>': <problem>
    <file>: missing key '<dotted.key>'
    <file>: unknown key '<dotted.key>' in [<table>] (known: a, b, c)

The getters only turn TOML values into typed ones; the ranges and the relations between keys
are the configuration dataclass's own (:mod:`aoa_vs.fields`), checked once when
:meth:`Table.make` builds it, and its errors are re-worded to name the file and the key. A
table of a new kind (say a scenario's ``[calibration]``) is read in one way::

    def parse_calibration(t: Table) -> CalibrationSpec:
        return t.make(CalibrationSpec, bias_deg=t.number("bias_deg", 0.0),
                      flights=t.strings("flights", ()))

and ``register_section("calibration", parse_calibration)`` plugs it into the scenario file
(:func:`aoa_vs.flightgen.scenario.register_section`).
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

from . import fields as fv
from .errors import ConfigError
from .fields import FieldError, Invalid

T = TypeVar("T")
_MISSING = object()


def read_toml(path: str | Path, what: str = "file",
              edit: Callable[[str], str] | None = None) -> Table:
    """Parse ``path`` into a :class:`Table`; a missing or malformed file is a ConfigError.

    ``edit`` rewrites the text before it is parsed (a scenario at a moved seed:
    :func:`aoa_vs.assess.seeds.seeded_toml`)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        text = path.read_text(encoding="utf-8")
        data = tomllib.loads(text if edit is None else edit(text))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    return Table(data, str(path))


class Table:
    """Typed, checked access to one TOML table (module docstring for the error wording).

    Getters take a ``default``; without one the key is required. Every key a getter (or
    :meth:`raw`) touches is marked as read; :meth:`done` raises on the rest.
    """

    def __init__(self, data: Mapping[str, Any], source: str, prefix: str = "") -> None:
        self.data = dict(data)
        self.source = source
        self.prefix = prefix
        self._seen: set[str] = set()
        self._asked: set[str] = set()  # every key a getter looked for (the known keys)

    # -- plumbing ---------------------------------------------------------------------------
    def key(self, name: str) -> str:
        """The dotted key of ``name`` in the file (``""``: this table's own key)."""
        return f"{self.prefix}{name}" if name else self.prefix[:-1]

    def where(self, name: str) -> str:
        """``<file>: key '<dotted.key>'``, for errors another module words (expressions)."""
        return f"{self.source}: key '{self.key(name)}'"

    def error(self, name: str, message: str) -> ConfigError:
        """The error for key ``name`` of this table."""
        return ConfigError(f"{self.where(name)}: {message}")

    def has(self, name: str) -> bool:
        self._asked.add(name)
        return name in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        """The value as parsed, unchecked (marks the key as read)."""
        if name not in self.data:
            return self._absent(name, default)
        self._seen.add(name)
        self._asked.add(name)
        return self.data[name]

    def done(self, known: Iterable[str] | None = None) -> None:
        """Refuse keys no getter read (or, with ``known``, keys outside ``known``); the error
        lists the keys the getters looked for."""
        allowed = self._seen if known is None else set(known)
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            where = f"[{self.prefix[:-1]}]" if self.prefix else "the top level"
            hint_keys = (self._seen | self._asked) if known is None else allowed
            hint = f" (known: {', '.join(sorted(hint_keys))})" if hint_keys else ""
            raise ConfigError(f"{self.source}: unknown key '{self.key(unknown[0])}' in "
                              f"{where}{hint}")

    def _get(self, name: str, default: Any, check: Callable[..., Any], *args: Any,
             **kw: Any) -> Any:
        if name not in self.data:
            return self._absent(name, default)
        try:
            return check(self.raw(name), *args, **kw)
        except Invalid as exc:
            raise self.error(name, str(exc)) from None

    def _absent(self, name: str, default: Any) -> Any:
        self._asked.add(name)
        if default is _MISSING:
            unread = [k for k in self.data if k not in self._seen]
            close = difflib.get_close_matches(name, unread, n=1, cutoff=0.8)  # a typo
            hint = f" (the file has '{self.key(close[0])}')" if close else ""
            raise ConfigError(f"{self.source}: missing key '{self.key(name)}'{hint}")
        return default

    # -- building the configuration object ----------------------------------------------------
    def make(self, cls: Callable[..., T], /, *, keys: Mapping[str, str] | None = None,
             **values: Any) -> T:
        """``cls(**values)`` after refusing unread keys; the object's own checks
        (:class:`~aoa_vs.fields.FieldError`) are re-worded to name the file and the key.

        ``keys`` maps a field to its key where the two differ (``""``: this table itself).
        """
        self.done()
        return self.checked(cls, keys=keys, **values)

    def checked(self, cls: Callable[..., T], /, *, keys: Mapping[str, str] | None = None,
                **values: Any) -> T:
        """:meth:`make` without :meth:`done`, for one of several objects a table holds."""
        try:
            return cls(**values)
        except FieldError as exc:
            raise self.error(_rekey(exc.field, keys), exc.problem) from None

    # -- scalars ----------------------------------------------------------------------------
    def number(self, name: str, default: Any = _MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False) -> float:
        return self._get(name, default, fv.as_number, lo, hi, lo_open)

    def integer(self, name: str, default: Any = _MISSING, *, lo: int | None = None,
                hi: int | None = None) -> int:
        return self._get(name, default, fv.as_integer, lo, hi)

    def string(self, name: str, default: Any = _MISSING,
               choices: Sequence[str] | None = None) -> str:
        return self._get(name, default, fv.as_string, choices)

    def boolean(self, name: str, default: Any = _MISSING) -> bool:
        return self._get(name, default, fv.as_boolean)

    def glob(self, name: str, default: Any = _MISSING) -> str:
        """A file-name glob (:func:`aoa_vs.fields.as_glob`)."""
        return self._get(name, default, fv.as_glob)

    # -- compounds --------------------------------------------------------------------------
    def range(self, name: str, default: Any = _MISSING, *, lo: float | None = None,
              hi: float | None = None, scalar: bool = False) -> tuple[float, float]:
        """``[min, max]`` with min <= max, both finite (and within ``lo``/``hi``); with
        ``scalar`` a single number ``x`` stands for ``[x, x]``."""
        return self._get(name, default, fv.as_range, lo, hi, scalar)

    def numbers(self, name: str, default: Any = _MISSING, *, length: int | None = None,
                lo: float | None = None, hi: float | None = None) -> tuple[float, ...]:
        """A list of finite numbers (exactly ``length`` of them when given)."""
        return self._get(name, default, fv.as_numbers, length, lo, hi)

    def integers(self, name: str, default: Any = _MISSING, *, lo: int | None = None,
                 hi: int | None = None) -> tuple[int, ...]:
        return self._get(name, default, fv.as_integers, lo, hi)

    def strings(self, name: str, default: Any = _MISSING, *, unique: bool = True,
                choices: Sequence[str] | None = None) -> tuple[str, ...]:
        """A list of strings (no repeats when ``unique``)."""
        return self._get(name, default, fv.as_strings, unique, choices)

    def globs(self, name: str, default: Any = _MISSING) -> tuple[str, ...]:
        """A list of file-name globs."""
        return self._get(name, default, _as_globs)

    def point(self, name: str, axes: Sequence[str] = ("x", "y", "z"),
              default: Any = _MISSING) -> tuple[float, ...]:
        """A sub-table of one number per axis, e.g. ``{ x_in = 1, y_in = 0, z_in = -2 }``:
        every axis required, no other key."""
        if name not in self.data:
            return self._absent(name, default)
        sub = self.table(name)
        out = tuple(sub.number(a) for a in axes)
        sub.done()
        return out

    def integer_or_table(self, name: str, default: Any = _MISSING, *,
                         lo: int | None = None, hi: int | None = None) -> int | dict[str, int]:
        """One integer, or a table name -> integer (e.g. one lag order for every input or one
        per input)."""
        if name not in self.data:
            return self._absent(name, default)
        if isinstance(self.data[name], Mapping):
            return self.integer_table(name, lo=lo, hi=hi)
        try:
            return fv.as_integer(self.raw(name), lo, hi)
        except Invalid:
            raise self.error(name, "expected an integer or a table name -> integer, got "
                                   f"{self.data[name]!r}") from None

    def integer_table(self, name: str, default: Any = _MISSING, *, lo: int | None = None,
                      hi: int | None = None) -> dict[str, int]:
        """A table name -> integer (errors name ``name.entry``)."""
        return self._map(name, default, lambda sub, k: sub.integer(k, lo=lo, hi=hi))

    def string_table(self, name: str, default: Any = _MISSING) -> dict[str, str]:
        """A table name -> string (errors name ``name.entry``)."""
        return self._map(name, default, lambda sub, k: sub.string(k))

    def _map(self, name: str, default: Any, get: Callable[[Table, str], Any]) -> dict[str, Any]:
        if name not in self.data:
            return self._absent(name, default)
        sub = self.table(name)
        return {k: get(sub, k) for k in sub.keys()}

    def table(self, name: str, *, required: bool = False) -> Table:
        """The sub-table ``name`` (empty when absent and not ``required``)."""
        if name not in self.data:
            self._asked.add(name)
            if required:
                raise ConfigError(f"{self.source}: missing table [{self.key(name)}]")
            return Table({}, self.source, f"{self.prefix}{name}.")
        v = self.raw(name)
        if not isinstance(v, Mapping):
            raise self.error(name, f"expected a table, got {v!r}")
        return Table(v, self.source, f"{self.prefix}{name}.")

    def tables(self, name: str) -> list[Table]:
        """An array of tables ``[[name]]`` (empty when absent)."""
        if name not in self.data:
            self._asked.add(name)
            return []
        v = self.raw(name)
        if not isinstance(v, list) or not all(isinstance(x, Mapping) for x in v):
            raise self.error(name, "expected an array of tables [[...]]")
        return [Table(x, self.source, f"{self.prefix}{name}[{i}].") for i, x in enumerate(v)]


def make_layered(cls: Callable[..., T], layers: Sequence[tuple[Table, Mapping[str, Any]]],
                 base: Table, *, keys: Mapping[str, str] | None = None) -> T:
    """``cls`` from the values several tables give in turn (later ones win, e.g. a mapping's
    ``[[overrides]]`` over its top level); a field error names the table that gave the field
    (``base`` for a field none gave)."""
    values: dict[str, Any] = {}
    origin: dict[str, Table] = {}
    for table, given in layers:
        values.update(given)
        origin.update(dict.fromkeys(given, table))
    if dataclasses.is_dataclass(cls):
        for f in dataclasses.fields(cls):
            required = f.default is dataclasses.MISSING is f.default_factory
            if required and f.init and f.name not in values:
                raise ConfigError(f"{base.source}: missing key "
                                  f"'{base.key(_rekey(f.name, keys))}'")
    try:
        return cls(**values)
    except FieldError as exc:
        table = origin.get(exc.field.partition(".")[0], base)
        raise table.error(_rekey(exc.field, keys), exc.problem) from None


def _rekey(field: str, keys: Mapping[str, str] | None) -> str:
    head, _, rest = field.partition(".")
    if not keys or head not in keys:
        return field
    new = keys[head]
    return f"{new}.{rest}" if new and rest else (new or rest)


def _as_globs(v: Any) -> tuple[str, ...]:
    try:
        return tuple(fv.as_glob(x) for x in fv.as_strings(v, unique=False))
    except Invalid as exc:
        raise Invalid(f"expected a list of file-name globs ({exc})") from None
