"""Reading monitor.json for on-board use."""

from __future__ import annotations

import json

import pytest

from aoa_vs.errors import ModelError
from aoa_vs.monitor.report import load_monitor
from aoa_vs.runtime import load_monitor_spec


def test_same_monitor_as_the_monitor_stage_reads(faults):
    spec = load_monitor_spec(faults.monitor)
    noise, config = load_monitor(faults.monitor)
    assert spec.noise == noise and spec.config == config and spec.regime == "landing"
    assert spec.thresholds.h_mean == json.loads(faults.monitor.read_text())["thresholds"][
        "h_mean"]


@pytest.mark.parametrize("change, words", [
    (lambda d: d.update(schema_version=9), "monitor schema version 9"),
    (lambda d: d.pop("noise_model"), "not an aoa-vs monitor file"),
    (lambda d: d["config"].update(far_per_hour=-1), "far_per_hour"),
    (lambda d: d["noise_model"].update(bogus=1), "malformed monitor file"),
])
def test_bad_monitor_files(faults, tmp_path, change, words):
    d = json.loads(faults.monitor.read_text())
    change(d)
    p = tmp_path / "m.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ModelError, match=words) as exc:
        load_monitor_spec(p)
    assert str(exc.value).startswith(str(p))
