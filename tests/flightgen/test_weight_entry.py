"""Gross-weight entry errors: the [weight_entry] table, its draws, a real JSBSim flight."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from aoa_vs.dataset import read_flight, read_manifest
from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.campaign import run_campaign
from aoa_vs.flightgen.scenario import load_scenario
from aoa_vs.flightgen.weight_entry import (
    WeightEntry,
    apply_weight_entry,
    draw_entry_error,
    entry_stream,
    manifest_columns,
    parse_weight_entry,
)
from aoa_vs.tomlfile import Table

from .scenarios import write_scenario


@pytest.mark.parametrize(("table", "key"), [
    ({"share": 1.5}, "weight_entry.share"),
    ({"share": "half"}, "weight_entry.share"),
    ({"error_pct": [15.0, 5.0]}, "weight_entry.error_pct"),
    ({"error_pct": [5.0, 100.0]}, "weight_entry.error_pct"),
    ({"splits": ["training"]}, "weight_entry.splits"),
    ({"splits": []}, "weight_entry.splits"),
    ({"sharee": 0.5}, "weight_entry.sharee"),
])
def test_bad_table_names_file_and_key(table, key):
    with pytest.raises(ConfigError, match=rf"^s\.toml: .*'{key}'"):
        parse_weight_entry(_table(table))


def _table(data: dict) -> Table:
    return Table(data, "s.toml", "weight_entry.")


def test_parse_defaults():
    assert parse_weight_entry(_table({})) == WeightEntry(0.0, (5.0, 15.0), ("validation",))
    spec = parse_weight_entry(_table({"share": 0.25, "error_pct": [6, 8],
                                      "splits": ["estimation"]}))
    assert spec == WeightEntry(0.25, (6.0, 8.0), ("estimation",))


def test_draws_share_size_and_sign():
    spec = WeightEntry(share=0.3, error_pct=(5.0, 15.0))
    draws = np.array([draw_entry_error(spec, np.random.default_rng([7, i]), "validation")
                      for i in range(4000)])
    hit = draws != 0
    assert abs(hit.mean() - 0.3) < 0.03
    assert np.all((np.abs(draws[hit]) >= 0.05) & (np.abs(draws[hit]) <= 0.15))
    assert abs((draws[hit] > 0).mean() - 0.5) < 0.05
    # other splits: none, and the same number of randoms is consumed either way
    a, b = np.random.default_rng(1), np.random.default_rng(1)
    assert draw_entry_error(spec, a, "structure") == 0.0
    draw_entry_error(WeightEntry(share=1.0), b, "validation")
    assert a.random() == b.random()


def test_own_stream_ignores_other_draws_from_the_section_generator():
    """The table's generator depends on the section seed only, not on what was drawn."""
    r1, r2 = np.random.default_rng(123), np.random.default_rng(123)
    r2.random(17)  # e.g. the faults table drew first
    assert entry_stream(r1).random() == entry_stream(r2).random()
    assert entry_stream(r1).random() != np.random.default_rng(123).random()


def test_apply_scales_the_entered_weight_and_records_it():
    w = np.linspace(70000.0, 69000.0, 5)
    cols = {"gross_weight_lbs": w, "gross_weight_fms_lbs": w * 1.004}
    spec = WeightEntry(share=1.0, error_pct=(10.0, 10.0))
    rec = apply_weight_entry(cols, spec, np.random.default_rng(5), "validation")
    e = rec["error_pct"] / 100
    assert abs(abs(e) - 0.10) < 1e-12
    np.testing.assert_allclose(cols["gross_weight_fms_lbs"], w * 1.004 * (1 + e), rtol=1e-15)
    assert rec["fms_error_pct"] == pytest.approx(100 * (1.004 * (1 + e) - 1), abs=1e-9)
    assert manifest_columns({}) == {}
    assert manifest_columns({"weight_entry": rec}) == {
        "weight_entry_error_pct": rec["error_pct"], "weight_fms_error_pct": rec["fms_error_pct"]}


def test_jsbsim_flight_changes_only_the_entered_weight(tmp_path):
    """Enabling the table changes the FMS weight column and the metadata, nothing else; the
    truth stays in the log and both errors reach the manifest."""
    base = write_scenario(tmp_path, "plain", structure=1, estimation=1, duration=3.0)
    entry = write_scenario(tmp_path, "entry", structure=1, estimation=1, duration=3.0,
                           extra='\n[weight_entry]\nshare = 1.0\nerror_pct = [7.0, 9.0]\n'
                                 'splits = ["estimation"]\n')
    run_campaign([load_scenario(base)], tmp_path / "a", jobs=1)
    run_campaign([load_scenario(entry)], tmp_path / "b", jobs=1)
    man_a = read_manifest(tmp_path / "a").set_index("split")
    man_b = read_manifest(tmp_path / "b").set_index("split")
    assert "weight_entry_error_pct" not in man_a.columns
    for split in ("structure", "estimation"):
        fa = read_flight(tmp_path / "a" / man_a.loc[split, "path"])
        fb = read_flight(tmp_path / "b" / man_b.loc[split, "path"])
        rec = fb.meta.extra["weight_entry"]
        e = rec["error_pct"] / 100
        if split == "structure":
            assert e == 0.0
        else:
            assert 0.07 <= abs(e) <= 0.09
        others = [c for c in fa.data.columns if c != "gross_weight_fms_lbs"]
        pd.testing.assert_frame_equal(fa.data[others], fb.data[others])
        np.testing.assert_allclose(fb.data["gross_weight_fms_lbs"],
                                   fa.data["gross_weight_fms_lbs"] * (1 + e), rtol=1e-13)
        ratio = np.median(fb.data["gross_weight_fms_lbs"] / fb.data["gross_weight_lbs"])
        assert rec["fms_error_pct"] == pytest.approx(100 * (ratio - 1), abs=1e-9)
        assert man_b.loc[split, "weight_entry_error_pct"] == pytest.approx(100 * e)
        assert man_b.loc[split, "weight_fms_error_pct"] == pytest.approx(rec["fms_error_pct"])


@pytest.mark.parametrize("regime", ["landing", "takeoff", "clean"])
def test_weight_check_campaigns_fly_their_regime(regime):
    """scenarios/weight-check-<regime>.toml: the regime file's flights (conditions, pilot,
    sensors, turbulence, configuration, simulation), own seed, >= 200 ordinary flights
    expected, the entry errors on."""
    from pathlib import Path

    root = Path(__file__).parents[2] / "scenarios"
    base = load_scenario(root / f"{regime}.toml")
    wc = load_scenario(root / f"weight-check-{regime}.toml")
    for f in ("aircraft", "regime", "configuration", "simulation", "conditions", "turbulence",
              "pilot", "sensors"):
        assert getattr(wc, f) == getattr(base, f), f
    assert wc.seed != base.seed and set(wc.splits) == {"validation"}
    n = wc.splits["validation"].flights
    spec = wc.sections["weight_entry"]
    assert n * (1 - spec.share) - 3 * np.sqrt(n * spec.share * (1 - spec.share)) >= 200
    assert spec.error_pct == (5.0, 15.0) and wc.splits["validation"].duration_s >= 35.0
