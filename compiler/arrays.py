"""Scalarisation of array expressions (Modelica chapter 10): an expression of the flat model whose
operands are whole arrays, slices, array literals, matrices, ranges, comprehensions or array
built-ins becomes an array (a numpy object array) of scalar expressions, so that the passes after
``flatten`` see only scalar equations. Element ``x[2, 3]`` of an array variable ``x`` is the flat
variable named ``x[2,3]``.

``Scalariser.expand`` takes an expression whose references are already flat names (a whole array
is a reference to its flat base name, a slice keeps its evaluated subscripts) and returns either a
scalar expression or an array of them; ``constant`` evaluates the integer and real constants that
sizes, ranges and subscripts are made of. Errors are raised as ``ArrayError`` with the span of the
construct, and ``flatten`` turns them into diagnostics.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from mdlsim.dsl import ast
from mdlsim.dsl.ast import Span

#: built-in functions of one scalar argument applied element by element to an array
ELEMENTWISE = frozenset(("der", "sin", "cos", "tan", "asin", "acos", "atan", "sinh", "cosh", "tanh", "exp",
                         "log", "log10", "sqrt", "abs", "sign", "noEvent", "pre", "floor", "ceil", "integer"))
#: reductions of an array to a scalar, and the operator they fold with
REDUCTIONS = {"sum": "+", "product": "*"}
#: the largest number of elements an array may have (a guard against a size typed wrongly)
MAX_ELEMENTS = 10_000_000


class ArrayError(Exception):
    """An array expression that cannot be scalarised, with the place it is written."""

    def __init__(self, message: str, span: Span | None):
        super().__init__(message)
        self.message, self.span = message, span


@dataclass(frozen=True)
class Shapes:
    """What the scalariser knows of the flat model: ``dims(name)`` the dimensions of the array
    variable of flat base name ``name`` (None: not an array), ``binding(name)`` the value of a
    parameter or constant (None: none known)."""

    dims: Callable[[str], tuple[int, ...] | None]
    binding: Callable[[str], ast.Expr | None]
    #: the dimensions of the output a call of a user function gives (None: a scalar, or no such function)
    result: Callable[[ast.Call], tuple[int, ...] | None] = lambda call: None


def number(value: float, span: Span) -> ast.Number:
    """A number literal of ``value`` (an integer when it is one)."""
    if float(value).is_integer():
        return ast.Number(float(value), str(int(value)), span, True)
    return ast.Number(float(value), repr(float(value)), span)


def element_name(base: str, index: tuple[int, ...]) -> str:
    """The flat name of an element: ``x[2]``, ``A[1,3]``."""
    return f"{base}[{','.join(str(k) for k in index)}]"


def _span(expr) -> Span | None:
    return getattr(expr, "span", None)


class Scalariser:
    """Expands array expressions into arrays of scalar expressions (see the module docstring)."""

    def __init__(self, shapes: Shapes):
        self.shapes = shapes

    # ----------------------------------------------------------------- constants
    def constant(self, expr: ast.Expr, depth: int = 0) -> float:
        """The value of a constant expression (numbers, parameters and constants with a value,
        arithmetic, size()); raises ``ArrayError`` when it is not one."""
        if depth > 50:
            raise ArrayError("the value depends on itself", _span(expr))
        if isinstance(expr, ast.Number):
            return expr.value
        if isinstance(expr, ast.Bool):
            return float(expr.value)
        if isinstance(expr, ast.ComponentRef) and len(expr.parts) == 1 and not expr.parts[0].subscripts:
            binding = self.shapes.binding(expr.parts[0].name)
            if binding is not None:
                return self.constant(binding, depth + 1)
        if isinstance(expr, ast.UnaryOp) and expr.op in ("-", "+"):
            value = self.constant(expr.operand, depth + 1)
            return -value if expr.op == "-" else value
        if isinstance(expr, ast.BinaryOp) and expr.op.lstrip(".") in ("+", "-", "*", "/", "^"):
            a, b = self.constant(expr.left, depth + 1), self.constant(expr.right, depth + 1)
            return _ARITHMETIC[expr.op.lstrip(".")](a, b)
        if isinstance(expr, ast.Call) and expr.name in ("size", "integer", "div", "mod", "max", "min", "abs"):
            return self._constant_call(expr, depth)
        raise ArrayError("this must be a constant (a number, or a parameter or constant with a value)",
                         _span(expr))

    def _constant_call(self, expr: ast.Call, depth: int) -> float:
        if expr.name == "size":
            shape = np.shape(self.expand(expr.args[0]))
            if len(expr.args) == 1:
                raise ArrayError("size(a) without a dimension is an array; write size(a, 1)", expr.span)
            k = int(self.constant(expr.args[1], depth + 1))
            if not 1 <= k <= len(shape):
                raise ArrayError(f"size(a, {k}): the array has {len(shape)} dimension(s)", expr.span)
            return float(shape[k - 1])
        values = [self.constant(a, depth + 1) for a in expr.args]
        if expr.name == "integer":
            return float(np.floor(values[0]))
        if expr.name == "div":
            return float(np.trunc(values[0] / values[1]))
        if expr.name == "mod":
            return values[0] - np.floor(values[0] / values[1]) * values[1]
        if expr.name == "abs":
            return abs(values[0])
        return max(values) if expr.name == "max" else min(values)

    def integer(self, expr: ast.Expr) -> int:
        """A constant that must be an integer (a size, an index, a bound of a range)."""
        value = self.constant(expr)
        if not float(value).is_integer():
            raise ArrayError(f"this must be an integer, not {value:g}", _span(expr))
        return int(value)

    def range_values(self, expr: ast.Expr) -> list[float]:
        """The values a for-index takes: a range a:b, a:s:b, or a constant array {1, 3, 5}."""
        if isinstance(expr, ast.Range):
            start, stop = self.constant(expr.start), self.constant(expr.stop)
            step = self.constant(expr.step) if expr.step is not None else 1.0
            if step == 0:
                raise ArrayError("the step of a range is 0", expr.span)
            count = int(np.floor((stop - start) / step + 1e-9)) + 1
            return [start + k * step for k in range(max(count, 0))]
        values = self.expand(expr)
        if not isinstance(values, np.ndarray) or values.ndim != 1:
            raise ArrayError("a for-index needs a range a:b or a one-dimensional array", _span(expr))
        return [self.constant(v) for v in values]

    # ----------------------------------------------------------------- expansion
    def expand(self, expr: ast.Expr):
        """``expr`` as a scalar expression or a numpy object array of scalar expressions."""
        method = getattr(self, "_" + type(expr).__name__, None)
        if method is None:
            return expr
        return method(expr)

    def _ComponentRef(self, expr: ast.ComponentRef):
        if len(expr.parts) != 1:
            return expr
        part = expr.parts[0]
        dims = self.shapes.dims(part.name)
        if dims is None:
            if part.subscripts:
                raise ArrayError(f"'{part.name}' is not an array", expr.span)
            return expr
        whole = _reference_array(part.name, dims, expr.span)
        if not part.subscripts:
            return whole
        if len(part.subscripts) > len(dims):
            raise ArrayError(f"'{part.name}' has {len(dims)} dimension(s), indexed with {len(part.subscripts)}",
                             expr.span)
        index = tuple(self._subscript(s, n, part.name) for s, n in zip(part.subscripts, dims))
        picked = whole[index]
        return picked if isinstance(picked, np.ndarray) else picked

    def _subscript(self, sub: ast.Expr, size: int, name: str):
        """A numpy index (0-based) for one subscript of a dimension of ``size``."""
        if isinstance(sub, ast.ComponentRef) and sub.dotted == ":":
            return slice(None)
        values = self.expand(sub) if not isinstance(sub, ast.Range) else np.array(
            [number(v, sub.span) for v in self.range_values(sub)], dtype=object)
        if isinstance(values, np.ndarray):
            picked = [self._index(v, size, name, sub) for v in values.ravel()]
            return np.array(picked, dtype=int)
        return self._index(values, size, name, sub)

    def _index(self, expr: ast.Expr, size: int, name: str, where) -> int:
        k = self.integer(expr)
        if not 1 <= k <= size:
            raise ArrayError(f"index {k} of '{name}' is out of its bounds 1..{size}", _span(where))
        return k - 1

    def _Range(self, expr: ast.Range):
        return np.array([number(v, expr.span) for v in self.range_values(expr)], dtype=object)

    def _ArrayLit(self, expr: ast.ArrayLit):
        items = [self.expand(e) for e in expr.elements]
        return _stack(items, expr.span)

    def _MatrixLit(self, expr: ast.MatrixLit):
        rows = []
        for row in expr.rows:
            parts = [_at_least_2d(self.expand(e)) for e in row]
            if len({p.shape[0] for p in parts}) > 1:
                raise ArrayError("the elements of a row of [a, b; c, d] have different numbers of rows", expr.span)
            rows.append(np.concatenate(parts, axis=1))
        if len({r.shape[1] for r in rows}) > 1:
            raise ArrayError("the rows of [a, b; c, d] have different lengths", expr.span)
        return np.concatenate(rows, axis=0)

    def _Comprehension(self, expr: ast.Comprehension):
        items = [self.expand(e) for e in self.unrolled(expr.expr, expr.indices)]
        return _stack(items, expr.span) if items else np.empty((0,), dtype=object)

    def unrolled(self, body, indices: tuple[ast.ForIndex, ...]) -> list:
        """``body`` (an expression or a tuple of equations) once per value of the indices, the
        index names replaced by the values (the first index varies slowest)."""
        ranges = []
        for index in indices:
            if index.range is None:
                raise ArrayError(f"'for {index.name}' without 'in': write the range (for {index.name} in 1:n)",
                                 index.span)
            ranges.append([(index.name, number(v, index.span)) for v in self.range_values(index.range)])
        return [substitute(body, dict(combo)) for combo in itertools.product(*ranges)]

    def _UnaryOp(self, expr: ast.UnaryOp):
        operand = self.expand(expr.operand)
        if not isinstance(operand, np.ndarray):
            return replace(expr, operand=operand)
        return _map(lambda e: replace(expr, operand=e), operand)

    def _BinaryOp(self, expr: ast.BinaryOp):
        left, right = self.expand(expr.left), self.expand(expr.right)
        arrays = isinstance(left, np.ndarray), isinstance(right, np.ndarray)
        if not any(arrays):
            return replace(expr, left=left, right=right)
        op = expr.op
        if op == "*" and all(arrays):
            return _product(left, right, expr.span)
        if op in ("/", "^") and arrays[1]:
            raise ArrayError(f"'{op}' with an array on its right: write '.{op}' for element by element", expr.span)
        if all(arrays) and left.shape != right.shape:
            raise ArrayError(f"the arrays of '{op}' have the sizes {_size(left)} and {_size(right)}", expr.span)
        scalar_op = op.lstrip(".") if op.startswith(".") else op
        pair = np.broadcast_arrays(*(a if isinstance(a, np.ndarray) else np.array(a, dtype=object)
                                     for a in (left, right)))
        out = np.empty(pair[0].shape, dtype=object)
        for k in np.ndindex(out.shape):
            out[k] = ast.BinaryOp(scalar_op, pair[0][k], pair[1][k], expr.span)
        return out

    def _IfExpr(self, expr: ast.IfExpr):
        conditions = [self.expand(c) for c, _ in expr.branches]
        if any(isinstance(c, np.ndarray) for c in conditions):
            raise ArrayError("the condition of an if-expression must be a scalar", expr.span)
        values = [self.expand(v) for _, v in expr.branches] + [self.expand(expr.else_)]
        if not any(isinstance(v, np.ndarray) for v in values):
            return replace(expr, branches=tuple(zip(conditions, values[:-1])), else_=values[-1])
        shape = next(v.shape for v in values if isinstance(v, np.ndarray))
        if any(isinstance(v, np.ndarray) and v.shape != shape for v in values):
            raise ArrayError("the branches of an if-expression have different sizes", expr.span)
        out = np.empty(shape, dtype=object)
        for k in np.ndindex(shape):
            picks = [v[k] if isinstance(v, np.ndarray) else v for v in values]
            out[k] = ast.IfExpr(tuple(zip(conditions, picks[:-1])), picks[-1], expr.span)
        return out

    def _Call(self, expr: ast.Call):
        """Calls: expanded by ``array_builtins.BuiltinScalariser``; here their arguments only."""
        return replace(expr, args=tuple(self.expand(a) for a in expr.args))


def _reference_array(base: str, dims: tuple[int, ...], span: Span) -> np.ndarray:
    out = np.empty(dims, dtype=object)
    for k in np.ndindex(dims):
        name = element_name(base, tuple(i + 1 for i in k))
        out[k] = ast.ComponentRef((ast.RefPart(name, (), span),), span)
    return out


def _stack(items: list, span: Span) -> np.ndarray:
    shapes = {np.shape(i) for i in items}
    if len(shapes) > 1:
        raise ArrayError("the elements of {...} have different sizes", span)
    out = np.empty((len(items),) + (shapes.pop() if shapes else ()), dtype=object)
    for k, item in enumerate(items):
        out[k] = item
    return out


def _at_least_2d(value) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        out = np.empty((1, 1), dtype=object)
        out[0, 0] = value
        return out
    if value.ndim == 1:
        return value.reshape((value.shape[0], 1))        # a vector is a column in [a; b]
    return value


def _map(function, values: np.ndarray) -> np.ndarray:
    out = np.empty(values.shape, dtype=object)
    for k in np.ndindex(values.shape):
        out[k] = function(values[k])
    return out


def _size(value: np.ndarray) -> str:
    return "[" + ", ".join(str(n) for n in value.shape) + "]"


def fold(op: str, items: list, span: Span):
    """``items[0] op items[1] op ...`` (a balanced tree, so that long sums stay shallow); the sum of
    no items is 0 (a product of arrays whose inner size is 0)."""
    if not items:
        return number(0.0 if op == "+" else 1.0, span)
    if len(items) == 1:
        return items[0]
    middle = len(items) // 2
    return ast.BinaryOp(op, fold(op, items[:middle], span), fold(op, items[middle:], span), span)


def _product(a: np.ndarray, b: np.ndarray, span: Span):
    """The matrix product of Modelica 10.6.6: vector*vector (a scalar), matrix*vector, vector*matrix,
    matrix*matrix."""
    if a.ndim > 2 or b.ndim > 2 or a.shape[-1] != b.shape[0]:
        raise ArrayError(f"'*' of arrays of sizes {_size(a)} and {_size(b)}: the inner sizes differ "
                         "(write '.*' for element by element)", span)
    a2 = a.reshape((1, a.shape[0])) if a.ndim == 1 else a
    b2 = b.reshape((b.shape[0], 1)) if b.ndim == 1 else b
    out = np.empty((a2.shape[0], b2.shape[1]), dtype=object)
    for i, j in np.ndindex(out.shape):
        out[i, j] = fold("+", [ast.BinaryOp("*", a2[i, k], b2[k, j], span) for k in range(a2.shape[1])], span)
    if a.ndim == 1 and b.ndim == 1:
        return out[0, 0]
    if a.ndim == 1:
        return out[0, :]
    if b.ndim == 1:
        return out[:, 0]
    return out


def substitute(node, values: dict[str, ast.Expr], opaque: tuple[str, ...] = ()):
    """``node`` (an AST node, or a tuple of them) with every plain reference to a name of ``values``
    replaced by its value (the index of a for-equation or comprehension by a number); calls of the
    functions ``opaque`` names are kept as they are (an algorithm's ``pre(y)`` is y's value before the
    event, not the value an earlier statement assigned)."""
    if isinstance(node, tuple):
        return tuple(substitute(n, values, opaque) for n in node)
    if isinstance(node, ast.ComponentRef):
        first = node.parts[0]
        if len(node.parts) == 1 and first.name in values and not first.subscripts:
            return values[first.name]
        parts = tuple(replace(p, subscripts=substitute(p.subscripts, values, opaque)) for p in node.parts)
        return replace(node, parts=parts)
    if opaque and isinstance(node, ast.Call) and node.name in opaque:
        return node
    if isinstance(node, (ast.ForEquation, ast.Comprehension)):
        inner = {k: v for k, v in values.items() if k not in {i.name for i in node.indices}}
        indices = tuple(replace(i, range=substitute(i.range, values, opaque)) for i in node.indices)
        body_field = "equations" if isinstance(node, ast.ForEquation) else "expr"
        return replace(node, indices=indices, **{body_field: substitute(getattr(node, body_field), inner, opaque)})
    if not hasattr(node, "__dataclass_fields__") or isinstance(node, (ast.Span, ast.Number, ast.String, ast.Bool)):
        return node
    changes = {f: substitute(getattr(node, f), values, opaque) for f in node.__dataclass_fields__ if f != "span"}
    return replace(node, **changes)


_ARITHMETIC = {"+": lambda a, b: a + b, "-": lambda a, b: a - b, "*": lambda a, b: a * b,
               "/": lambda a, b: a / b, "^": lambda a, b: a ** b}
