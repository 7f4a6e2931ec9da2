"""The conditions of conditional components (Modelica 4.4.5), for ``flatten``.

``HeatPort heatPort if useHeatPort;`` exists only when its condition holds. The condition is a
Boolean parameter expression, decided when the model is compiled: literals, parameters and
constants with values (their bindings followed, e.g. ``useHeatPort = use`` of an enclosing
model), relations, ``and``/``or``/``not`` and arithmetic. Anything else (a variable, a parameter
without a value, a function call) is refused with the place of the condition.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from mdlsim.dsl import ast

from .ir import FlatVariable

#: how deep bindings are followed before a condition is taken to depend on itself
_MAX_DEPTH = 50
#: relations and operators of a condition
_OPERATORS = {
    "==": lambda a, b: a == b, "<>": lambda a, b: a != b, "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b, ">=": lambda a, b: a >= b, "and": lambda a, b: bool(a) and bool(b),
    "or": lambda a, b: bool(a) or bool(b), "+": lambda a, b: a + b, "-": lambda a, b: a - b,
    "*": lambda a, b: a * b, "/": lambda a, b: a / b,
}
_RELATIONS = frozenset(("==", "<>", "<", "<=", ">", ">=", "and", "or"))


class ConditionError(Exception):
    """Why a condition cannot be decided when the model is compiled."""


@dataclass
class _Decision:
    lookup: Callable[[str], FlatVariable | None]
    used: set[str] = field(default_factory=set)


def decide(condition: ast.Expr, lookup: Callable[[str], FlatVariable | None]) -> tuple[bool, set[str]]:
    """The value of a (qualified) condition and the parameters it was decided by; ``lookup``
    gives the flat variable of a name (None: not declared, or not instantiated yet). Raises
    ``ConditionError`` when the condition is not a Boolean parameter expression."""
    decision = _Decision(lookup)
    value, boolean = _value(condition, decision, 0)
    if not boolean:
        raise ConditionError("it must be a Boolean expression, not a number")
    return bool(value), decision.used


def _value(expr: ast.Expr, d: _Decision, depth: int) -> tuple[float | bool, bool]:
    """(value, whether it is a Boolean) of ``expr``."""
    if depth > _MAX_DEPTH:
        raise ConditionError("its value depends on itself")
    if isinstance(expr, ast.Bool):
        return expr.value, True
    if isinstance(expr, ast.Number):
        return expr.value, False
    if isinstance(expr, ast.ComponentRef) and len(expr.parts) == 1 and not expr.parts[0].subscripts:
        return _parameter(expr.parts[0].name, d, depth)
    if isinstance(expr, ast.UnaryOp) and expr.op in ("not", "-", "+"):
        value, boolean = _value(expr.operand, d, depth + 1)
        if expr.op == "not":
            return not value, True
        return (-value if expr.op == "-" else value), boolean
    if isinstance(expr, ast.BinaryOp) and expr.op in _OPERATORS:
        a, _ = _value(expr.left, d, depth + 1)
        b, _ = _value(expr.right, d, depth + 1)
        return _OPERATORS[expr.op](a, b), expr.op in _RELATIONS
    if isinstance(expr, ast.IfExpr):
        for cond, branch in expr.branches:
            if _value(cond, d, depth + 1)[0]:
                return _value(branch, d, depth + 1)
        return _value(expr.else_, d, depth + 1)
    raise ConditionError(f"'{_text(expr)}' is not a parameter expression known when the model is compiled")


def _parameter(name: str, d: _Decision, depth: int) -> tuple[float | bool, bool]:
    var = d.lookup(name)
    if var is None:
        raise ConditionError(f"'{name}' is not known when the condition is decided (a Real parameter of an "
                             "enclosing class must be declared before the component, Boolean and Integer ones "
                             "anywhere)")
    if var.variability not in ("parameter", "constant"):
        raise ConditionError(f"'{name}' is a {var.variability} variable, not a parameter")
    if var.binding is None:
        raise ConditionError(f"the parameter '{name}' has no value")
    d.used.add(name)
    value, boolean = _value(var.binding, d, depth + 1)
    return value, boolean or var.type == "Boolean"


def _text(expr: ast.Expr) -> str:
    if isinstance(expr, ast.ComponentRef):
        return expr.dotted
    if isinstance(expr, ast.Call):
        return f"{expr.name}(...)"
    return type(expr).__name__
