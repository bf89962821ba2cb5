"""The value checks the TOML reader and the dataclasses share, and Fields' normalisation."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.fields import (
    FieldError,
    Fields,
    Invalid,
    as_glob,
    as_integer,
    as_number,
    as_range,
    as_strings,
)


@pytest.mark.parametrize(("check", "value", "message"), [
    (lambda v: as_number(v), True, r"^expected a finite number, got True$"),
    (lambda v: as_number(v), math.nan, r"^expected a finite number, got nan$"),
    (lambda v: as_number(v, 0.0, lo_open=True), 0, r"^0 is out of range \(must be > 0\)$"),
    (lambda v: as_number(v, hi=1.0), 1.5, r"^1.5 is out of range \(must be <= 1\)$"),
    (lambda v: as_integer(v), 2.0, r"^expected an integer, got 2.0$"),
    (lambda v: as_range(v), (2, 1), r"^min 2 is larger than max 1$"),
    (lambda v: as_range(v), "ab", r"^expected \[min, max\], got 'ab'$"),
    (lambda v: as_range(v, 0.0, lo_open=True), (0, 1), r"^0 is out of range \(must be > 0\)$"),
    (lambda v: as_strings(v), "abc", r"^expected a list of strings, got 'abc'$"),
    (lambda v: as_strings(v, choices=("a", "b")), ["a", "c"], r"^'c' is not one of a, b$"),
    (lambda v: as_glob(v), "x\\y*", r"cannot contain a folder"),
])
def test_checks_word_the_problem_once(check, value, message):
    with pytest.raises(Invalid, match=message):
        check(value)


def test_checks_return_the_normalised_value():
    assert as_number(3) == 3.0 and isinstance(as_number(3), float)
    assert as_range([1, 2]) == (1.0, 2.0) and as_range(4, scalar=True) == (4.0, 4.0)
    assert as_strings(["a", "a"], unique=False) == ("a", "a")


@dataclass(frozen=True)
class _Box:
    size: float = 1.0
    span: tuple[float, float] | None = None
    names: tuple[str, ...] = ()
    table: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = Fields(self)
        f.number("size", 0.0, lo_open=True)
        f.range("span", optional=True)
        f.strings("names")
        for k in f.mapping("table"):
            f.item("table", k, as_integer, 0)


def test_fields_normalise_and_name_class_and_field():
    b = _Box(size=2, span=[0, 3], names=["a"], table={"k": 1})
    assert (b.size, b.span, b.names, b.table) == (2.0, (0.0, 3.0), ("a",), {"k": 1})
    assert isinstance(b.size, float) and b == _Box(2.0, (0.0, 3.0), ("a",), {"k": 1})
    with pytest.raises(FieldError, match=r"^_Box: key 'size': 0 is out of range \(must be > 0\)$"):
        _Box(size=0)
    with pytest.raises(FieldError, match=r"^_Box: key 'table.k': -1 is out of range"):
        _Box(table={"k": -1})
    err = FieldError("a.b", "bad", "Owner")
    assert isinstance(err, ConfigError) and (err.field, err.problem) == ("a.b", "bad")
    assert str(err) == "Owner: key 'a.b': bad"
