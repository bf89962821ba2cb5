"""Derived signals lowered to straight-line code: values as numpy computes them, exact
derivatives with respect to ln W."""

from __future__ import annotations

import math

import numpy as np
import pytest

from aoa_vs.errors import ModelError
from aoa_vs.ingest.expr import parse_expression
from aoa_vs.runtime.expressions import PYTHON, assignments, compile_signal, parse

COLUMNS = ("gross_weight_lbs", "az_g", "qbar_psf", "theta_deg")
WEIGHT = ("gross_weight_lbs",)
X = {"gross_weight_lbs": 81234.5, "az_g": 1.07, "qbar_psf": 61.3, "theta_deg": 3.2}

EXPRESSIONS = [
    "gross_weight_lbs * az_g / qbar_psf / 1000",
    "gross_weight_lbs / qbar_psf / 1000",
    "-gross_weight_lbs ** 2 / 1e9 + +az_g",
    "sqrt(gross_weight_lbs) * cos(radians(theta_deg))",
    "exp(gross_weight_lbs / 1e5) + log(gross_weight_lbs) + log10(gross_weight_lbs * az_g)",
    "sin(gross_weight_lbs / 1e5) * tan(az_g) + abs(az_g - gross_weight_lbs / 1e4)",
    "asin(gross_weight_lbs / 2e5) + acos(gross_weight_lbs / 2e5) * atan(gross_weight_lbs / 1e5)",
    "atan2(gross_weight_lbs / 1e5, az_g) + degrees(atan2(az_g, gross_weight_lbs / 1e5))",
    "min(gross_weight_lbs / 1e5, az_g) + max(gross_weight_lbs / 1e5, az_g)",
    "(gross_weight_lbs / 1e5) ** az_g + az_g ** 3 + (gross_weight_lbs / 1e5) ** 0.5",
    "ch(\"qbar_psf\") * az_g",
]


def _run(text: str, x: dict[str, float]) -> tuple[float, float]:
    prog = compile_signal(parse(text, "s_norm"), COLUMNS, WEIGHT)
    roots = [prog.value] + ([prog.deriv] if prog.deriv is not None else [])
    scope = {"_m": math, "x": [x[c] for c in COLUMNS]}
    for name, expr in assignments(prog, "t", PYTHON, roots):
        scope[name] = eval(expr, scope)  # noqa: S307 - generated from the checked operations
    v = scope[f"t{prog.value}"]
    return v, (0.0 if prog.deriv is None else scope[f"t{prog.deriv}"])


@pytest.mark.parametrize("text", EXPRESSIONS)
def test_value_is_numpys_and_derivative_exact(text):
    v, d = _run(text, X)
    ref = parse_expression(text, "test").evaluate(lambda c: np.array([X[c]]), X.__contains__)
    assert v == pytest.approx(float(ref[0]), rel=4e-16, abs=0)

    def at(k):  # the value with the weight scaled by k
        return _run(text, {**X, "gross_weight_lbs": X["gross_weight_lbs"] * k})[0]

    h = 1e-6
    fd = (at(1 + h) - at(1 - h)) / (2 * h)
    assert d == pytest.approx(fd, rel=1e-7, abs=1e-9)


def test_the_lift_regressor_is_linear_in_the_weight():
    prog = compile_signal(parse("gross_weight_lbs * az_g / qbar_psf / 1000", "c"), COLUMNS,
                          WEIGHT)
    assert prog.deriv == prog.value  # d s / d ln W = s, the same temporary
    assert compile_signal(parse("az_g / qbar_psf", "c"), COLUMNS, WEIGHT).deriv is None


def test_unsupported_constructs_are_model_errors():
    for text, words in (("az_g if az_g else 1", "not allowed"), ("ch(2) * 1", "positional"),
                        ("atan2(az_g)", "takes 2")):
        with pytest.raises(ModelError, match=words):
            compile_signal(parse(text, "c"), COLUMNS)
