from __future__ import annotations

import re
from dataclasses import dataclass, replace

import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.fields import FieldError, Fields
from aoa_vs.flightgen import scenario as scn
from aoa_vs.flightgen.scenario import (
    TURBULENCE_LEVELS,
    ConditionRanges,
    PilotSpec,
    Scenario,
    SimulationSpec,
    SplitSpec,
    TurbulenceSpec,
    load_scenario,
)
from aoa_vs.flightgen.sensors import ChannelSpec, SensorSpec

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


@pytest.mark.parametrize("extra, key, problem", [
    ("\n[pilot]\nstik_norm = [0.1, 0.2]\n", "pilot.stik_norm", r"in \[pilot\] \(known: .*gap_s"),
    ("\ncolour = 'red'\n", "turbulence.colour", r"in \[turbulence\] \(known: axes, level"),
    ("\n[pilot]\nstick_norm = 0.1\n", "pilot.stick_norm", r"expected \[min, max\], got 0.1"),
    ("\n[pilot]\nstick_norm = [0.3, 0.1]\n", "pilot.stick_norm", "min 0.3 is larger than max 0.1"),
    ("\n[pilot]\nwheel_norm = [0.1, 3.0]\n", "pilot.wheel_norm",
     r"3 is out of range \(must be <= 1\)"),
    ("\n[pilot]\nmanoeuvres = ['loop']\n", "pilot.manoeuvres", "'loop' is not one of doublet"),
    ("\n[pilot]\nmanoeuvres = []\n", "pilot.manoeuvres", "expected at least one name"),
    ("\n[pilot.loop]\ntheta_norm_per_deg = 'x'\n", "pilot.loop.theta_norm_per_deg",
     "expected a finite number, got 'x'"),
    ("\n[pilot.loop]\nspeed_filter_s = 61\n", "pilot.loop.speed_filter_s", "must be <= 60"),
    ("\n[sensors]\nmode = 'perfect'\n", "sensors.mode", "'perfect' is not one of default"),
    ("\n[sensors.radar]\nnoise_std = 1\n", "sensors.radar", "unknown sensor channel"),
    ("\n[sensors.vane]\nnoise = 1\n", "sensors.vane.noise", r"in \[sensors.vane\]"),
    ("\n[sensors.vane]\nnoise_std = -1\n", "sensors.vane.noise_std", r"must be >= 0"),
    ("\n[configuration]\nflap_deg = 90\n", "configuration.flap_deg", r"must be <= 60"),
    ("\n[configuration]\ngear_down = 1\n", "configuration.gear_down", "expected true or false"),
    ("\n[configuration]\nflaps = 1\n", "configuration.flaps", r"in \[configuration\]"),
    ("cruise_fraction = 0.0\ncruise_mach = [0.5, 0.6]\n", "conditions.cruise_mach",
     "has no effect with cruise_fraction = 0"),
    ("speed = 'crew'\n", "conditions.kcas", "crew speeds follow the weight in the takeoff"),
    ("speed = 'fast'\n", "conditions.speed", "'fast' is not one of crew, uniform"),
])
def test_bad_keys_are_named(tmp_path, extra, key, problem):
    """One wording: ``<file>: key '<dotted.key>': <problem>`` or ``<file>: unknown key ...``."""
    p = tmp_path / "bad.toml"
    text = scenario_text(extra="" if extra.startswith(("cruise", "speed")) else extra)
    if extra.startswith(("cruise", "speed")):  # keys of the [conditions] table
        text = text.replace("[conditions]\n", "[conditions]\n" + extra)
    p.write_text(text)
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    msg = str(err.value)
    form = rf"^{re.escape(str(p))}: (key '{re.escape(key)}': |unknown key '{re.escape(key)}' )"
    assert re.match(form, msg), msg
    assert re.search(problem, msg), msg
    assert "\n" not in msg


