"""Checks of configuration values, shared by the TOML reader and the dataclasses' constructors.

Every configuration dataclass (scenario, aircraft description, mapping, fault campaign, fit
configuration) validates itself on construction, so an object built in Python with a negative
duration or an inverted range fails where it is made, not in the middle of a campaign::

    @dataclass(frozen=True)
    class Window:
        start_s: float = 0.0
        span_hz: tuple[float, float] = (0.1, 2.0)

        def __post_init__(self) -> None:
            f = Fields(self)
            f.number("start_s", 0.0)            # a finite number >= 0, stored as a float
            f.range("span_hz", 0.0, 25.0)       # [min, max], min <= max, stored as a tuple

A failed check raises :class:`FieldError`, which names the class and the field::

    Window: key 'start_s': -1 is out of range (must be >= 0)

Read from a file (:meth:`aoa_vs.tomlfile.Table.make`), the same error names the file and the
dotted key instead (``s.toml: key 'analysis.window.start_s': ...``). The ``as_*``
functions are the value checks themselves; :class:`aoa_vs.tomlfile.Table`'s getters use them
too, so a type or a range is worded and checked in one place.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

from .errors import ConfigError


class Invalid(ValueError):
    """A value failed a check; the message says how (the caller names the key)."""


class FieldError(ConfigError):
    """A configuration object's field is invalid: ``owner: key 'field': problem``.

    ``field`` is dotted below the object (``regimes.landing.kcas``); a file reader that built
    the object replaces ``owner`` by the file and prefixes the table's own key.
    """

    def __init__(self, field: str, problem: str, owner: str = "") -> None:
        self.field, self.problem, self.owner = field, problem, owner
        where = f"{owner}: " if owner else ""
        super().__init__(f"{where}key '{field}': {problem}")


# -- value checks (return the normalised value or raise Invalid) ------------------------------

def check_range(v: float, lo: float | None = None, hi: float | None = None,
                lo_open: bool = False) -> None:
    """``lo <= v <= hi`` (``lo < v`` with ``lo_open``); either bound may be None."""
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise Invalid(f"{v:g} is out of range (must be {'>' if lo_open else '>='} {lo:g})")
    if hi is not None and v > hi:
        raise Invalid(f"{v:g} is out of range (must be <= {hi:g})")


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def as_number(v: Any, lo: float | None = None, hi: float | None = None,
              lo_open: bool = False) -> float:
    """A finite number (int or float, not bool) as a float, within the bounds."""
    if not _is_number(v) or not math.isfinite(v):
        raise Invalid(f"expected a finite number, got {v!r}")
    check_range(float(v), lo, hi, lo_open)
    return float(v)


def as_integer(v: Any, lo: int | None = None, hi: int | None = None) -> int:
    """An integer (not bool) within the bounds."""
    if isinstance(v, bool) or not isinstance(v, int):
        raise Invalid(f"expected an integer, got {v!r}")
    check_range(v, lo, hi)
    return int(v)


def as_boolean(v: Any) -> bool:
    if not isinstance(v, bool):
        raise Invalid(f"expected true or false, got {v!r}")
    return v


def as_string(v: Any, choices: Collection[str] | None = None, nonempty: bool = False) -> str:
    """A string (one of ``choices`` when given; not empty with ``nonempty``)."""
    if not isinstance(v, str):
        raise Invalid(f"expected a string, got {v!r}")
    if choices is not None and v not in choices:
        raise Invalid(f"{v!r} is not one of {', '.join(choices)}")
    if nonempty and not v:
        raise Invalid("must not be empty")
    return v


def as_range(v: Any, lo: float | None = None, hi: float | None = None,
             scalar: bool = False, lo_open: bool = False) -> tuple[float, float]:
    """``[min, max]`` (any two-item sequence) with min <= max, both finite and within the bounds;
    with ``scalar`` a single number ``x`` stands for ``[x, x]``."""
    if scalar and _is_number(v):
        v = (v, v)
    if (isinstance(v, str | bytes) or not isinstance(v, Sequence) or len(v) != 2
            or not all(_is_number(x) for x in v)):
        what = "a number or [min, max]" if scalar else "[min, max]"
        raise Invalid(f"expected {what}, got {_shown(v)}")
    a, b = float(v[0]), float(v[1])
    if not (math.isfinite(a) and math.isfinite(b)):
        raise Invalid(f"expected finite numbers, got {_shown(v)}")
    if a > b:
        raise Invalid(f"min {a:g} is larger than max {b:g}")
    check_range(a, lo, hi, lo_open)
    check_range(b, lo, hi, lo_open)
    return (a, b)


def as_numbers(v: Any, length: int | None = None, lo: float | None = None,
               hi: float | None = None) -> tuple[float, ...]:
    """A list of finite numbers (of ``length`` items when given) as a tuple of floats."""
    if (isinstance(v, str | bytes) or not isinstance(v, Sequence)
            or (length is not None and len(v) != length)):
        what = f"a list of {length} numbers" if length is not None else "a list of numbers"
        raise Invalid(f"expected {what}, got {_shown(v)}")
    return tuple(as_number(x, lo, hi) for x in v)


def as_integers(v: Any, lo: int | None = None, hi: int | None = None,
                nonempty: bool = False) -> tuple[int, ...]:
    """A list of integers within the bounds (not empty with ``nonempty``) as a tuple."""
    if (isinstance(v, str | bytes) or not isinstance(v, Sequence)
            or any(isinstance(x, bool) or not isinstance(x, int) for x in v)):
        raise Invalid(f"expected a list of integers, got {_shown(v)}")
    if nonempty and not v:
        raise Invalid("expected at least one integer, got []")
    for x in v:
        check_range(x, lo, hi)
    return tuple(int(x) for x in v)


def as_strings(v: Any, unique: bool = True, choices: Collection[str] | None = None,
               nonempty: bool = False) -> tuple[str, ...]:
    """A list of strings (no repeats when ``unique``, each one of ``choices`` when given)."""
    if (isinstance(v, str | bytes) or not isinstance(v, Sequence)
            or not all(isinstance(x, str) for x in v)):
        raise Invalid(f"expected a list of strings, got {_shown(v)}")
    if nonempty and not v:
        raise Invalid("expected at least one name, got []")
    if unique and len(set(v)) != len(v):
        dup = next(x for x in v if v.count(x) > 1)
        raise Invalid(f"{dup!r} is listed twice")
    if choices is not None:
        bad = [x for x in v if x not in choices]
        if bad:
            raise Invalid(f"{bad[0]!r} is not one of {', '.join(choices)}")
    return tuple(v)


def as_glob(v: Any) -> str:
    """A file-name glob (``*``, ``?``, ``[...]``): a non-empty string without a path separator,
    since it is matched against a file's name, never its folder."""
    v = as_string(v)
    if not v:
        raise Invalid("expected a file-name glob, got ''")
    if "/" in v or "\\" in v:
        raise Invalid(f"{v!r} is matched against file names and cannot contain a folder")
    return v


