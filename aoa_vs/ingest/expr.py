"""Safe arithmetic expressions over named source channels (``0.5 * RHO * VTASCG**2``).

The text is parsed with :mod:`ast` and only a whitelist of nodes is accepted: numbers, channel
names, ``+ - * / **``, unary minus, and calls to the functions in :data:`FUNCTIONS`. Nothing is
ever passed to ``eval``. A channel whose name is not a Python identifier, or a channel given by
its 1-based position, is written ``ch("DAIL-L")`` or ``ch(28)``. A bare name that is not a
channel is looked up as a constant (the caller's lookup decides, see :meth:`Expression.evaluate`).

A *condition* (``parse_expression(..., condition=True)``, the mapping's sample selection) is
comparisons of such expressions (``< <= > >= == !=``, chained as ``100 < V < 200``) joined by
``and``, ``or`` and ``not``; it evaluates to a boolean array.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .units import G0_MPS2

#: Functions an expression may call (all element-wise, on float arrays).
FUNCTIONS: dict[str, Callable[..., np.ndarray]] = {
    "sqrt": np.sqrt,
    "abs": np.abs,
    "exp": np.exp,
    "log": np.log,
    "log10": np.log10,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "asin": np.arcsin,
    "acos": np.arccos,
    "atan": np.arctan,
    "atan2": np.arctan2,
    "radians": np.radians,
    "degrees": np.degrees,
    "min": np.minimum,
    "max": np.maximum,
}
#: Named constants (a channel of the same name shadows them).
CONSTANTS: dict[str, float] = {"pi": math.pi, "g0": G0_MPS2}

_COMPARE: dict[type, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ast.Lt: np.less,
    ast.LtE: np.less_equal,
    ast.Gt: np.greater,
    ast.GtE: np.greater_equal,
    ast.Eq: np.equal,
    ast.NotEq: np.not_equal,
}

_BINOPS: dict[type, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    ast.Add: np.add,
    ast.Sub: np.subtract,
    ast.Mult: np.multiply,
    ast.Div: np.divide,
    ast.Pow: np.power,
}

ChannelRef = str | int
Lookup = Callable[[ChannelRef], np.ndarray]


@dataclass(frozen=True)
class Expression:
    """A parsed, checked expression; :attr:`channels` lists what it reads, in order."""

    text: str
    tree: ast.Expression
    channels: tuple[ChannelRef, ...]
    condition: bool = False

    def evaluate(self, lookup: Lookup, has_channel: Callable[[ChannelRef], bool]) -> np.ndarray:
        """Evaluate on arrays: ``lookup(ref)`` returns a channel, ``has_channel`` tells which
        bare names are channels (the others must be constants)."""
        with np.errstate(all="ignore"):  # NaN/inf are caught by the import checks, by column
            value = _eval(self.tree.body, lookup, has_channel)
        return np.asarray(value, dtype=bool if self.condition else float)


def parse_expression(text: str, where: str, *, condition: bool = False) -> Expression:
    """Parse and check ``text``; :class:`ConfigError` naming ``where`` if it is not allowed.

    With ``condition``, ``text`` must be a condition (comparisons joined by and/or/not).
    """
    try:
        tree = ast.parse(str(text), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot parse expression {text!r} ({exc.msg})") from None
    refs: list[ChannelRef] = []
    if condition:
        _check_condition(tree.body, where, text, refs)
    else:
        _check(tree.body, where, text, refs)
    return Expression(text=str(text), tree=tree, channels=tuple(dict.fromkeys(refs)),
                      condition=condition)


def _check_condition(node: ast.AST, where: str, text: str, refs: list[ChannelRef]) -> None:
    if isinstance(node, ast.BoolOp):
        for value in node.values:
            _check_condition(value, where, text, refs)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
        _check_condition(node.operand, where, text, refs)
    elif isinstance(node, ast.Compare):
        bad = [type(op).__name__ for op in node.ops if type(op) not in _COMPARE]
        if bad:
            raise ConfigError(f"{where}: comparison {bad[0]} not allowed in condition {text!r}")
        for operand in (node.left, *node.comparators):
            _check(operand, where, text, refs)
    else:
        raise ConfigError(f"{where}: {text!r} is not a condition (compare signals, e.g. "
                          "'ALT > 3000 and TAS > 100')")


def _check(node: ast.AST, where: str, text: str, refs: list[ChannelRef]) -> None:
    def bad(what: str) -> ConfigError:
        return ConfigError(f"{where}: {what} not allowed in expression {text!r}")

    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, int | float):
            raise bad(f"constant {node.value!r}")
    elif isinstance(node, ast.Name):
        refs.append(node.id)
    elif isinstance(node, ast.BinOp):
        if type(node.op) not in _BINOPS:
            raise bad(f"operator {type(node.op).__name__}")
        _check(node.left, where, text, refs)
        _check(node.right, where, text, refs)
    elif isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, ast.USub | ast.UAdd):
            raise bad(f"operator {type(node.op).__name__}")
        _check(node.operand, where, text, refs)
    elif isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.keywords:
            raise bad("this call")
        name = node.func.id
        if name == "ch":
            if len(node.args) != 1 or not isinstance(node.args[0], ast.Constant):
                raise bad("ch() without one literal name or position")
            ref = node.args[0].value
            if isinstance(ref, bool) or not isinstance(ref, str | int):
                raise bad(f"ch({ref!r})")
            if isinstance(ref, int) and ref < 1:
                raise bad(f"ch({ref}) (positions are 1-based)")
            refs.append(ref)
            return
        if name not in FUNCTIONS:
            raise bad(f"function {name!r} (allowed: ch, {', '.join(FUNCTIONS)})")
        for arg in node.args:
            _check(arg, where, text, refs)
    else:
        raise bad(type(node).__name__)


def _eval(node: ast.AST, lookup: Lookup, has_channel: Callable[[ChannelRef], bool]):
    if isinstance(node, ast.BoolOp):
        combine = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        values = [_eval(v, lookup, has_channel) for v in node.values]
        out = values[0]
        for v in values[1:]:
            out = combine(out, v)
        return out
    if isinstance(node, ast.Compare):
        left = _eval(node.left, lookup, has_channel)
        out = True
        for op, right_node in zip(node.ops, node.comparators, strict=True):
            right = _eval(right_node, lookup, has_channel)
            out = np.logical_and(out, _COMPARE[type(op)](left, right))
            left = right
        return out
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.Not):
        return np.logical_not(_eval(node.operand, lookup, has_channel))
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        if has_channel(node.id) or node.id not in CONSTANTS:
            return lookup(node.id)
        return CONSTANTS[node.id]
    if isinstance(node, ast.BinOp):
        return _BINOPS[type(node.op)](
            _eval(node.left, lookup, has_channel), _eval(node.right, lookup, has_channel)
        )
    if isinstance(node, ast.UnaryOp):
        value = _eval(node.operand, lookup, has_channel)
        return -value if isinstance(node.op, ast.USub) else value
    assert isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
    if node.func.id == "ch":
        return lookup(node.args[0].value)  # type: ignore[attr-defined]
    return FUNCTIONS[node.func.id](*(_eval(a, lookup, has_channel) for a in node.args))
