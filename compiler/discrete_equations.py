"""Equations of a discrete variable from its own pre() (for ``symbolic``): the form of Modelica's
``Blocks.Logical.Hysteresis``, ``y = not pre(y) and u > uHigh or pre(y) and u >= uLow;``.

Such a variable (Boolean, Integer or discrete Real, set by an equation ``v = f(pre(v), ...)``
among the model's equations; or by ``v = f(...)`` where a when-clause reads pre(v), which is then
v's value before the event, its left limit) is a discrete state, as a when-clause's variable is: the continuous
system carries it with ``der(v) = 0``, and its equation becomes a *level* clause of the event
iteration (Modelica 8.6, appendix B). At every event instant each step of the iteration sets
``v := f(pre(v), ...)`` where that changes v, with pre(v) the value of the step before, until
v = f(v) holds; its start value (with ``fixed = true``, or an initial equation ``pre(v) = ...``) is
pre(v) at the start's iteration. The relations f reads are watched as events of the solver.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable

import sympy as sp

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .hybrid import as_number, integer_valued, place
from .ir import FlatEquation, FlatModel, WhenAction, WhenBranch, WhenClause

#: the types of a variable that changes at events only (a Real one must be declared discrete)
DISCRETE_TYPES = ("Integer", "Boolean")


def reads_pre_of(e: object, name: str) -> bool:
    """Whether the expression ``e`` (ast) calls ``pre(name)`` anywhere."""
    if isinstance(e, ast.Call):
        if e.func.dotted == "pre" and e.args and isinstance(e.args[0], ast.ComponentRef) \
                and e.args[0].dotted == name:
            return True
        return any(reads_pre_of(a, name) for a in e.args) or any(reads_pre_of(a.value, name)
                                                                  for a in e.named_args)
    if dataclasses.is_dataclass(e) and not isinstance(e, type):
        return any(reads_pre_of(getattr(e, f.name), name) for f in dataclasses.fields(e) if f.name != "span")
    if isinstance(e, tuple):
        return any(reads_pre_of(a, name) for a in e)
    return False


def _defined(model: FlatModel, eq: FlatEquation) -> str | None:
    """The discrete variable ``eq`` defines whose pre() the model reads, in this equation or in a
    when-clause (None: another equation)."""
    if not isinstance(eq.lhs, ast.ComponentRef):
        return None
    var = model.variable(eq.lhs.dotted)
    if var is None or var.is_parameter or not (var.type in DISCRETE_TYPES or var.variability == "discrete"):
        return None
    return var.name if reads_pre_of(eq.rhs, var.name) or reads_pre_of(model.whens, var.name) else None


def split(model: FlatModel, convert: Callable[[ast.Expr], sp.Basic],
          sink: DiagnosticSink) -> tuple[tuple[WhenClause, ...], tuple[FlatEquation, ...]]:
    """The level clauses of the model's equations ``v = f(pre(v), ...)`` (``convert``: an
    expression in sympy with its pre() calls kept), and the other equations."""
    clauses, rest = [], []
    for eq in model.equations:
        name = _defined(model, eq)
        if name is None:
            rest.append(eq)
            continue
        value = as_number(convert(eq.rhs))
        var = model.variable(name)
        if var.type == "Integer" and not integer_valued(model, value):
            sink.add(f"'{name}' is an Integer, and this equation gives it {sp.sstr(value)}, which is not an "
                     "Integer expression (a Real value): round it with integer(...) or floor(...)", eq.span)
            continue
        pre = sp.Symbol(f"pre({name})", real=True)
        action = WhenAction(kind="assign", target=name, value=value, span=eq.span)
        branch = WhenBranch(condition=sp.Ne(value, pre), actions=(action,), span=eq.span,
                            text=f"{place(eq.span)} (equation of {name} from pre({name}))")
        clauses.append(WhenClause(branches=(branch,), span=eq.span, level=True))
    return tuple(clauses), tuple(rest)
