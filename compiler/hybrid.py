"""The discrete part of a model in sympy (for ``symbolic``): when-clauses (Modelica 8.3.5) and
assert-equations as ``Hybrid``, and the equations that make the variables the when-clauses assign
piecewise constant in the continuous system.

A variable assigned in a when-clause (``n = pre(n) + 1``, ``on = true``; Real, Integer or
Boolean) is a *discrete state*: the continuous system carries it as a state with ``der(v) = 0``
(one equation, so a when-equation defines its left-hand side as Modelica counts it), and the
event iteration of the forward run sets it. Booleans are 1 and 0. The converter (``symbolic``'s)
turns ``pre``, ``edge``, ``change``, ``sample`` and ``terminal`` into their symbols while
``in_when`` is set.
"""
from __future__ import annotations

from pathlib import Path

import sympy as sp
from sympy.logic.boolalg import BooleanAtom, BooleanFunction

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .ir import FlatAction, FlatModel, FlatWhen, Hybrid, SymEquation, WhenAction, WhenBranch, WhenClause

#: the level of an assert without one, and the names of the levels
DEFAULT_LEVEL = "error"
LEVELS = {"AssertionLevel.error": "error", "AssertionLevel.warning": "warning"}


def is_logical(e) -> bool:
    return isinstance(e, (sp.core.relational.Relational, BooleanFunction, BooleanAtom))


def as_number(e: sp.Basic) -> sp.Expr:
    """A Boolean value as 1/0 (an expression stays as it is)."""
    if e is sp.true:
        return sp.Integer(1)
    if e is sp.false:
        return sp.Integer(0)
    return sp.Piecewise((sp.Integer(1), e), (sp.Integer(0), True)) if is_logical(e) else e


def place(span: ast.Span) -> str:
    return f"{Path(span.file).name}:{span.line}" if span.file else f"line {span.line}"


def integer_valued(model: FlatModel, e: sp.Basic) -> bool:
    """Whether ``e`` is an Integer expression: integers, Integer and Boolean variables and
    parameters (and their pre()), sums, products and powers of them, floor, ceil, integer,
    div, mod, rem, and if-expressions of them."""
    if e.is_Integer or isinstance(e, BooleanAtom):
        return True
    if isinstance(e, sp.Symbol):
        name = e.name[4:-1] if e.name.startswith("pre(") else e.name
        var = model.variable(name)
        return var is not None and var.type in ("Integer", "Boolean")
    if isinstance(e, (sp.floor, sp.ceiling, sp.sign)):
        return True
    if isinstance(e, sp.Pow):
        return integer_valued(model, e.base) and e.exp.is_Integer and e.exp >= 0
    if isinstance(e, sp.Piecewise):
        return all(integer_valued(model, value) for value, _ in e.args)
    if isinstance(e, (sp.Add, sp.Mul)):
        return all(integer_valued(model, arg) for arg in e.args)
    return False


