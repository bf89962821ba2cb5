"""aircraft/characterise.py: the README figures come from the script, not from a keyboard."""

from __future__ import annotations

import importlib.util
import sys

import pytest

from aoa_vs.flightgen.airframe import load_airframe
from aoa_vs.resources import shipped_dir


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("aircraft_characterise",
                                                  shipped_dir("aircraft") / "characterise.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("aircraft_characterise", mod)
    spec.loader.exec_module(mod)
    return mod


def test_readme_static_and_trim_tables_are_current(script) -> None:
    readme = (shipped_dir("aircraft") / "README.md").read_text(encoding="utf-8")
    af = load_airframe("rj90")
    for row in script.static_rows(af) + script.trim_rows(af):
        assert row in readme, f"stale README row (run aircraft/characterise.py): {row}"


def test_replace_block_only_touches_its_markers(script) -> None:
    text = "a\n<!-- characterise:x:begin -->\nold\n<!-- characterise:x:end -->\nb\n"
    new = script.replace_block(text, "x", "new \\1 table")
    assert new == ("a\n<!-- characterise:x:begin -->\nnew \\1 table\n"
                   "<!-- characterise:x:end -->\nb\n")
    with pytest.raises(SystemExit, match="no '<!-- characterise:y:begin -->'"):
        script.replace_block(text, "y", "t")


def test_rj90_aoa_limit_schedule_is_the_low_speed_limit_s_share_of_clmax(script) -> None:
    # the description's Mach schedule against the lift curves recomputed from its aero tables
    rows = script.alpha_limit_rows(load_airframe("rj90"))
    assert len(rows) == 2 + 12
    for row in rows[2:]:
        mach, _stall, _clmax, described, recomputed = (float(c) for c in row.strip("| ").split("|"))
        assert described == pytest.approx(recomputed, abs=0.011), row


def test_rj90_flap_aoa_limits_are_the_clean_low_speed_share_of_clmax(script) -> None:
    # one rule for every regime: the flap regimes' limits sit at the clean 12 deg's CLmax share
    rows = script.flap_alpha_limit_rows(load_airframe("rj90"))
    assert [r.split("|")[1].strip() for r in rows[2:]] == ["landing", "takeoff"]
    for row in rows[2:]:
        *_, described, _share, recomputed = (float(c) for c in row.strip("| ").split("|")[1:])
        assert described == pytest.approx(recomputed, abs=0.011), row
