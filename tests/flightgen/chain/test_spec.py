"""The [chain] table: presets by name, overrides, errors naming the file and key."""

from __future__ import annotations

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.chain import IDEAL, REALISTIC, BusSpec, preset
from aoa_vs.flightgen.scenario import load_scenario

from ..scenarios import write_scenario


def test_presets_by_name():
    assert preset("ideal") is IDEAL and preset("realistic") is REALISTIC
    assert IDEAL.imu_arm_ft == (0.0, 0.0, 0.0) and not IDEAL.vane_gust_lead
    assert IDEAL.vane_order == 1 and IDEAL.airdata == "independent"
    assert all(b.synchronous for b in IDEAL.buses.values())
    assert REALISTIC.bus("vane") == BusSpec(16.0, 0.06) and REALISTIC.bus("weight") == BusSpec()
    with pytest.raises(KeyError, match=r"unknown chain preset 'perfect' \(one of ideal, "):
        preset("perfect")


def test_default_is_realistic_and_keys_override_the_preset(tmp_path):
    assert load_scenario(write_scenario(tmp_path, "a")).chain == REALISTIC
    sc = load_scenario(write_scenario(tmp_path, "b", extra="""
[chain]
preset = "ideal"
imu_arm_ft = [10.0, 0.0, 0.0]
airframe_seed = 9
[chain.bus.adc]
refresh_hz = 16.0
"""))
    c = sc.chain
    assert c.preset == "ideal" and c.imu_arm_ft == (10.0, 0.0, 0.0) and c.airframe_seed == 9
    assert c.buses["adc"] == BusSpec(16.0, 0.0) and c.buses["irs"] == BusSpec()
    assert c.vane_order == 1


@pytest.mark.parametrize("extra, key, words", [
    ("\n[chain]\npreset = 'perfect'\n", "chain.preset", "not one of"),
    ("\n[chain]\nimu_arm = [1, 2, 3]\n", "chain.imu_arm", "unknown key"),
    ("\n[chain]\nimu_arm_ft = [1, 2]\n", "chain.imu_arm_ft", "forward, right, down"),
    ("\n[chain]\nvane_order = 3\n", "chain.vane_order", "out of range"),
    ("\n[chain]\nairdata = 'gps'\n", "chain.airdata", "not one of"),
    ("\n[chain.bus.arinc]\nrefresh_hz = 16\n", "chain.bus.arinc", "unknown bus"),
    ("\n[chain.bus.adc]\nlatency_s = -1\n", "chain.bus.adc.latency_s", "out of range"),
    ("\n[sensors.qbar]\nnoise_std = 0.3\n", "sensors.qbar.noise_std", "no effect"),
])
def test_bad_chain_keys_are_named(tmp_path, extra, key, words):
    path = write_scenario(tmp_path, "bad", extra=extra)
    with pytest.raises(ConfigError) as exc:
        load_scenario(path)
    msg = str(exc.value)
    assert str(path) in msg and key in msg and words in msg


def test_derived_air_data_keep_their_resolution_and_the_ideal_chain_its_figures(tmp_path):
    load_scenario(write_scenario(tmp_path, "r", extra="\n[sensors.qbar]\nresolution = 0.1\n"))
    load_scenario(write_scenario(tmp_path, "i", extra="\n[sensors.qbar]\nnoise_std = 0.3\n"
                                                      "[chain]\npreset = 'ideal'\n"))


def test_chain_settings_change_the_scenario_digest(tmp_path):
    a = load_scenario(write_scenario(tmp_path, "a"))
    b = load_scenario(write_scenario(tmp_path, "b", extra="\n[chain]\nvane_order = 1\n"))
    assert a.digest != b.digest