class _Clauses:
    """The conversion of one model's ``FlatWhen``s with ``conv`` (reporting to ``sink``)."""

    def __init__(self, model: FlatModel, conv, sink: DiagnosticSink):
        self.model, self.conv, self.sink = model, conv, sink
        self.assigned: dict[str, ast.Span] = {}        # discrete state -> the clause that assigns it
        self.section_of: dict[str, int] = {}           # ... its algorithm section (-1: a when-equation)

    def expr(self, e: ast.Expr, action: bool = False) -> sp.Basic:
        """``e`` converted in the when-clause; ``action``: a value set at the event (not watched)."""
        self.conv.in_when, self.conv.in_action = True, action
        try:
            return self.conv.expr(e)
        finally:
            self.conv.in_when, self.conv.in_action = False, False

    def clause(self, flat: FlatWhen, index: int) -> WhenClause:
        branches = []
        mine: set[str] = set()
        for (cond, actions), span in zip(flat.branches, flat.branch_spans or (flat.span,) * len(flat.branches)):
            condition = self.expr(cond)
            if not is_logical(condition) and not isinstance(condition, sp.Symbol):
                self.sink.add("the condition of a when-clause must be a Boolean expression", span)
                condition = sp.false
            acts = tuple(a for a in (self.action(a, mine, flat.section) for a in actions) if a is not None)
            what = "assert" if flat.checked_at_start else "when"
            branches.append(WhenBranch(condition=condition, actions=acts, span=span, text=f"{place(span)} ({what})"))
        for name in mine:
            self.assigned.setdefault(name, flat.span)
            self.section_of.setdefault(name, flat.section)
        return WhenClause(branches=tuple(branches), span=flat.span, checked_at_start=flat.checked_at_start)

    def action(self, a: FlatAction, mine: set[str], section: int = -1) -> WhenAction | None:
        if a.kind in ("assign", "reinit"):
            var = self.model.variable(a.target)
            if var is None or var.is_parameter or (var.causality == "input" and var.top_level):
                what = "not a variable" if var is None else "a parameter" if var.is_parameter else "an input"
                self.sink.add(f"'{a.target}' is {what}: a when-clause cannot "
                              f"{'assign' if a.kind == 'assign' else 'reinit'} it", a.span)
                return None
            if a.kind == "assign":
                if a.target in self.assigned and not (section >= 0 and self.section_of[a.target] == section):
                    self.sink.add(f"'{a.target}' is assigned in two when-clauses (the other at "
                                  f"{place(self.assigned[a.target])}): a variable has one defining when-clause "
                                  "(use elsewhen)", a.span)
                    return None
                mine.add(a.target)
            value = as_number(self.expr(a.value, action=True))
            if var.type == "Integer" and not self.integer_valued(value):
                what = "reinit" if a.kind == "reinit" else "assignment"
                self.sink.add(f"'{a.target}' is an Integer, and this {what} gives it {sp.sstr(value)}, which is "
                              "not an Integer expression (a Real value): round it with integer(...) or floor(...)",
                              a.span)
                return None
            return WhenAction(kind=a.kind, target=a.target, value=value, span=a.span)
        if a.kind == "assert":
            return WhenAction(kind="assert", value=self.expr(a.value), message=self.message(a.args[0], a.span),
                              level=self.level(a.args[1:], a.span), span=a.span)
        when = sp.true if a.value is None else self.expr(a.value)       # (under an if-equation's branch)
        return WhenAction(kind="terminate", value=when, message=self.message(a.args[0], a.span), span=a.span)

    def integer_valued(self, e: sp.Basic) -> bool:
        return integer_valued(self.model, e)

    def message(self, e: ast.Expr, span: ast.Span) -> str:
        if isinstance(e, ast.String):
            return e.value
        self.sink.add("the message of assert() and terminate() must be a string literal", span)
        return ""

    def level(self, args, span: ast.Span) -> str:
        if not args:
            return DEFAULT_LEVEL
        name = args[0].dotted if isinstance(args[0], ast.ComponentRef) else ""
        if name not in LEVELS:
            self.sink.add("the level of assert() must be AssertionLevel.error or AssertionLevel.warning", span)
            return DEFAULT_LEVEL
        return LEVELS[name]


def hybrid_part(model: FlatModel, conv, sink: DiagnosticSink,
                extra: tuple[WhenClause, ...] = ()) -> tuple[Hybrid | None, tuple[SymEquation, ...]]:
    """The model's ``Hybrid`` (None without when-clauses) and the equations ``der(v) = 0`` of its
    discrete states (one each, placed at the clause that assigns it); ``extra``: clauses made in
    sympy already (the assert statements of inlined functions)."""
    if not model.whens and not conv.samples and not extra:
        return None, ()
    conv_clauses = _Clauses(model, conv, sink)
    clauses = tuple(conv_clauses.clause(w, k) for k, w in enumerate(model.whens)) + extra
    for clause in extra:                    # the clocked partitions' clauses assign their variables
        for branch in clause.branches:
            for a in branch.actions:
                if a.kind == "assign" and clause.level and a.target in conv_clauses.assigned:
                    sink.add(f"'{a.target}' is defined by this equation and assigned in the when-clause at "
                             f"{place(conv_clauses.assigned[a.target])}: a variable has one defining equation",
                             a.span)
                elif a.kind == "assign":
                    conv_clauses.assigned.setdefault(a.target, clause.span)
    order = [v.name for v in model.variables if v.name in conv_clauses.assigned]
    equations = tuple(SymEquation(residual=sp.Symbol(f"der({name})", real=True), span=conv_clauses.assigned[name],
                                  text=f"{name} is constant between events (when-clause)", origin="when")
                      for name in order)
    return Hybrid(clauses=clauses, samples=tuple(conv.samples), discrete_states=tuple(order)), equations
