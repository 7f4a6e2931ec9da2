"""``min`` and ``max`` as ``Piecewise`` whose size grows linearly with their nesting.

``min(a, b)`` is ``Piecewise((a, a < b), (b, True))``: ``a`` appears in a value and in a condition.
Nested, as a saturation chain min(max(min(x, 2), -3), 4) is, the tree doubles with every level,
and sympy folds a condition that contains a ``Piecewise`` into one condition per combination of
the inner branches: a chain of 8 took 10 s to compile and then failed inside sympy, one of 10 two
minutes. A chain is instead kept as one clamp of its innermost argument: every composition of
min(., b) and max(., a) with x is clamp(x, L, U) = max(min(x, U), L) with L <= U, because

    min(clamp(x, L, U), b) = clamp(x, min(L, b), min(U, b)),
    max(clamp(x, L, U), a) = clamp(x, max(L, a), max(U, a)),

pointwise, for any numbers (the bounds keep L <= U). The bounds are folded where they are numbers
and nested the same way where they are not. A one-sided clamp is the plain min or max (the form
and the tie-breaking of a single min/max are unchanged); a two-sided one is
``Piecewise((L, x <= L), (U, x >= U), (x, True))``, equal at the ties too (it takes the bound
there, as max(min(x, U), L) does).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import sympy as sp

#: the clamps made, by the expression that stands for them (at most this many are remembered:
#: a forgotten one is then an ordinary argument, correct, only not merged)
MAX_REMEMBERED = 200_000


class _Clamp(NamedTuple):
    """max(min(x, upper), lower); None: unbounded on that side."""

    x: sp.Expr
    lower: sp.Expr | None
    upper: sp.Expr | None


_CLAMPS: dict[sp.Basic, _Clamp] = {}
#: is an expression free of everything that varies in time (numbers and parameters only)?
Constant = Callable[[sp.Expr], bool]


def relation(rel, a, b):
    """``rel(a, b)``; where both sides share a variable, as ``rel(a - b, 0)``: sympy's Piecewise
    recurses without end on some such conditions written side against side (e.g.
    min(SOC - SOC_min, SOC_max - SOC), symbols of those names)."""
    if a.free_symbols & b.free_symbols:
        return rel(a - b, 0)
    return rel(a, b)


def piecewise_min(a, b, constant: Constant | None = None):
    """min(a, b), merged into the clamp ``a`` or ``b`` stands for; ``constant(e)``: is ``e`` free
    of everything that varies in time (its bounds are then combined as sympy's Min/Max)."""
    inner, bound = _spine(a, b)
    if inner is None:
        return _made(_Clamp(a, None, b), sp.Piecewise((a, relation(sp.Lt, a, b)), (b, True)))
    lower = None if inner.lower is None else _combine(_MIN, inner.lower, bound, constant)
    upper = bound if inner.upper is None else _combine(_MIN, inner.upper, bound, constant)
    return _clamp(_Clamp(inner.x, lower, upper))


def piecewise_max(a, b, constant: Constant | None = None):
    """max(a, b), merged into the clamp ``a`` or ``b`` stands for (see :func:`piecewise_min`)."""
    inner, bound = _spine(a, b)
    if inner is None:
        return _made(_Clamp(a, b, None), sp.Piecewise((a, relation(sp.Gt, a, b)), (b, True)))
    lower = bound if inner.lower is None else _combine(_MAX, inner.lower, bound, constant)
    upper = None if inner.upper is None else _combine(_MAX, inner.upper, bound, constant)
    return _clamp(_Clamp(inner.x, lower, upper))


def _spine(a, b) -> tuple[_Clamp | None, sp.Expr]:
    """The clamp among the arguments (the first where both are), and the other argument."""
    if a in _CLAMPS:
        return _CLAMPS[a], b
    if b in _CLAMPS:
        return _CLAMPS[b], a
    return None, b


class _Op(NamedTuple):
    piecewise: Callable
    numeric: Callable
    unevaluated: type


def _combine(op: _Op, p, q, constant: Constant | None):
    """The min/max of two bounds: a number where both are; sympy's Min/Max where both are
    constant in time (no switch, nothing to differentiate); else the (merged) Piecewise."""
    if p.is_number and q.is_number and p.is_real and q.is_real:
        return sp.sympify(op.numeric(p, q))
    if constant is not None and constant(p) and constant(q):
        return op.unevaluated(p, q)
    return op.piecewise(p, q, constant)


def _clamp(c: _Clamp):
    """The expression of the clamp ``c`` (see the module docstring)."""
    x, lower, upper = c
    if lower is None and upper is None:
        return x
    if lower is None:
        expr = sp.Piecewise((x, relation(sp.Lt, x, upper)), (upper, True))
    elif upper is None:
        expr = sp.Piecewise((x, relation(sp.Gt, x, lower)), (lower, True))
    elif lower.is_number and upper.is_number and lower == upper:
        return lower
    else:
        expr = sp.Piecewise((lower, relation(sp.Le, x, lower)), (upper, relation(sp.Ge, x, upper)), (x, True))
    return _made(c, expr)


def _made(c: _Clamp, expr):
    if isinstance(expr, sp.Piecewise):
        if len(_CLAMPS) >= MAX_REMEMBERED:
            _CLAMPS.clear()
        _CLAMPS[expr] = c
    return expr


_MIN = _Op(piecewise_min, min, sp.Min)
_MAX = _Op(piecewise_max, max, sp.Max)
