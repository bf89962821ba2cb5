import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.ingest.units import conversion, convert, dimension_of, get_unit


@pytest.mark.parametrize(
    ("value", "src", "dst", "expected"),
    [
        (1.0, "kt", "m/s", 1852.0 / 3600.0),
        (100.0, "m/s", "kt", 100.0 * 3600.0 / 1852.0),
        (36.0, "km/h", "m/s", 10.0),
        (1.0, "ft/s", "m/s", 0.3048),
        (9.80665, "m/s^2", "g", 1.0),
        (1.0, "g", "ft/s^2", 9.80665 / 0.3048),
        (1.0, "hPa", "Pa", 100.0),
        (1.0, "kPa", "hPa", 10.0),
        (1.0, "psf", "Pa", 4.4482216152605 / 0.3048**2),  # 47.880259 Pa
        (2116.216623674, "lbf/ft^2", "hPa", 1013.25),
        (180.0, "deg", "rad", np.pi),
        (1.0, "rad/s", "deg/s", 180.0 / np.pi),
        (1000.0, "ft", "m", 304.8),
        (0.0, "degC", "K", 273.15),
        (32.0, "degF", "degC", 0.0),
        (212.0, "degF", "K", 373.15),
        (50.0, "%", "1", 0.5),
        (1.0, "lbf", "N", 4.4482216152605),
    ],
)
def test_known_conversions(value, src, dst, expected):
    assert convert(value, src, dst) == pytest.approx(expected, rel=1e-9)


def test_round_trip_is_identity():
    x = np.linspace(-50.0, 300.0, 11)
    for a, b in [("kt", "km/h"), ("degC", "degF"), ("psf", "hPa"), ("g", "m/s^2")]:
        np.testing.assert_allclose(convert(convert(x, a, b), b, a), x, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    ("alias", "name"),
    [("M/S**2", "m/s^2"), ("DEG/S", "deg/s"), ("Kg/m3", "kg/m^3"), ("°K", "K"),
     ("PROZENT", "%"), ("--", "1"), ("PA", "Pa"), ("kts", "kt"), ("psf", "lbf/ft^2")],
)
def test_file_spellings_are_aliases(alias, name):
    assert get_unit(alias).name == name


def test_units_of_different_dimensions_do_not_convert():
    with pytest.raises(ConfigError, match="cannot convert kt .speed. to g .acceleration."):
        conversion("kt", "g")


def test_unknown_unit_is_named():
    with pytest.raises(ConfigError, match="unknown unit 'furlong'"):
        get_unit("furlong")


def test_dimension_of():
    assert dimension_of("hPa") == dimension_of("psf") == "pressure"