@pytest.mark.parametrize("old, new, key", [
    ('regime = "takeoff"', 'regime = "cruise"', "regime"),
    ("seed = 11", "seed = 'eleven'", "seed"),
    ("seed = 11", "seed = 1.5", "seed"),
    ("seed = 11", "seed = -1", "seed"),
    ("rate_hz = 100", "rate_hz = 120", "simulation.rate_hz"),
    ("settle_s = 2.0", "settle_s = -2.0", "simulation.settle_s"),
    ("flights = 2", "flights = -2", "splits.estimation.flights"),
    ("duration_s = 10.0", "duration_s = 0.5", "splits.structure.duration_s"),
    ("[splits.structure]", "[splits.training]", "splits.training"),
    ('level = "light"', 'level = "extreme"', "turbulence.level"),
    ("kcas = [160, 180]", "kcas = [180, 160]", "conditions.kcas"),
    ("kcas = [160, 180]", "kcas = [10, 180]", "conditions.kcas"),
])
def test_bad_values_are_named(tmp_path, old, new, key):
    p = tmp_path / "bad.toml"
    text = scenario_text()
    assert old in text
    p.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=rf"^{re.escape(str(p))}: key '{re.escape(key)}': "):
        load_scenario(p)


@pytest.mark.parametrize("build, message", [
    (lambda: SplitSpec(flights=2, duration_s=-1.0),
     r"^SplitSpec: key 'duration_s': -1 is out of range \(must be >= 1\)$"),
    (lambda: SplitSpec(flights=2.5, duration_s=10.0), r"^SplitSpec: key 'flights': expected an"),
    (lambda: SimulationSpec(rate_hz=75), r"'rate_hz': 75 is not a multiple of 50 Hz"),
    (lambda: ConditionRanges(kcas=(180.0, 160.0)),
     r"^ConditionRanges: key 'kcas': min 180 is larger than max 160$"),
    (lambda: ConditionRanges(cruise_fraction=1.5), r"'cruise_fraction': 1.5 is out of range"),
    (lambda: TurbulenceSpec(level="gale"), r"^TurbulenceSpec: key 'level': 'gale' is not one"),
    (lambda: PilotSpec(pulse_s=(2.0, 0.5)), r"^PilotSpec: key 'pulse_s': min 2 is larger"),
    (lambda: PilotSpec(manoeuvres=("doublet", "barrel-roll")), r"'manoeuvres': 'barrel-roll'"),
    (lambda: ChannelSpec(bias_std=-0.1, noise_std=0.1, resolution=0.0, lag_s=0.0),
     r"^ChannelSpec: key 'bias_std': -0.1 is out of range \(must be >= 0\)$"),
    (lambda: SensorSpec(overrides={"vane": {"noise": 1.0}}),
     r"^SensorSpec: key 'overrides.vane.noise': unknown key"),
    (lambda: SensorSpec(overrides={"vane": {"noise_std": "high"}}),
     r"^SensorSpec: key 'overrides.vane.noise_std': expected a finite number"),
])
def test_dataclasses_validate_on_construction(build, message):
    """Built in Python, a bad value fails where the object is made (no file involved)."""
    with pytest.raises(FieldError, match=message):
        build()


def test_scenario_built_in_python_fails_at_construction_and_equals_the_file(tmp_path):
    sc = load_scenario(write_scenario(tmp_path, "tiny", seed=5))
    # Python values of the other types (ints, lists) normalise to what the file gives.
    same = Scenario(
        name="tiny", aircraft="rj90", regime="takeoff", seed=5,
        splits={"estimation": SplitSpec(2, 10), "structure": SplitSpec(1, 10)},
        simulation=SimulationSpec(rate_hz=100, settle_s=2),
        conditions=ConditionRanges(gross_weight_lbs=[68000, 78000], kcas=[160, 180]),
    )
    assert same.digest == sc.digest and list(same.splits) == ["structure", "estimation"]
    assert same.to_dict() == sc.to_dict()
    with pytest.raises(FieldError, match=r"^Scenario: key 'splits': names no split"):
        replace(sc, splits={})
    with pytest.raises(FieldError, match=r"^Scenario: key 'splits.training': unknown split"):
        replace(sc, splits={"training": SplitSpec(1, 10.0)})
    with pytest.raises(FieldError, match=r"^Scenario: key 'regime': 'cruise' is not one of"):
        replace(sc, regime="cruise")
    with pytest.raises(FieldError, match=r"^Scenario: key 'name': 'a/b' cannot be used"):
        replace(sc, name="a/b")
    with pytest.raises(FieldError, match=r"^Scenario: key 'conditions.kcas': crew speeds"):
        replace(sc, conditions=replace(sc.conditions, speed="crew"))
    with pytest.raises(FieldError, match=r"^Scenario: key 'configuration.gamma_deg': 30 is out"):
        replace(sc, configuration={"gamma_deg": 30.0})
    with pytest.raises(FieldError, match=r"^Scenario: key 'pilot': expected a PilotSpec"):
        replace(sc, pilot={"stick_norm": (0.1, 0.2)})


