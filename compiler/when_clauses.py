"""When-equations (Modelica 8.3.5) and assert-equations (8.3.7) as ``FlatWhen`` records, for
``flatten``.

``when c1 then A elsewhen c2 then B end when;`` becomes one clause of two branches, each with its
condition and its equations qualified and scalarised: ``v = expr`` (an assignment of ``v`` at the
event; an array equation one per element), ``reinit(x, expr)``, ``assert(...)`` and
``terminate(msg)``. An ``assert(cond, msg, level)`` among the model's equations is a clause whose
one branch fires where ``cond`` becomes false, checked at the start too. What a when-clause may
not hold is refused here, by name.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .ir import FlatAction, FlatWhen

#: the calls a when-clause's branch may hold, with their numbers of arguments (least, most)
_CALLS = {"reinit": (2, 2), "assert": (2, 3), "terminate": (1, 1)}


class WhenFlattener:
    """Turns when- and assert-equations into ``FlatWhen``s: ``qualify`` gives an expression flat
    names, ``expand`` scalarises it (an array for array expressions)."""

    def __init__(self, qualify: Callable[[ast.Expr], ast.Expr], expand: Callable, sink: DiagnosticSink):
        self.qualify, self.expand, self.sink = qualify, expand, sink

    def scalar(self, e: ast.Expr, span: ast.Span, what: str) -> ast.Expr | None:
        value = self.expand(self.qualify(e))
        if isinstance(value, np.ndarray):
            self.sink.add(f"{what} of arrays in when-equations are not supported yet: write one per element "
                          "(v[1] = ...)", span)
            return None
        return value

    def when(self, item: ast.WhenEquation) -> FlatWhen | None:
        """The clause; a vector condition ``when {c1, c2} then`` (it acts where any of them becomes
        true) is one branch per element, each with the branch's equations."""
        branches, spans = [], []
        for condition, body in item.branches:
            conds = self.conditions(condition, item.span)
            groups = [self.action(e) for eq in body for e in _tuple_split(eq)]
            if conds is None or any(a is None for a in groups):
                return None
            actions = tuple(a for group in groups for a in (group if isinstance(group, list) else [group]))
            branches += [(c, actions) for c in conds]
            spans += [getattr(condition, "span", item.span)] * len(conds)
        return FlatWhen(branches=tuple(branches), span=item.span, branch_spans=tuple(spans))

    def conditions(self, condition: ast.Expr, span: ast.Span) -> list | None:
        value = self.expand(self.qualify(condition))
        if not isinstance(value, np.ndarray):
            return [value]
        if value.ndim != 1 or value.size == 0:
            self.sink.add("the condition of a when-clause must be a Boolean or a vector of Booleans {c1, c2}", span)
            return None
        return list(value)

    def action(self, eq) -> FlatAction | list[FlatAction] | None:
        """The action of one equation of a branch (a list: an array equation, one per element)."""
        if isinstance(eq, ast.Equation):
            return self.elements("assign", eq.lhs, eq.rhs, eq.span)
        if isinstance(eq, ast.CallEquation):
            return self.call(eq.call, eq.span)
        if isinstance(eq, ast.IfEquation):
            return self.if_actions(eq)
        what = {ast.WhenEquation: "a when-equation inside a when-equation",
                ast.ForEquation: "for-equations", ast.Connect: "connect()"}.get(type(eq), type(eq).__name__)
        self.sink.add(f"{what} in a when-clause {'is' if what.startswith('a ') else 'are'} not supported: "
                      "write its equations one by one", eq.span)
        return None

    def body(self, equations) -> list[FlatAction] | None:
        """The actions of a list of a branch's equations (None after reporting)."""
        groups = [self.action(e) for eq in equations for e in _tuple_split(eq)]
        if any(g is None for g in groups):
            return None
        return [a for g in groups for a in (g if isinstance(g, list) else [g])]

    def if_actions(self, item: ast.IfEquation) -> list[FlatAction] | None:
        """An if-equation in a when-clause's branch (Modelica 8.3.4): each branch's equations are
        the clause's under the branch's condition. Its branches (else included) assign the same
        variables, each to an if-expression of its values; reinit() of a state keeps it where its
        branch is not taken, assert() and terminate() act where theirs is."""
        conds = [self.scalar(c, item.span, "conditions") for c, _ in item.branches]
        bodies = [self.body(b) for _, b in item.branches] + [self.body(item.else_)]
        if any(c is None for c in conds) or any(b is None for b in bodies):
            return None
        assigned = _targets(bodies, "assign")
        for name in assigned:
            missing = [k for k, b in enumerate(bodies) if name not in {a.target for a in b if a.kind == "assign"}]
            if missing:
                which = "the else branch" if missing[0] == len(conds) else f"branch {missing[0] + 1}"
                which += ", which is empty" if not bodies[missing[0]] else ""
                self.sink.add(f"'{name}' is assigned in some branches of this if-equation in a when-clause only "
                              f"(not in {which}): each branch assigns the same variables (Modelica 8.3.4)", item.span)
                return None
        paths = _paths(conds, item.span)
        out = []
        for kind in ("assign", "reinit"):
            for name in _targets(bodies, kind):
                values = [_last(b, kind, name) for b in bodies]
                values = [v if v is not None else ast.ComponentRef(name, item.span) for v in values]
                value = ast.IfExpr(tuple(zip(conds, values[:-1])), values[-1], item.span)
                out.append(FlatAction(kind=kind, target=name, value=value, span=item.span))
        for path, body in zip(paths, bodies):
            for a in body:
                if a.kind == "assert":
                    out.append(replace(a, value=ast.BinaryOp(op="or", left=ast.UnaryOp(op="not", operand=path,
                                                                                      span=a.span),
                                                             right=a.value, span=a.span)))
                elif a.kind == "terminate":
                    value = path if a.value is None else ast.BinaryOp(op="and", left=path, right=a.value,
                                                                      span=a.span)
                    out.append(replace(a, value=value))
        return out

    def call(self, call: ast.Call, span: ast.Span) -> FlatAction | None:
        name = call.name
        if name not in _CALLS:
            self.sink.add(f"'{name}(...)' as an equation is not supported (a when-clause may hold 'v = ...', "
                          "reinit, assert and terminate)", span)
            return None
        least, most = _CALLS[name]
        args = list(call.args) + [n.value for n in call.named_args]
        if not least <= len(args) <= most:
            self.sink.add(f"'{name}' takes {least}{'' if least == most else f' to {most}'} arguments, "
                          f"{len(args)} given", span)
            return None
        if name == "reinit":
            return self.elements("reinit", args[0], args[1], span)
        if name == "assert":
            cond = self.scalar(args[0], span, "assert()")
            rest = (self.qualify(args[1]),) + tuple(args[2:])     # the level as written (AssertionLevel.*)
            return None if cond is None else FlatAction(kind="assert", value=cond, args=rest, span=span)
        return FlatAction(kind="terminate", args=(self.qualify(args[0]),), span=span)

    def elements(self, kind: str, lhs: ast.Expr, rhs: ast.Expr, span: ast.Span):
        """``v = expr`` (kind 'assign') or ``reinit(v, expr)``: one action, or one per element of an
        array ``v`` (``x = A*pre(x) + B*u``), scalarised as outside when-clauses."""
        target, value = self.expand(self.qualify(lhs)), self.expand(self.qualify(rhs))
        targets = list(target.flat) if isinstance(target, np.ndarray) else [target]
        names = [_flat_name(t) if isinstance(t, ast.ComponentRef) else None for t in targets]
        if any(n is None for n in names):
            self.sink.add("an equation in a when-clause must be 'v = expression' with a variable on the "
                          "left (the variable it assigns at the event)" if kind == "assign" else
                          "the first argument of reinit() must be a state variable (reinit(x, expr))", span)
            return None
        if np.shape(target) != np.shape(value):
            self.sink.add(f"the two sides of this {'equation' if kind == 'assign' else 'reinit()'} have the sizes "
                          f"{list(np.shape(target))} and {list(np.shape(value))}", span)
            return None
        values = list(value.flat) if isinstance(value, np.ndarray) else [value]
        actions = [FlatAction(kind=kind, target=n, value=v, span=span) for n, v in zip(names, values)]
        return actions if isinstance(target, np.ndarray) else actions[0]

    def assertion(self, eq: ast.CallEquation) -> FlatWhen | None:
        """An ``assert(...)`` among the model's equations: checked at the start and wherever its
        condition becomes false; ``terminate`` and ``reinit`` belong in a when-clause."""
        if eq.call.name != "assert":
            if eq.call.name in ("reinit", "terminate"):
                self.sink.add(f"'{eq.call.name}(...)' must be inside a when-clause "
                              f"(when condition then {eq.call.name}(...); end when;)", eq.span)
            else:
                self.sink.add(f"'{eq.call.name}(...)' as an equation is not supported", eq.span)
            return None
        action = self.call(eq.call, eq.span)
        if action is None:
            return None
        negated = ast.UnaryOp(op="not", operand=action.value, span=eq.span)
        return FlatWhen(branches=((negated, (action,)),), span=eq.span, branch_spans=(eq.span,),
                        checked_at_start=True)


