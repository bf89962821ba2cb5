"""The one TOML reader: typed getters, ranges, unknown keys, one wording of errors."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError, Fields
from aoa_vs.tomlfile import Table, make_layered, read_toml


def t(data):
    return Table(data, "f.toml")


def test_getters_return_values_and_defaults():
    tab = t({"a": 2, "b": 1.5, "s": "x", "f": True, "r": [1, 3], "l": ["p", "q"],
             "sub": {"k": 4}, "arr": [{"m": 1}, {"m": 2}]})
    assert tab.integer("a") == 2 and tab.number("a") == 2.0 and tab.number("b") == 1.5
    assert tab.string("s", choices=("x", "y")) == "x" and tab.boolean("f") is True
    assert tab.range("r") == (1.0, 3.0) and tab.strings("l") == ("p", "q")
    assert tab.table("sub").integer("k") == 4
    assert [x.integer("m") for x in tab.tables("arr")] == [1, 2]
    assert tab.number("absent", 7.0) == 7.0 and tab.table("none").keys() == []
    tab.done()


@pytest.mark.parametrize(("data", "call", "message"), [
    ({}, lambda x: x.number("n"), r"^f.toml: missing key 'n'$"),
    ({"n": "1"}, lambda x: x.number("n"), r"^f.toml: key 'n': expected a finite number, got '1'$"),
    ({"n": True}, lambda x: x.integer("n"), r"key 'n': expected an integer, got True"),
    ({"n": 5}, lambda x: x.number("n", hi=4), r"key 'n': 5 is out of range \(must be <= 4\)"),
    ({"n": 0}, lambda x: x.number("n", lo=0, lo_open=True), r"must be > 0"),
    ({"s": "z"}, lambda x: x.string("s", choices=("x", "y")), r"key 's': 'z' is not one of x, y"),
    ({"r": [3, 1]}, lambda x: x.range("r"), r"key 'r': min 3 is larger than max 1"),
    ({"r": [1]}, lambda x: x.range("r"), r"key 'r': expected \[min, max\]"),
    ({"l": ["a", "a"]}, lambda x: x.strings("l"), r"key 'l': 'a' is listed twice"),
    ({"sub": 3}, lambda x: x.table("sub"), r"key 'sub': expected a table, got 3"),
    ({}, lambda x: x.table("sub", required=True), r"missing table \[sub\]"),
    ({"sub": {"k": "v"}}, lambda x: x.table("sub").integer("k"), r"key 'sub.k': expected an"),
])
def test_errors_name_the_file_and_the_dotted_key(data, call, message):
    with pytest.raises(ConfigError, match=message):
        call(t(data))


def test_unknown_keys_are_refused_with_what_is_known():
    tab = t({"a": 1, "typo": 2})
    tab.integer("a")
    with pytest.raises(ConfigError, match=r"unknown key 'typo' in the top level \(known: a\)"):
        tab.done()
    sub = t({"s": {"x": 1, "y": 2}}).table("s")
    with pytest.raises(ConfigError, match=r"unknown key 's.y' in \[s\] \(known: x\)"):
        sub.done(known=("x",))


def test_read_toml_files(tmp_path):
    good = tmp_path / "g.toml"
    good.write_text("a = 1\n")
    assert read_toml(good).integer("a") == 1
    with pytest.raises(ConfigError, match=r"x.toml: no such scenario file"):
        read_toml(tmp_path / "x.toml", "scenario file")
    bad = tmp_path / "b.toml"
    bad.write_text("a = = 1\n")
    with pytest.raises(ConfigError, match=r"b.toml: not valid TOML"):
        read_toml(bad)


@pytest.mark.parametrize(("data", "call", "value"), [
    ({"p": {"x": 1, "y": 0, "z": -2.5}}, lambda x: x.point("p"), (1.0, 0.0, -2.5)),
    ({"p": {"x_in": 1, "y_in": 2, "z_in": 3}}, lambda x: x.point("p", ("x_in", "y_in", "z_in")),
     (1.0, 2.0, 3.0)),
    ({"nu": 3}, lambda x: x.integer_or_table("nu"), 3),
    ({"nu": {"az_g": 2, "q_dps": 0}}, lambda x: x.integer_or_table("nu"), {"az_g": 2, "q_dps": 0}),
    ({"s": {"tas_kt": 1}}, lambda x: x.integer_table("s"), {"tas_kt": 1}),
    ({"d": {"c_norm": "a / b"}}, lambda x: x.string_table("d"), {"c_norm": "a / b"}),
    ({"m": "ref-*.mat"}, lambda x: x.glob("m"), "ref-*.mat"),
    ({"i": ["*.md", "[a-c]?.txt"]}, lambda x: x.globs("i"), ("*.md", "[a-c]?.txt")),
    ({"v": [1, 2.5, -3]}, lambda x: x.numbers("v", length=3), (1.0, 2.5, -3.0)),
    ({"v": [0, 1]}, lambda x: x.integers("v", lo=0), (0, 1)),
    ({"r": 5}, lambda x: x.range("r", scalar=True), (5.0, 5.0)),
])
def test_compound_getters(data, call, value):
    tab = t(data)
    assert call(tab) == value
    tab.done()


@pytest.mark.parametrize(("data", "call", "message"), [
    ({"p": {"x": 1, "y": 0}}, lambda x: x.point("p"), r"^f.toml: missing key 'p.z'$"),
    ({"p": {"x": 1, "y": 0, "z": 0, "w": 1}}, lambda x: x.point("p"),
     r"^f.toml: unknown key 'p.w' in \[p\] \(known: x, y, z\)$"),
    ({"p": [1, 2, 3]}, lambda x: x.point("p"), r"key 'p': expected a table, got \[1, 2, 3\]"),
    ({"nu": 1.5}, lambda x: x.integer_or_table("nu"),
     r"^f.toml: key 'nu': expected an integer or a table name -> integer, got 1.5$"),
    ({"nu": {"az_g": "2"}}, lambda x: x.integer_or_table("nu"),
     r"^f.toml: key 'nu.az_g': expected an integer, got '2'$"),
    ({"nu": {"az_g": 60}}, lambda x: x.integer_or_table("nu", hi=50),
     r"key 'nu.az_g': 60 is out of range \(must be <= 50\)"),
    ({"m": ""}, lambda x: x.glob("m"), r"key 'm': expected a file-name glob, got ''"),
    ({"m": "a/*.mat"}, lambda x: x.glob("m"), r"key 'm': 'a/\*.mat' is matched against file"),
    ({"m": 3}, lambda x: x.glob("m"), r"key 'm': expected a string, got 3"),
    ({"i": "*.md"}, lambda x: x.globs("i"), r"key 'i': expected a list of file-name globs"),
    ({"v": [1, 2]}, lambda x: x.numbers("v", length=3),
     r"key 'v': expected a list of 3 numbers, got \[1, 2\]"),
    ({"v": [0, -1]}, lambda x: x.integers("v", lo=0), r"key 'v': -1 is out of range"),
    ({"r": "x"}, lambda x: x.range("r", scalar=True), r"expected a number or \[min, max\]"),
    ({"n": 1, "nn": 2}, lambda x: x.number("nm"), r"^f.toml: missing key 'nm'$"),
    ({"mac_inch": 1}, lambda x: x.number("mac_in"),
     r"^f.toml: missing key 'mac_in' \(the file has 'mac_inch'\)$"),
])
def test_compound_getter_errors(data, call, message):
    with pytest.raises(ConfigError, match=message):
        call(t(data))


def test_the_known_keys_are_every_key_looked_for():
    tab = t({"a": 1, "typo": 2})
    tab.integer("a")
    tab.number("b", 0.0)  # absent, with a default: still a key of this table
    tab.has("c")
    with pytest.raises(ConfigError, match=r"unknown key 'typo' in the top level \(known: a, b, "
                                          r"c\)$"):
        tab.done()


@dataclass(frozen=True)
class _Spec:
    duration_s: float
    size_range: tuple[float, float] = (0.0, 1.0)

    def __post_init__(self) -> None:
        f = Fields(self)
        f.number("duration_s", 1.0)
        f.range("size_range", 0.0)


def test_make_rewords_the_dataclass_s_errors_with_the_file_and_key():
    sub = Table({"s": {"duration_s": 0.5}}, "f.toml").table("s")
    with pytest.raises(ConfigError, match=r"^f.toml: key 's.duration_s': 0.5 is out of range "
                                          r"\(must be >= 1\)$"):
        sub.make(_Spec, duration_s=sub.number("duration_s"))
    sub = Table({"s": {"duration_s": 2, "size": [-1, 1]}}, "f.toml").table("s")
    with pytest.raises(ConfigError, match=r"^f.toml: key 's.size': -1 is out of range"):
        sub.make(_Spec, keys={"size_range": "size"}, duration_s=sub.number("duration_s"),
                 size_range=sub.range("size"))
    sub = Table({"duration_s": 2, "extra": 1}, "f.toml")
    with pytest.raises(ConfigError, match=r"unknown key 'extra'"):  # refused before building
        sub.make(_Spec, duration_s=sub.number("duration_s"))
    with pytest.raises(FieldError, match=r"^_Spec: key 'duration_s': 0 is out of range"):
        _Spec(0.0)  # the same check, built in Python


def test_make_layered_names_the_table_that_gave_the_field():
    top = Table({"s": {"duration_s": 2}, "o": [{"s": {"size_range": [-1, 1]}}]}, "f.toml")
    base, over = top.table("s"), top.tables("o")[0].table("s")
    layers = [(base, {"duration_s": 2.0}), (over, {"size_range": (-1.0, 1.0)})]
    with pytest.raises(ConfigError, match=r"^f.toml: key 'o\[0\].s.size_range': -1 is out"):
        make_layered(_Spec, layers, base)
    assert make_layered(_Spec, [*layers[:1], (over, {"duration_s": 3.0})], base) == _Spec(3.0)
    with pytest.raises(ConfigError, match=r"^f.toml: missing key 's.duration_s'$"):
        make_layered(_Spec, [(base, {})], base)
