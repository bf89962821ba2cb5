"""The one TOML reader: typed getters, ranges, unknown keys, one wording of errors."""

from __future__ import annotations

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.tomlfile import Table, read_toml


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