def test_turbulence_intensity_follows_the_level_unless_given():
    assert (TurbulenceSpec("severe").windspeed_at_20ft_fps, TurbulenceSpec("severe").severity) \
        == TURBULENCE_LEVELS["severe"]
    assert TurbulenceSpec("severe", windspeed_at_20ft_fps=10.0).severity == 6
    assert TurbulenceSpec() == TurbulenceSpec("light", 25.0, 3)


@dataclass(frozen=True)
class _Calibration:
    """A table of the kind other stages add (the form the tomlfile docstring shows)."""

    bias_deg: float = 0.0
    flights: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        f = Fields(self)
        f.number("bias_deg", -5.0, 5.0)
        f.strings("flights")


def _parse_calibration(t):
    return t.make(_Calibration, bias_deg=t.number("bias_deg", 0.0),
                  flights=t.strings("flights", ()))


def test_a_new_section_is_read_the_one_way(tmp_path, monkeypatch):
    monkeypatch.setitem(scn._SECTIONS, "calibration", _parse_calibration)
    p = tmp_path / "c.toml"
    p.write_text(scenario_text(extra="\n[calibration]\nbias_deg = 1.5\n"))
    assert load_scenario(p).sections["calibration"] == _Calibration(1.5)
    for extra, message in [
        ("bias_deg = 9.0", r"key 'calibration.bias_deg': 9 is out of range \(must be <= 5\)"),
        ("bias = 1.0", r"unknown key 'calibration.bias' in \[calibration\] \(known: bias_deg"),
        ("flights = ['a', 'a']", r"key 'calibration.flights': 'a' is listed twice"),
    ]:
        p.write_text(scenario_text(extra=f"\n[calibration]\n{extra}\n"))
        with pytest.raises(ConfigError, match=rf"^{re.escape(str(p))}: {message}"):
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
    with pytest.raises(ConfigError, match=r"unknown key 'faults.bogus' in \[faults\]"):
        load_scenario(p)


def _with_alpha_limit(tmp_path, value: str):
    p = tmp_path / "lim.toml"
    p.write_text(scenario_text().replace("settle_s = 2.0",
                                         f"settle_s = 2.0\nmax_alpha_deg = {value}"))
    return p


def test_alpha_limit_override_is_parsed_and_absent_from_the_digest_when_unset(tmp_path):
    plain = load_scenario(write_scenario(tmp_path, "plain"))
    assert plain.simulation.max_alpha_deg is None
    # unset, the key is not in what the digest covers: older campaigns keep their digests
    assert "max_alpha_deg" not in plain.to_dict()["simulation"]
    raised = load_scenario(_with_alpha_limit(tmp_path, "18.0"))
    assert raised.simulation.max_alpha_deg == 18.0
    assert raised.to_dict()["simulation"]["max_alpha_deg"] == 18.0
    assert raised.digest != plain.digest


@pytest.mark.parametrize("value", ["0.0", "-3.0", "91.0", "'high'"])
def test_alpha_limit_override_out_of_range_is_refused(tmp_path, value):
    with pytest.raises(ConfigError, match=r"lim\.toml.*simulation\.max_alpha_deg"):
        load_scenario(_with_alpha_limit(tmp_path, value))
