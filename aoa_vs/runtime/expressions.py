"""Derived signals (``[derived]`` of a fit configuration) as straight-line programs.

A derived signal such as ``gross_weight_fms_lbs * az_g / qbar_psf / 1000`` is parsed and
checked by :func:`aoa_vs.ingest.expr.parse_expression` (the language the fit uses) and lowered
here into a flat list of primitive operations over the model's input vector. The same program
is printed as Python statements for the runtime (:mod:`.features`) and as C99 statements
for the export (:mod:`aoa_vs.export`), so both compute the very operations the batch fit
computes with numpy, in the same order.

Each program also carries the forward-mode derivative of the signal with respect to ``ln W``
for the weight columns ``W`` (``dW / d ln W = W``): the sensitivity the in-flight calibration
needs. Operations whose derivative is identically zero are not emitted.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from ..errors import ModelError

#: (kind, arguments) of one operation; arguments are temporaries (int) except for ``col``
#: (an input index) and ``const`` (a float). ``call`` has the function name first.
Op = tuple[str, tuple]

#: Functions of the expression language and their one-argument/two-argument arity.
ARITY = {"sqrt": 1, "abs": 1, "exp": 1, "log": 1, "log10": 1, "sin": 1, "cos": 1, "tan": 1,
         "asin": 1, "acos": 1, "atan": 1, "atan2": 2, "min": 2, "max": 2,
         "radians": 1, "degrees": 1}
_BINOPS = {ast.Add: "add", ast.Sub: "sub", ast.Mult: "mul", ast.Div: "div", ast.Pow: "pow"}


@dataclass(frozen=True)
class Parsed:
    """A parsed derived-signal expression and the data columns it reads, in order."""

    name: str
    text: str
    tree: ast.expr
    columns: tuple[str, ...]


def parse(text: str, name: str) -> Parsed:
    """Parse with the fit's expression language; every bare name is a data column (as in
    :func:`aoa_vs.ident.config.expand_derived`)."""
    from ..ingest.expr import parse_expression

    try:
        expr = parse_expression(text, f"derived signal {name!r}")
    except Exception as exc:  # ConfigError: the model file, not a config file, is at fault
        raise ModelError(str(exc)) from None
    bad = [c for c in expr.channels if not isinstance(c, str)]
    if bad:
        raise ModelError(f"derived signal {name!r}: positional channel ch({bad[0]}) is not a "
                         "data column")
    return Parsed(name, text, expr.tree.body, tuple(str(c) for c in expr.channels))


@dataclass(frozen=True)
class Program:
    """Straight-line code: ``ops[k]`` defines temporary ``k``; ``value`` and ``deriv`` are the
    temporaries holding the signal and its derivative w.r.t. ln W (``None``: identically 0)."""

    name: str
    ops: tuple[Op, ...]
    value: int
    deriv: int | None


class _Builder:
    def __init__(self, columns: Mapping[str, int], weights: set[str]):
        self.columns, self.weights = columns, weights
        self.ops: list[Op] = []
        self._memo: dict[Op, int] = {}

    def emit(self, kind: str, *args) -> int:
        op = (kind, tuple(args))
        if op not in self._memo:  # one temporary per distinct operation
            self.ops.append(op)
            self._memo[op] = len(self.ops) - 1
        return self._memo[op]

    def const(self, v: float) -> int:
        if not math.isfinite(v):
            raise ModelError(f"constant {v!r} is not finite")
        return self.emit("const", float(v))

    # derivative helpers: None is an identically-zero derivative
    def d_add(self, a: int | None, b: int | None) -> int | None:
        if a is None:
            return b
        return a if b is None else self.emit("add", a, b)

    def d_sub(self, a: int | None, b: int | None) -> int | None:
        if b is None:
            return a
        return self.emit("neg", b) if a is None else self.emit("sub", a, b)

    def d_scale(self, d: int | None, f: int) -> int | None:
        return None if d is None else self.emit("mul", d, f)

    def lower(self, node: ast.expr) -> tuple[int, int | None]:
        e = self.emit
        if isinstance(node, ast.Constant):
            return self.const(float(node.value)), None
        if isinstance(node, ast.Name | ast.Call) and _column_name(node) is not None:
            name = _column_name(node)
            v = e("col", self.columns[name])
            return v, (v if name in self.weights else None)
        if isinstance(node, ast.UnaryOp):
            a, da = self.lower(node.operand)
            if isinstance(node.op, ast.UAdd):
                return a, da
            return e("neg", a), (None if da is None else e("neg", da))
        if isinstance(node, ast.BinOp):
            return self._binop(_BINOPS[type(node.op)], node)
        if isinstance(node, ast.Call):
            return self._call(node.func.id, [self.lower(a) for a in node.args])  # type: ignore
        raise ModelError(f"unsupported expression node {type(node).__name__}")

    def _binop(self, kind: str, node: ast.BinOp) -> tuple[int, int | None]:
        e = self.emit
        a, da = self.lower(node.left)
        b, db = self.lower(node.right)
        v = e(kind, a, b)
        if kind == "add":
            return v, self.d_add(da, db)
        if kind == "sub":
            return v, self.d_sub(da, db)
        if kind == "mul":
            return v, self.d_add(self.d_scale(da, b), self.d_scale(db, a))
        if kind == "div":  # (da - v db) / b
            num = self.d_sub(da, self.d_scale(db, v))
            return v, None if num is None else e("div", num, b)
        # pow: constant exponent c -> c a^(c-1) da; otherwise v (db ln a + b da / a)
        if db is None:
            if da is None:
                return v, None
            c = self.ops[b][1][0] if self.ops[b][0] == "const" else None
            if c == 1.0:
                return v, da
            base = a if c == 2.0 else e("pow", a, self.const(c - 1.0) if c is not None
                                        else e("sub", b, self.const(1.0)))
            return v, e("mul", e("mul", b, base), da)
        t = self.d_scale(db, e("call", "log", a))
        t = self.d_add(t, None if da is None else e("div", e("mul", b, da), a))
        return v, e("mul", v, t)

    def _call(self, fn: str, args: list[tuple[int, int | None]]) -> tuple[int, int | None]:
        e = self.emit
        if len(args) != ARITY.get(fn, -1):
            raise ModelError(f"function {fn}() takes {ARITY.get(fn)} argument(s), got "
                             f"{len(args)}")
        if fn in ("radians", "degrees"):  # numpy and libm: x * (pi/180), x * (180/pi)
            k = self.const(math.pi / 180.0 if fn == "radians" else 180.0 / math.pi)
            (a, da), = args
            return e("mul", a, k), self.d_scale(da, k)
        if fn in ("atan2", "min", "max"):
            (a, da), (b, db) = args
            v = e("call", fn, a, b)
            if da is None and db is None:
                return v, None
            if fn == "atan2":  # d atan2(a, b) = (b da - a db) / (a^2 + b^2)
                num = self.d_sub(self.d_scale(da, b), self.d_scale(db, a))
                den = e("add", e("mul", a, a), e("mul", b, b))
                return v, e("div", num, den)
            zero = self.const(0.0)
            first, second = (a, b) if fn == "min" else (b, a)
            return v, e("select", first, second, da if da is not None else zero,
                        db if db is not None else zero)
        (a, da), = args
        v = e("call", fn, a)
        if da is None:
            return v, None
        one = self.const(1.0)
        if fn == "sqrt":
            g = e("div", self.const(0.5), v)
        elif fn == "abs":
            g = e("sign", a)
        elif fn == "exp":
            g = v
        elif fn == "log":
            g = e("div", one, a)
        elif fn == "log10":
            g = e("div", self.const(1.0 / math.log(10.0)), a)
        elif fn == "sin":
            g = e("call", "cos", a)
        elif fn == "cos":
            g = e("neg", e("call", "sin", a))
        elif fn == "tan":
            g = e("add", one, e("mul", v, v))
        elif fn in ("asin", "acos"):
            g = e("div", one, e("call", "sqrt", e("sub", one, e("mul", a, a))))
            g = g if fn == "asin" else e("neg", g)
        else:  # atan
            g = e("div", one, e("add", one, e("mul", a, a)))
        return v, e("mul", g, da)


def _column_name(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "ch":
        return str(node.args[0].value)  # type: ignore[attr-defined]
    return None


def compile_signal(parsed: Parsed, columns: Sequence[str], weight_columns: Sequence[str] = ()
                   ) -> Program:
    """Lower a parsed expression over the input vector ``columns``."""
    b = _Builder({c: i for i, c in enumerate(columns)}, set(weight_columns))
    v, d = b.lower(parsed.tree)
    return Program(parsed.name, tuple(b.ops), v, d)


# ------------------------------------------------------------------------ printing
@dataclass(frozen=True)
class Dialect:
    """How a target language writes inputs, literals, functions and the ternary."""

    col: Callable[[int], str]
    const: Callable[[float], str]
    func: Callable[[str], str]
    select: Callable[[str, str, str, str], str]  # (a, b, x, y): a <= b ? x : y


_INFIX = {"add": "+", "sub": "-", "mul": "*", "div": "/"}


def format_op(op: Op, ref: Callable[[int], str], lang: Dialect) -> str:
    """One operation as an expression of ``lang``; ``ref(k)`` names temporary ``k``."""
    kind, args = op
    if kind == "col":
        return lang.col(args[0])
    if kind == "const":
        return lang.const(args[0])
    if kind == "neg":
        return f"-{ref(args[0])}"
    if kind in _INFIX:
        return f"{ref(args[0])} {_INFIX[kind]} {ref(args[1])}"
    if kind == "pow":
        return f"{lang.func('pow')}({ref(args[0])}, {ref(args[1])})"
    if kind == "sign":
        a = ref(args[0])
        return f"(({a} > 0) - ({a} < 0))"
    if kind == "select":
        return lang.select(*(ref(i) for i in args))
    if kind == "call":
        return f"{lang.func(args[0])}({', '.join(ref(i) for i in args[1:])})"
    raise ModelError(f"unknown operation {kind!r}")  # pragma: no cover


_PY_FUNCS = {"abs": "abs", "min": "min", "max": "max"}
PYTHON = Dialect(col=lambda c: f"x[{c}]", const=repr,
                 func=lambda f: _PY_FUNCS.get(f, f"_m.{f}"),
                 select=lambda a, b, x, y: f"({x} if {a} <= {b} else {y})")


def live(prog: Program, roots: Sequence[int]) -> set[int]:
    """The temporaries ``roots`` depend on (themselves included)."""
    out: set[int] = set()
    todo = [r for r in roots]
    while todo:
        k = todo.pop()
        if k in out:
            continue
        out.add(k)
        kind, args = prog.ops[k]
        if kind == "call":
            todo += args[1:]
        elif kind not in ("col", "const"):
            todo += args
    return out


def assignments(prog: Program, prefix: str, lang: Dialect, roots: Sequence[int]
                ) -> list[tuple[str, str]]:
    """``(temporary name, expression)`` of the operations of ``prog`` that ``roots`` need, in
    order; the temporaries are ``{prefix}{k}``."""
    def ref(k: int) -> str:
        return f"{prefix}{k}"

    need = live(prog, roots)
    return [(ref(k), format_op(op, ref, lang)) for k, op in enumerate(prog.ops) if k in need]


__all__ = ["Dialect", "PYTHON", "Parsed", "Program", "assignments", "compile_signal",
           "format_op", "live", "parse"]
