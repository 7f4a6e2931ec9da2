"""pre() in initial equations (Modelica 8.6), for ``symbolic``.

At the start, pre(v) of a discrete variable v that an equation computes (``d = if time > 0.5 then
1 else 0``: not a state) is an unknown of its own: an initial equation ``pre(d) = 1`` (of parameters) gives it,
``fixed = true`` gives it the start value (for a discrete variable, fixed means pre(d) = d.start),
and otherwise pre(d) = d. pre(v) is substituted into the other initial equations (``x = pre(d)``)
and its own equation dropped. pre() of a state (a when-clause's variable among them: its value
before the start's event iteration) and of a continuous variable is the variable itself.
"""
from __future__ import annotations

import sympy as sp

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .ir import FlatModel, SymEquation


def _fixed_start(model: FlatModel, name: str, starts: dict) -> sp.Expr | None:
    """The start value of ``name`` where it has ``fixed = true``."""
    var = model.variable(name)
    fixed = var.attr("fixed") if var is not None else None
    if isinstance(fixed, ast.Bool) and fixed.value:
        return sp.sympify(starts.get(name, sp.Integer(0)))
    return None


def _definition(model: FlatModel, eq: SymEquation, pre: sp.Symbol) -> sp.Expr | None:
    """The value an initial equation ``pre(d) = e`` gives pre(d) (linear in it, e of parameters)."""
    r = eq.residual
    coefficient = sp.diff(r, pre)
    if coefficient.free_symbols or coefficient == 0 or coefficient.has(sp.Piecewise):
        return None
    value = sp.expand(pre - r / coefficient)
    if not all((v := model.variable(s.name)) is not None and v.is_parameter for s in value.free_symbols):
        return None
    return value


def resolve(initial: tuple[SymEquation, ...], model: FlatModel, computed: set[str], starts: dict,
            sink: DiagnosticSink) -> tuple[SymEquation, ...]:
    """``initial`` with every pre(v) resolved (see the module docstring); ``computed``: the
    discrete variables an equation computes."""
    values: dict[sp.Symbol, sp.Expr] = {}
    defining: dict[sp.Symbol, SymEquation] = {}
    kept = []
    for eq in initial:
        pres = [s for s in eq.residual.free_symbols if s.name.startswith("pre(") and s.name[4:-1] in computed]
        value = _definition(model, eq, pres[0]) if len(pres) == 1 else None
        if value is None or pres[0] in defining:
            kept.append(eq)
            continue
        defining[pres[0]] = eq
        values[pres[0]] = value
    for pre, eq in defining.items():
        name = pre.name[4:-1]
        if _fixed_start(model, name, starts) is not None:
            sink.add(f"pre({name}) has two values at the start: this initial equation and the start value of "
                     f"'{name}' with fixed = true (for a discrete variable, pre({name}) = {name}.start): "
                     "over-determined", eq.span)
    out = []
    for eq in kept:
        sub = {}
        for s in eq.residual.free_symbols:
            if not s.name.startswith("pre("):
                continue
            name = s.name[4:-1]
            start = _fixed_start(model, name, starts) if name in computed else None
            sub[s] = values.get(s, start if start is not None else sp.Symbol(name, real=True))
        out.append(SymEquation(residual=eq.residual.xreplace(sub), span=eq.span, text=eq.text, origin=eq.origin)
                   if sub else eq)
    return tuple(out)