def _targets(bodies, kind: str) -> list[str]:
    out: list[str] = []
    for body in bodies:
        out += [a.target for a in body if a.kind == kind and a.target not in out]
    return out


def _last(body, kind: str, name: str):
    values = [a.value for a in body if a.kind == kind and a.target == name]
    return values[-1] if values else None


def _paths(conds: list, span) -> list:
    """The condition under which each branch of an if is taken (the else branch's last)."""
    out, before = [], None
    for c in conds + [None]:
        here = c if before is None else (ast.BinaryOp(op="and", left=ast.UnaryOp(op="not", operand=before, span=span),
                                                      right=c, span=span) if c is not None
                                         else ast.UnaryOp(op="not", operand=before, span=span))
        out.append(here)
        if c is not None:
            before = c if before is None else ast.BinaryOp(op="or", left=before, right=c, span=span)
    return out


def _flat_name(ref: ast.ComponentRef) -> str | None:
    """The flat name of a qualified scalar reference (None where subscripts are left)."""
    if any(part.subscripts for part in ref.parts):
        return None
    return ref.parts[0].name if len(ref.parts) == 1 else ref.dotted


def _tuple_split(eq) -> list:
    """``(a, b) = f(x)`` as ``a = f(x)`` (its first output) and ``b = `` its second (an empty
    position, ``(a, , c)``, skipped), as among the equations; any other equation as it is."""
    if not (isinstance(eq, ast.Equation) and isinstance(eq.lhs, ast.Tuple) and isinstance(eq.rhs, ast.Call)):
        return [eq]
    return [ast.Equation(lhs=target, rhs=replace(eq.rhs, output=k), span=eq.span)
            for k, target in enumerate(eq.lhs.elements) if target is not None]
