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


def pre_arguments(e: object, out: set[str]) -> set[str]:
    """The names v of the calls ``pre(v)`` anywhere in ``e`` (ast, or the dataclasses and tuples
    that hold it), added to ``out``."""
    if isinstance(e, ast.Call):
        if e.func.dotted == "pre" and e.args and isinstance(e.args[0], ast.ComponentRef):
            out.add(e.args[0].dotted)
        for a in e.args:
            pre_arguments(a, out)
        for a in e.named_args:
            pre_arguments(a.value, out)
    elif dataclasses.is_dataclass(e) and not isinstance(e, type):
        for f in dataclasses.fields(e):
            if f.name != "span":
                pre_arguments(getattr(e, f.name), out)
    elif isinstance(e, tuple):
        for a in e:
            pre_arguments(a, out)
    return out


def _defined(eq: FlatEquation, discrete: dict, in_whens: set[str]) -> str | None:
    """The discrete variable ``eq`` defines whose pre() the model reads, in this equation or in a
    when-clause (``in_whens``; None: another equation); ``discrete``: the discrete variables."""
    if not isinstance(eq.lhs, ast.ComponentRef) or eq.lhs.dotted not in discrete:
        return None
    name = eq.lhs.dotted
    return name if name in in_whens or name in pre_arguments(eq.rhs, set()) else None


def split(model: FlatModel, convert: Callable[[ast.Expr], sp.Basic],
          sink: DiagnosticSink) -> tuple[tuple[WhenClause, ...], tuple[FlatEquation, ...]]:
    """The level clauses of the model's equations ``v = f(pre(v), ...)`` (``convert``: an
    expression in sympy with its pre() calls kept), and the other equations."""
    clauses, rest = [], []
    discrete = {v.name: v for v in model.variables if not v.is_parameter
                and (v.type in DISCRETE_TYPES or v.variability == "discrete")}
    in_whens = pre_arguments(model.whens, set()) if discrete else set()
    for eq in model.equations:
        name = _defined(eq, discrete, in_whens) if discrete else None
        if name is None:
            rest.append(eq)
            continue
        value = as_number(convert(eq.rhs))
        var = discrete[name]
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
