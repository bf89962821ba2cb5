"""One reader for every TOML file of the project, with one wording of errors.

Scenarios, aircraft descriptions, channel mappings, fault tables and fit configurations are all
read through :func:`read_toml` and a :class:`Table`: typed getters that name the file and the
dotted key in every error, range checks, and :meth:`Table.done`, which refuses keys nobody
read (a misspelt key is an error, never a silent default). Every message has the form::

    <file>: key '<dotted.key>': <problem>
    <file>: missing key '<dotted.key>'
    <file>: unknown key '<dotted.key>' in [<table>] (known: a, b, c)
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from .errors import ConfigError

_MISSING = object()


def read_toml(path: str | Path, what: str = "file") -> Table:
    """Parse ``path`` into a :class:`Table`; a missing or malformed file is a ConfigError."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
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

    # -- plumbing ---------------------------------------------------------------------------
    def key(self, name: str) -> str:
        return f"{self.prefix}{name}"

    def error(self, name: str, message: str) -> ConfigError:
        """The error for key ``name`` of this table."""
        return ConfigError(f"{self.source}: key '{self.key(name)}': {message}")

    def has(self, name: str) -> bool:
        return name in self.data

    def keys(self) -> list[str]:
        return list(self.data)

    def raw(self, name: str, default: Any = _MISSING) -> Any:
        """The value as parsed, unchecked (marks the key as read)."""
        if name not in self.data:
            if default is _MISSING:
                raise ConfigError(f"{self.source}: missing key '{self.key(name)}'")
            return default
        self._seen.add(name)
        return self.data[name]

    def done(self, known: Iterable[str] | None = None) -> None:
        """Refuse keys no getter read (or, with ``known``, keys outside ``known``)."""
        allowed = self._seen if known is None else set(known)
        unknown = sorted(set(self.data) - allowed)
        if unknown:
            where = f"[{self.prefix[:-1]}]" if self.prefix else "the top level"
            hint = f" (known: {', '.join(sorted(allowed))})" if allowed else ""
            raise ConfigError(f"{self.source}: unknown key '{self.key(unknown[0])}' in "
                              f"{where}{hint}")

    # -- scalars ----------------------------------------------------------------------------
    def number(self, name: str, default: Any = _MISSING, *, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False) -> float:
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.error(name, f"expected a finite number, got {v!r}")
        self._check_range(name, float(v), lo, hi, lo_open)
        return float(v)

    def integer(self, name: str, default: Any = _MISSING, *, lo: int | None = None,
                hi: int | None = None) -> int:
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(name, f"expected an integer, got {v!r}")
        self._check_range(name, v, lo, hi, False)
        return v

    def string(self, name: str, default: Any = _MISSING,
               choices: Sequence[str] | None = None) -> str:
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if not isinstance(v, str):
            raise self.error(name, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.error(name, f"{v!r} is not one of {', '.join(choices)}")
        return v

    def boolean(self, name: str, default: Any = _MISSING) -> bool:
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if not isinstance(v, bool):
            raise self.error(name, f"expected true or false, got {v!r}")
        return v

    # -- compounds --------------------------------------------------------------------------
    def range(self, name: str, default: Any = _MISSING, *, lo: float | None = None,
              hi: float | None = None) -> tuple[float, float]:
        """``[min, max]`` with min <= max, both finite (and within ``lo``/``hi``)."""
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if (not isinstance(v, list) or len(v) != 2
                or any(isinstance(x, bool) or not isinstance(x, int | float) for x in v)):
            raise self.error(name, f"expected [min, max], got {v!r}")
        a, b = float(v[0]), float(v[1])
        if not (math.isfinite(a) and math.isfinite(b)):
            raise self.error(name, f"expected finite numbers, got {v!r}")
        if a > b:
            raise self.error(name, f"min {a:g} is larger than max {b:g}")
        self._check_range(name, a, lo, hi, False)
        self._check_range(name, b, lo, hi, False)
        return (a, b)

    def strings(self, name: str, default: Any = _MISSING, *, unique: bool = True,
                choices: Sequence[str] | None = None) -> tuple[str, ...]:
        """A list of strings (no repeats when ``unique``)."""
        if name not in self.data:
            return self._absent(name, default)
        v = self.raw(name)
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise self.error(name, f"expected a list of strings, got {v!r}")
        if unique and len(set(v)) != len(v):
            dup = next(x for x in v if v.count(x) > 1)
            raise self.error(name, f"{dup!r} is listed twice")
        if choices is not None:
            bad = [x for x in v if x not in choices]
            if bad:
                raise self.error(name, f"{bad[0]!r} is not one of {', '.join(choices)}")
        return tuple(v)

    def table(self, name: str, *, required: bool = False) -> Table:
        """The sub-table ``name`` (empty when absent and not ``required``)."""
        if name not in self.data:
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
            return []
        v = self.raw(name)
        if not isinstance(v, list) or not all(isinstance(x, Mapping) for x in v):
            raise self.error(name, "expected an array of tables [[...]]")
        return [Table(x, self.source, f"{self.prefix}{name}[{i}].") for i, x in enumerate(v)]

    def _absent(self, name: str, default: Any) -> Any:
        if default is _MISSING:
            raise ConfigError(f"{self.source}: missing key '{self.key(name)}'")
        return default

    def _check_range(self, name: str, v: float, lo: float | None, hi: float | None,
                     lo_open: bool) -> None:
        if lo is not None and (v < lo or (lo_open and v == lo)):
            raise self.error(name, f"{v:g} is out of range (must be {'>' if lo_open else '>='}"
                                   f" {lo:g})")
        if hi is not None and v > hi:
            raise self.error(name, f"{v:g} is out of range (must be <= {hi:g})")
