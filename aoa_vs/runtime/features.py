"""The per-sample features of a sensor: signals, scaling, scheduling basis, envelope flag.

:func:`plan_features` says, in one target language (:class:`.expressions.Dialect`), how each
signal the model reads is obtained from the input vector (a column, or a derived signal's
straight-line program), and its derivative with respect to ``ln W``. The Python runtime
(:func:`feature_function`) and the C writer (:mod:`aoa_vs.export.c_sensor`) assemble the
scaled signals ``z = (x - center) / scale``, the basis ``ell`` (eq. 10) and the envelope test
from that plan, each in its own syntax, so they compute the same operations.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .expressions import PYTHON, Dialect, Program, assignments, compile_signal, parse
from .spec import SensorSpec


def signal_programs(spec: SensorSpec, initial_column: str | None = None
                    ) -> dict[str, Program | int]:
    """Per signal of ``spec`` (regressor and scheduling): its program (derived) or the index
    of its input column (the target: ``initial_column``'s index, its warm-up source)."""
    out: dict[str, Program | int] = {}
    for s in spec.signals:
        if s.expression is not None:
            out[s.name] = compile_signal(parse(s.expression, s.name), spec.columns,
                                         spec.weight_columns)
        elif s.name == spec.target.name:
            out[s.name] = spec.columns.index(initial_column or s.name)
        else:
            out[s.name] = spec.columns.index(s.name)
    return out


@dataclass(frozen=True)
class FeaturePlan:
    """How to obtain every signal of a sensor in one language.

    ``assignments``: temporaries of the derived signals, in order; ``value[name]`` and
    ``deriv[name]`` the expressions of a signal's physical value and of its derivative with
    respect to ``ln W`` (``None``: identically zero, or no sensitivity wanted);
    ``sensitivity``: some regressor or scheduling signal depends on the weight;
    ``envelope``: (signal, lower, upper) limits of the training envelope.
    """

    assignments: list[tuple[str, str]]
    value: dict[str, str]
    deriv: dict[str, str | None]
    sensitivity: bool
    scheduling_sensitivity: bool
    envelope: list[tuple[str, float, float]]


def plan_features(spec: SensorSpec, lang: Dialect, sensitivity: bool = True,
                  initial_column: str | None = None) -> FeaturePlan:
    progs = signal_programs(spec, initial_column)
    want = sensitivity and bool(spec.weight_columns)
    lines: list[tuple[str, str]] = []
    value: dict[str, str] = {}
    deriv: dict[str, str | None] = {}
    for k, s in enumerate(spec.signals):
        p = progs[s.name]
        if isinstance(p, int):
            value[s.name] = lang.col(p)
            is_w = spec.columns[p] in spec.weight_columns and s.name != spec.target.name
            deriv[s.name] = lang.col(p) if (is_w and want) else None
        else:
            d = p.deriv if want else None
            lines += assignments(p, f"t{k}_", lang, [p.value] + ([d] if d is not None else []))
            value[s.name] = f"t{k}_{p.value}"
            deriv[s.name] = None if d is None else f"t{k}_{d}"
    env = spec.envelope
    limits = [] if env is None else list(zip(env.signals, env.lower, env.upper, strict=True))
    for name, _, _ in limits:
        if name not in value:  # an envelope signal the model reads as a plain column
            value[name] = lang.col(spec.columns.index(name))
    return FeaturePlan(
        lines, value, deriv,
        sensitivity=any(d is not None for d in deriv.values()),
        scheduling_sensitivity=any(deriv[s.name] is not None for s in spec.scheduling),
        envelope=limits,
    )


@dataclass(frozen=True)
class Features:
    """The generated Python feature function and what it returns, in order."""

    function: Callable[[Sequence[float]], tuple | None]
    source: str
    sensitivity: bool  # the regressor signals' derivatives are returned
    scheduling_sensitivity: bool  # the basis depends on the weight
    envelope: bool


def feature_function(spec: SensorSpec, sensitivity: bool = True,
                     initial_column: str | None = None) -> Features:
    """Generate the Python feature function of ``spec``.

    It returns ``(row, basis, outside)`` or ``None`` when an input or a derived signal is not
    finite: ``row`` the scaled regressor signals and a constant 1.0 (then, with a sensitivity,
    their derivatives and 0.0), the ring-buffer row of :class:`.sensor.StreamingSensor`;
    ``basis`` the list ``[ell]`` (``[ell, d ell / d ln W]`` with a sensitivity); ``outside``
    (only with an envelope) the envelope flag. The target's scaled value (its warm-up source)
    is not checked here.
    """
    plan = plan_features(spec, PYTHON, sensitivity, initial_column)
    lines = [f"{n} = {e}" for n, e in plan.assignments]
    value, deriv, sens = plan.value, plan.deriv, plan.sensitivity
    finite, z, dz = [], [], []
    for k, s in enumerate(spec.regressor_signals):
        lines.append(f"z{k} = ({value[s.name]} - {s.center!r}) / {s.scale!r}")
        z.append(f"z{k}")
        if s.name != spec.target.name:  # the target is read during warm-up only (step)
            finite.append(f"z{k}")
        d = deriv[s.name]
        dz.append("0.0" if d is None else f"{d} / {s.scale!r}")
    ell, dell = ["1.0"], ["0.0"]
    for k, (s, order) in enumerate(zip(spec.scheduling, spec.orders, strict=True)):
        lines.append(f"e{k} = ({value[s.name]} - {s.center!r}) / {s.scale!r}")
        finite.append(f"e{k}")
        d = deriv[s.name]
        if d is not None:
            lines.append(f"de{k} = {d} / {s.scale!r}")
        for j in range(1, order + 1):
            ell.append(f"e{k}" if j == 1 else f"e{k} ** {j}")
            dell.append("0.0" if d is None else f"de{k}" if j == 1 else
                        f"{j}.0 * e{k} ** {j - 1} * de{k}" if j > 2 else f"2.0 * e{k} * de{k}")
    finite += [value[n] for n in dict.fromkeys(n for n, _, _ in plan.envelope)]
    # one finiteness test: x - x is 0.0 for a finite x and NaN for NaN/inf
    check = " + ".join(f"({v} - {v})" for v in dict.fromkeys(finite)) or "0.0"
    lines += [f"if ({check}) != 0.0:", "    return None"]
    row = z + ["1.0"] + (dz + ["0.0"] if sens else [])
    basis = [f"[{', '.join(ell)}]"] + ([f"[{', '.join(dell)}]"] if sens else [])
    ret = [f"[{', '.join(row)}]", f"[{', '.join(basis)}]"]
    if plan.envelope:
        ret.append(" or ".join(f"not ({lo!r} <= {value[n]} <= {hi!r})"
                               for n, lo, hi in plan.envelope))
    lines.append(f"return ({', '.join(ret)},)")
    body = "\n".join("        " + ln for ln in lines)
    source = (f"def _features(x):\n    try:\n{body}\n"
              "    except (ArithmeticError, ValueError):\n        return None\n")
    scope: dict[str, object] = {"_m": math}
    # generated from the checked operation lists of .expressions and the model's numbers
    # (repr of floats, input indices): no text of the model file reaches the source
    exec(compile(source, f"<aoa_vs features {spec.source}>", "exec"), scope)  # noqa: S102
    return Features(scope["_features"], source, sens,  # type: ignore[arg-type]
                    plan.scheduling_sensitivity, bool(plan.envelope))


__all__ = ["FeaturePlan", "Features", "feature_function", "plan_features", "signal_programs"]
