from __future__ import annotations

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.flightgen.scenario import TURBULENCE_LEVELS, load_scenario

from .scenarios import scenario_text, write_scenario


def test_parses_and_fills_defaults(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, "tiny", seed=5))
    assert sc.name == "tiny" and sc.aircraft == "rj90" and sc.regime == "takeoff"
    assert sc.seed == 5 and sc.simulation.rate_hz == 100
    assert list(sc.splits) == ["structure", "estimation"]
    assert sc.splits["estimation"].flights == 2 and sc.splits["estimation"].duration_s == 10.0
    assert sc.conditions.kcas == (160.0, 180.0) and sc.conditions.altitude_ft is None
    assert (sc.turbulence.windspeed_at_20ft_fps, sc.turbulence.severity) == \
        TURBULENCE_LEVELS["light"]


def test_digest_depends_on_content_not_formatting(tmp_path):
    a = load_scenario(write_scenario(tmp_path, "a"))
    (tmp_path / "b").mkdir()
    p = tmp_path / "b" / "a.toml"
    p.write_text("# a comment\n" + scenario_text())
    assert load_scenario(p).digest == a.digest
    p.write_text(scenario_text(seed=12))
    assert load_scenario(p).digest != a.digest


@pytest.mark.parametrize("extra, key, words", [
    ("\n[pilot]\nstik_norm = [0.1, 0.2]\n", "pilot.stik_norm", "unknown key"),
    ("\ncolour = 'red'\n", "turbulence.colour", "unknown key"),
    ("\n[pilot]\nstick_norm = 0.1\n", "pilot.stick_norm", "expected [min, max]"),
    ("\n[pilot]\nstick_norm = [0.3, 0.1]\n", "pilot.stick_norm", "larger than max"),
    ("\n[pilot]\nwheel_norm = [0.1, 3.0]\n", "pilot.wheel_norm", "out of range"),
    ("\n[pilot]\nmanoeuvres = ['loop']\n", "pilot.manoeuvres", "unknown manoeuvre"),
    ("\n[pilot.loop]\ntheta_norm_per_deg = 'x'\n", "pilot.loop.theta_norm_per_deg",
     "expected a number"),
    ("\n[sensors]\nmode = 'perfect'\n", "sensors.mode", "not one of"),
    ("\n[sensors.radar]\nnoise_std = 1\n", "sensors.radar", "unknown sensor channel"),
    ("\n[sensors.vane]\nnoise = 1\n", "sensors.vane.noise", "unknown key"),
    ("\n[sensors.vane]\nnoise_std = -1\n", "sensors.vane.noise_std", "out of range"),
    ("\n[configuration]\nflap_deg = 90\n", "configuration.flap_deg", "out of range"),
])
def test_bad_keys_are_named(tmp_path, extra, key, words):
    p = tmp_path / "bad.toml"
    p.write_text(scenario_text(extra=extra))
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and f"'{key}'" in msg and words in msg and "\n" not in msg


@pytest.mark.parametrize("old, new, key", [
    ('regime = "takeoff"', 'regime = "cruise"', "regime"),
    ("seed = 11", "seed = 'eleven'", "seed"),
    ("seed = 11", "seed = 1.5", "seed"),
    ("rate_hz = 100", "rate_hz = 120", "simulation.rate_hz"),
    ("flights = 2", "flights = -2", "splits.estimation.flights"),
    ("[splits.structure]", "[splits.training]", "splits.training"),
    ('level = "light"', 'level = "extreme"', "turbulence.level"),
])
def test_bad_values_are_named(tmp_path, old, new, key):
    p = tmp_path / "bad.toml"
    p.write_text(scenario_text().replace(old, new, 1))
    with pytest.raises(ConfigError, match=f"'{key}'"):
        load_scenario(p)


def test_missing_and_unparsable_files(tmp_path):
    with pytest.raises(ConfigError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")
    p = tmp_path / "broken.toml"
    p.write_text("aircraft = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(p)
    p.write_text('regime = "landing"\nseed = 1\n[splits.structure]\nflights=1\nduration_s=5\n')
    with pytest.raises(ConfigError, match="missing key 'aircraft'"):
        load_scenario(p)


def test_faults_table_goes_through_the_section_registry(tmp_path):
    import aoa_vs.flightgen.sections  # noqa: F401  (registers [faults])

    p = tmp_path / "f.toml"
    p.write_text(scenario_text(extra="\n[faults]\nonset_s = [2, 5]\n[faults.bias]\n"
                                     "size_deg = [1, 2]\n"))
    sc = load_scenario(p)
    assert sc.sections["faults"].onset_range_s == (2.0, 5.0)
    p.write_text(scenario_text(extra="\n[faults]\nonset_s = [2, 5]\nbogus = 1\n"))
    with pytest.raises(ConfigError, match="bogus"):
        load_scenario(p)