def _shown(v: Any) -> str:
    return repr(list(v)) if isinstance(v, tuple) else repr(v)


# -- the dataclass side ---------------------------------------------------------------------

class Fields:
    """Checks the fields of one frozen dataclass in its ``__post_init__`` (module docstring).

    Each check reads the field, normalises it (ints to floats, lists to tuples) and writes it
    back, so an object built in Python equals the one read from a file with the same values.
    Fields may be ``None`` where ``optional``.
    """

    def __init__(self, obj: Any) -> None:
        self.obj = obj
        self.owner = type(obj).__name__

    def error(self, name: str, problem: str) -> FieldError:
        return FieldError(name, problem, self.owner)

    def that(self, ok: bool, name: str, problem: str) -> None:
        """A check of its own: ``problem`` names what is wrong with field ``name``."""
        if not ok:
            raise self.error(name, problem)

    def _apply(self, name: str, check: Any, optional: bool, *args: Any, **kw: Any) -> Any:
        v = getattr(self.obj, name)
        if v is None and optional:
            return None
        try:
            out = check(v, *args, **kw)
        except Invalid as exc:
            raise self.error(name, str(exc)) from None
        object.__setattr__(self.obj, name, out)
        return out

    def number(self, name: str, lo: float | None = None, hi: float | None = None, *,
               lo_open: bool = False, optional: bool = False) -> float | None:
        return self._apply(name, as_number, optional, lo, hi, lo_open)

    def integer(self, name: str, lo: int | None = None, hi: int | None = None, *,
                optional: bool = False) -> int | None:
        return self._apply(name, as_integer, optional, lo, hi)

    def boolean(self, name: str) -> bool:
        return self._apply(name, as_boolean, False)

    def string(self, name: str, choices: Collection[str] | None = None, *,
               nonempty: bool = False, optional: bool = False) -> str | None:
        return self._apply(name, as_string, optional, choices, nonempty)

    def range(self, name: str, lo: float | None = None, hi: float | None = None, *,
              lo_open: bool = False, optional: bool = False) -> tuple[float, float] | None:
        return self._apply(name, as_range, optional, lo, hi, False, lo_open)

    def numbers(self, name: str, length: int | None = None, lo: float | None = None,
                hi: float | None = None) -> tuple[float, ...]:
        return self._apply(name, as_numbers, False, length, lo, hi)

    def integers(self, name: str, lo: int | None = None, hi: int | None = None, *,
                 nonempty: bool = False) -> tuple[int, ...]:
        return self._apply(name, as_integers, False, lo, hi, nonempty)

    def strings(self, name: str, *, unique: bool = True, choices: Collection[str] | None = None,
                nonempty: bool = False) -> tuple[str, ...]:
        return self._apply(name, as_strings, False, unique, choices, nonempty)

    def instance(self, name: str, cls: type | tuple[type, ...], *,
                 optional: bool = False) -> Any:
        """Field ``name`` is a ``cls`` (e.g. a nested configuration dataclass)."""
        v = getattr(self.obj, name)
        if not (v is None and optional) and not isinstance(v, cls):
            names = " or ".join(c.__name__ for c in (cls if isinstance(cls, tuple) else (cls,)))
            raise self.error(name, f"expected a {names}, got {v!r}")
        return v

    def mapping(self, name: str) -> dict[str, Any]:
        """Field ``name`` is a mapping with string keys; stored as a plain dict."""
        v = getattr(self.obj, name)
        if not isinstance(v, Mapping) or not all(isinstance(k, str) for k in v):
            raise self.error(name, f"expected a table (a mapping of names), got {v!r}")
        out = dict(v)
        object.__setattr__(self.obj, name, out)
        return out

    def keys(self, name: str, known: Collection[str], what: str = "key") -> None:
        """The mapping field ``name`` uses only ``known`` keys."""
        unknown = [k for k in getattr(self.obj, name) if k not in known]
        if unknown:
            raise self.error(f"{name}.{unknown[0]}",
                             f"unknown {what} (one of {', '.join(known)})")

    def item(self, name: str, key: str, check: Any, *args: Any, **kw: Any) -> Any:
        """Check entry ``key`` of the mapping field ``name`` with an ``as_*`` check (stored
        back normalised); errors name ``name.key``."""
        d = getattr(self.obj, name)
        try:
            d[key] = check(d[key], *args, **kw)
        except Invalid as exc:
            raise self.error(f"{name}.{key}", str(exc)) from None
        return d[key]
