"""The array built-ins of Modelica 10.3 (size, ndims, sum, product, min, max, zeros, ones, fill,
identity, linspace, transpose, cat, scalar, vector) and the element-wise application of the
scalar built-ins (der, sin, ...), for the scalariser of ``arrays``."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from mdlsim.dsl import ast

from .arrays import ELEMENTWISE, REDUCTIONS, ArrayError, Scalariser, _map, _stack, fold, number


#: built-ins whose arguments after the first few (their scalar arguments, expanded as any other)
#: are array literals of data, passed on as written (the tables' nodes and values)
TAKES_ARRAY_LITERALS = {"table1D": 1, "table2D": 2}


class BuiltinScalariser(Scalariser):
    """The scalariser that also expands the array built-ins and maps the scalar ones."""

    def _Call(self, expr: ast.Call):
        return call(self, expr)


def call(s: Scalariser, expr: ast.Call):
    """A call of ``expr`` with its array arguments expanded (a scalar or an array of them)."""
    name = expr.name if len(expr.func.parts) == 1 else ""
    handler = _HANDLERS.get(name)
    if handler is not None:
        return handler(s, expr)
    if name in TAKES_ARRAY_LITERALS:
        n = TAKES_ARRAY_LITERALS[name]
        scalars = tuple(s.expand(a) for a in expr.args[:n])
        if any(isinstance(a, np.ndarray) for a in scalars):
            raise ArrayError(f"'{name}' takes a scalar argument (the table's input), not an array", expr.span)
        return replace(expr, args=scalars + tuple(expr.args[n:]))
    args = [s.expand(a) for a in expr.args]
    if name in ELEMENTWISE and len(args) == 1 and isinstance(args[0], np.ndarray):
        return _map(lambda e: replace(expr, args=(e,)), args[0])
    if any(isinstance(a, np.ndarray) for a in args):
        if name in SCALAR_BUILTINS:
            raise ArrayError(f"'{expr.name}' takes scalar arguments, not arrays", expr.span)
        # a user function: its array arguments as {...} of their elements, for the inlining
        args = [_literal(a, expr.span) if isinstance(a, np.ndarray) else a for a in args]
    out = replace(expr, args=tuple(args))
    dims = s.shapes.result(out) if name not in SCALAR_BUILTINS else None
    if not dims:
        return out
    result = np.empty(dims, dtype=object)          # an array output: one call per element
    for k in np.ndindex(*dims):
        result[k] = replace(out, element=k)
    return result


#: the scalar built-ins of more than one argument (an array argument there is an error)
SCALAR_BUILTINS = frozenset(("atan2", "smooth", "div", "mod", "rem", "min", "max", "integer", "pre", "noEvent",
                             "der", "initial"))


def _literal(values: np.ndarray, span: ast.Span) -> ast.ArrayLit:
    """An array of scalar expressions as nested {...} literals."""
    if values.ndim == 1:
        return ast.ArrayLit(tuple(values), span)
    return ast.ArrayLit(tuple(_literal(v, span) for v in values), span)


def _elements(s: Scalariser, expr: ast.Call) -> list:
    """The scalars a reduction goes through: of its one array argument, or of ``f(e for i in r)``."""
    if len(expr.args) != 1:
        raise ArrayError(f"'{expr.name}' of an array takes one argument", expr.span)
    values = s.expand(expr.args[0])
    if not isinstance(values, np.ndarray):
        return [values]
    return list(values.ravel())


def _reduction(s: Scalariser, expr: ast.Call):
    items = _elements(s, expr)
    if not items:
        return number(0.0 if expr.name == "sum" else 1.0, expr.span)
    return fold(REDUCTIONS[expr.name], items, expr.span)


def _min_max(s: Scalariser, expr: ast.Call):
    if len(expr.args) == 2:
        a, b = (s.expand(x) for x in expr.args)
        if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
            raise ArrayError(f"{expr.name}(a, b) of arrays: write {expr.name}(a) of one array", expr.span)
        return replace(expr, args=(a, b))
    items = _elements(s, expr)
    if not items:
        raise ArrayError(f"{expr.name}() of an empty array", expr.span)
    out = items[0]
    for item in items[1:]:
        out = replace(expr, args=(out, item), named_args=())
    return out


def _size(s: Scalariser, expr: ast.Call):
    if len(expr.args) == 2:
        return number(s.constant(expr), expr.span)
    shape = np.shape(s.expand(expr.args[0]))
    return np.array([number(n, expr.span) for n in shape], dtype=object)


def _ndims(s: Scalariser, expr: ast.Call):
    return number(len(np.shape(s.expand(expr.args[0]))), expr.span)


def _dims(s: Scalariser, args, span) -> tuple[int, ...]:
    dims = tuple(s.integer(a) for a in args)
    if not dims or any(n < 0 for n in dims):
        raise ArrayError("the sizes of an array are integers >= 0, at least one", span)
    return dims


def _filled(value, dims: tuple[int, ...]) -> np.ndarray:
    out = np.empty(dims, dtype=object)
    for k in np.ndindex(dims):
        out[k] = value
    return out


def _zeros_ones(s: Scalariser, expr: ast.Call):
    return _filled(number(0.0 if expr.name == "zeros" else 1.0, expr.span), _dims(s, expr.args, expr.span))


def _fill(s: Scalariser, expr: ast.Call):
    if len(expr.args) < 2:
        raise ArrayError("fill(value, n1, n2, ...) takes a value and at least one size", expr.span)
    value = s.expand(expr.args[0])
    if isinstance(value, np.ndarray):
        raise ArrayError("fill() of an array value is not supported", expr.span)
    return _filled(value, _dims(s, expr.args[1:], expr.span))


def _identity(s: Scalariser, expr: ast.Call):
    n = _dims(s, expr.args, expr.span)[0]
    out = _filled(number(0.0, expr.span), (n, n))
    for k in range(n):
        out[k, k] = number(1.0, expr.span)
    return out


def _linspace(s: Scalariser, expr: ast.Call):
    if len(expr.args) != 3:
        raise ArrayError("linspace(x1, x2, n) takes 3 arguments", expr.span)
    a, b = (s.expand(x) for x in expr.args[:2])
    n = s.integer(expr.args[2])
    if n < 2:
        raise ArrayError("linspace(x1, x2, n) needs n >= 2", expr.span)
    out = np.empty((n,), dtype=object)
    for k in range(n):
        weight = number(k / (n - 1), expr.span)
        out[k] = ast.BinaryOp("+", a, ast.BinaryOp("*", weight, ast.BinaryOp("-", b, a, expr.span), expr.span),
                              expr.span)
    return out


def _transpose(s: Scalariser, expr: ast.Call):
    value = s.expand(expr.args[0])
    if not isinstance(value, np.ndarray) or value.ndim != 2:
        raise ArrayError("transpose() takes a matrix", expr.span)
    return value.T.copy()


def _cat(s: Scalariser, expr: ast.Call):
    k = s.integer(expr.args[0])
    parts = [s.expand(a) for a in expr.args[1:]]
    if not parts or any(not isinstance(p, np.ndarray) or not 1 <= k <= p.ndim for p in parts):
        raise ArrayError(f"cat({k}, a, b, ...) joins arrays along their dimension {k}", expr.span)
    try:
        return np.concatenate(parts, axis=k - 1)
    except ValueError:
        raise ArrayError(f"cat({k}, ...): the arrays differ in their other dimensions", expr.span) from None


def _scalar(s: Scalariser, expr: ast.Call):
    value = s.expand(expr.args[0])
    if isinstance(value, np.ndarray):
        if value.size != 1:
            raise ArrayError(f"scalar() of an array of {value.size} elements", expr.span)
        return value.ravel()[0]
    return value


def _vector(s: Scalariser, expr: ast.Call):
    value = s.expand(expr.args[0])
    if not isinstance(value, np.ndarray):
        return _stack([value], expr.span)
    if sum(1 for n in value.shape if n > 1) > 1:
        raise ArrayError("vector() of an array with more than one dimension of size > 1", expr.span)
    return value.ravel().copy()


_HANDLERS = {"sum": _reduction, "product": _reduction, "min": _min_max, "max": _min_max, "size": _size,
             "ndims": _ndims, "zeros": _zeros_ones, "ones": _zeros_ones, "fill": _fill, "identity": _identity,
             "linspace": _linspace, "transpose": _transpose, "cat": _cat, "scalar": _scalar, "vector": _vector}
