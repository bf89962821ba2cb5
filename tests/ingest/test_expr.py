import numpy as np
import pytest

from aoa_vs.errors import ConfigError
from aoa_vs.ingest.expr import parse_expression

CHANNELS = {"RHO": np.array([1.0, 0.5]), "V": np.array([10.0, 20.0]),
            "DAIL-L": np.array([1.0, -1.0]), 3: np.array([2.0, 4.0]), "pi": np.array([7.0, 7.0])}


def run(text):
    e = parse_expression(text, "columns.x.expr")
    return e, e.evaluate(CHANNELS.__getitem__, CHANNELS.__contains__)


def test_dynamic_pressure():
    e, v = run("0.5 * RHO * V**2")
    np.testing.assert_allclose(v, [50.0, 100.0])
    assert e.channels == ("RHO", "V")


def test_channels_by_quoted_name_and_position_functions_and_constants():
    _, v = run("-ch('DAIL-L') + ch(3) / 2 + sqrt(abs(V - 1)) * 0 + g0 - 9.80665")
    np.testing.assert_allclose(v, [0.0, 3.0])
    _, v = run("degrees(atan2(V, V))")
    np.testing.assert_allclose(v, [45.0, 45.0])


def test_a_channel_shadows_a_constant():
    _, v = run("pi")
    np.testing.assert_allclose(v, [7.0, 7.0])


@pytest.mark.parametrize(
    "text",
    ["__import__('os').system('true')", "V.real", "V[0]", "lambda: 1", "V > 1", "'abc'",
     "open('x')", "ch(V)", "ch(0)", "sqrt(x=V)", "V if V else V", "[V]", "V // 2", "True"],
)
def test_anything_beyond_arithmetic_is_refused(text):
    with pytest.raises(ConfigError, match="columns.x.expr"):
        parse_expression(text, "columns.x.expr")


def test_syntax_error_is_a_config_error():
    with pytest.raises(ConfigError, match="cannot parse expression"):
        parse_expression("0.5 * (RHO", "columns.x.expr")


def cond(text):
    e = parse_expression(text, "select.where", condition=True)
    return e.evaluate(CHANNELS.__getitem__, CHANNELS.__contains__)


def test_conditions_compare_chain_and_combine():
    np.testing.assert_array_equal(cond("V > 15"), [False, True])
    np.testing.assert_array_equal(cond("5 < V <= 10"), [True, False])
    np.testing.assert_array_equal(cond("V > 15 or RHO == 1"), [True, True])
    np.testing.assert_array_equal(cond("not (V > 15) and 0.5 * RHO * V**2 >= 50"), [True, False])
    assert cond("V != 10").dtype == bool


@pytest.mark.parametrize("text", ["V", "V + 1", "V is V", "V in V", "V > 1 if V else V < 1"])
def test_a_condition_must_compare(text):
    with pytest.raises(ConfigError, match="select.where"):
        parse_expression(text, "select.where", condition=True)
