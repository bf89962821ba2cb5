"""Safe arithmetic expressions over named source channels (``0.5 * RHO * VTASCG**2``).

The text is parsed with :mod:`ast` and only a whitelist of nodes is accepted: numbers, channel
names, ``+ - * / **``, unary minus, and calls to the functions in :data:`FUNCTIONS`. Nothing is
ever passed to ``eval``. A channel whose name is not a Python identifier, or a channel given by
its 1-based position, is written ``ch("DAIL-L")`` or ``ch(28)``.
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

    def evaluate(self, lookup: Lookup, has_channel: Callable[[ChannelRef], bool]) -> np.ndarray:
        """Evaluate on arrays: ``lookup(ref)`` returns a channel, ``has_channel`` tells which
        bare names are channels (the others must be constants)."""
        with np.errstate(all="ignore"):  # NaN/inf are caught by the import checks, by column
            return np.asarray(_eval(self.tree.body, lookup, has_channel), dtype=float)


def parse_expression(text: str, where: str) -> Expression:
    """Parse and check ``text``; :class:`ConfigError` naming ``where`` if it is not allowed."""
    try:
        tree = ast.parse(str(text), mode="eval")
    except SyntaxError as exc:
        raise ConfigError(f"{where}: cannot parse expression {text!r} ({exc.msg})") from None
    refs: list[ChannelRef] = []
    _check(tree.body, where, text, refs)
    return Expression(text=str(text), tree=tree, channels=tuple(dict.fromkeys(refs)))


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
