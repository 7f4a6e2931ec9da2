"""Algorithm sections of models (Modelica 11.1) as equations, for ``flatten``.

The statements of a section are run in order on expressions: an assignment ``v := e`` makes ``v``
stand for ``e`` (with the values assigned before it put in), an ``if`` statement merges what its
branches assign into if-expressions, a ``for`` loop is unrolled over its constant range and
``(a, b) := f(x)`` takes the outputs of ``f``. At the end each variable the section assigns gets
one equation, ``v = (its value at the end of the section)``, so that the section is solved with
the other equations and its order is kept.

Refused (with the place): a variable read in the section before the section assigns it (its value
would be its start value, Modelica 11.1.2), a variable assigned on some paths only, and the
statements with no equivalent in equations (calls as statements). A section with ``while``,
``break`` or ``return`` is ``algorithm_functions``' (a function); when-statements at the top of a
section are ``when_statements``' (``flatten`` splits them off).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .arrays import ArrayError, substitute
from .ir import FlatEquation

#: the statements of an algorithm section that have no equivalent in equations, and what they are
REFUSED = {
    ast.WhenStatement: "a when-statement inside an if- or for-statement is not allowed (Modelica 11.2.7): put it "
                       "at the top level of the algorithm section",
    ast.CallStatement: "a call as a statement is not supported here (reinit, assert and terminate are "
                       "statements of a when-statement's branches)",
    # (a section with these is algorithm_functions'; they arrive here in a when-statement's branch)
    ast.WhileStatement: "a while-loop in a when-statement is not supported: compute the value in a function "
                        "(or in a while-loop outside the when-statements) and assign it in the branch",
    ast.Break: "'break' in a when-statement (outside a loop) is not allowed",
    ast.Return: "'return' in a when-statement is not supported: use if-statements in its branch",
}


@dataclass(frozen=True)
class Section:
    """What an algorithm section of one instance is read with."""

    qualify: Callable[[ast.Expr], ast.Expr]        # names written in the class -> flat names
    expand: Callable[[ast.Expr], object]           # the scalariser: an expression or an array of them
    unroll: Callable[[tuple, tuple], list]         # a for-loop's body once per value of its indices
    sink: DiagnosticSink
    #: the flat variable of a name (None: not a variable, ``time``)
    variable: Callable[[str], object] = lambda name: None
    #: the flattened function of a qualified name (None: not a user function)
    function: Callable[[str], object] = lambda name: None


class _Run:
    """The values assigned so far (flat name -> expression) and the order of first assignment."""

    def __init__(self, section: Section):
        self.s = section
        self.env: dict[str, ast.Expr] = {}
        self.order: list[str] = []
        self.spans: dict[str, ast.Span] = {}

    def value(self, expr: ast.Expr):
        """``expr`` with the values assigned so far (but pre(v) is v's value before the event)."""
        return substitute(self.s.expand(self.s.qualify(expr)), self.env, opaque=("pre",))

    def assign(self, name: str, value: ast.Expr, span: ast.Span) -> None:
        if name not in self.env and name not in self.order:
            self.order.append(name)
            self.spans[name] = span
        self.env[name] = value

    def statements(self, stmts) -> None:
        for stmt in stmts:
            try:
                self.statement(stmt)
            except ArrayError as err:
                self.s.sink.add(err.message, err.span or stmt.span)

    def statement(self, stmt) -> None:
        if isinstance(stmt, ast.Assignment):
            value = self.value(stmt.value)
            fields = record_output(value, self.s.function)
            for k, name in enumerate(fields or ()):      # r := f(x), f's output a record: r.x, r.y
                target = replace(stmt.target, parts=stmt.target.parts + (ast.RefPart(name, (), stmt.target.span),))
                self._assignment(target, replace(value, output=k), stmt.span)
            if fields is None:
                self._assignment(stmt.target, value, stmt.span)
        elif isinstance(stmt, ast.TupleAssignment):
            for k, target in enumerate(stmt.targets):
                if target is not None:
                    self._assignment(target, self.value(replace(stmt.call, output=k)), stmt.span)
        elif isinstance(stmt, ast.ForStatement):
            indices = tuple(replace(i, range=self.s.qualify(i.range) if i.range is not None else None)
                            for i in stmt.indices)
            for body in self.s.unroll(stmt.body, indices):
                self.statements(body)
        elif isinstance(stmt, ast.IfStatement):
            self._if(stmt)
        else:
            what = REFUSED.get(type(stmt), f"this statement ({type(stmt).__name__}) is not supported in "
                                           "algorithm sections of models")
            self.s.sink.add(what, stmt.span)

    def _assignment(self, target: ast.ComponentRef, value, span: ast.Span) -> None:
        flat = self.s.expand(self.s.qualify(target))
        if isinstance(flat, np.ndarray) or isinstance(value, np.ndarray):
            if np.shape(flat) != np.shape(value):
                self.s.sink.add(f"the two sides of this assignment have the sizes {list(np.shape(flat))} and "
                                f"{list(np.shape(value))}", span)
                return
            for k in np.ndindex(np.shape(flat)):
                self._assignment_to(flat[k], value[k], span)
            return
        self._assignment_to(flat, value, span)

    def _assignment_to(self, flat, value, span: ast.Span) -> None:
        if not isinstance(flat, ast.ComponentRef) or len(flat.parts) != 1 or flat.parts[0].subscripts:
            self.s.sink.add("the target of an assignment must be a variable", span)
            return
        self.assign(flat.parts[0].name, value, span)

    def _if(self, stmt: ast.IfStatement) -> None:
        conditions, branches = [], []
        for cond, body in stmt.branches:
            conditions.append(self.value(cond))
            branches.append(self._branch(body))
        otherwise = self._branch(stmt.else_)
        for name in [n for n in self._assigned(branches + [otherwise]) if n not in self.env]:
            if not all(name in b for b in branches + [otherwise]):
                self.s.sink.add(f"'{name}' is assigned on some paths of this if-statement only (and not before "
                                "it): assign it on every path", stmt.span)
        for name in self._assigned(branches + [otherwise]):
            before = self.env.get(name, ast.Number(value=0.0, text="0", is_integer=True))
            pairs = tuple((c, b.get(name, before)) for c, b in zip(conditions, branches))
            self.assign(name, ast.IfExpr(pairs, otherwise.get(name, before), stmt.span), stmt.span)

    def _branch(self, body) -> dict[str, ast.Expr]:
        """What ``body`` assigns (its values), run on a copy of the values so far."""
        inner = _Run(self.s)
        inner.env, inner.order, inner.spans = dict(self.env), list(self.order), dict(self.spans)
        inner.statements(body)
        return {n: v for n, v in inner.env.items() if self.env.get(n) is not v}

    @staticmethod
    def _assigned(envs: list[dict]) -> list[str]:
        out: list[str] = []
        for env in envs:
            out += [n for n in env if n not in out]
        return out


def equations_of(statements: tuple, section: Section) -> list[FlatEquation]:
    """The equations of one algorithm section: one per variable it assigns, in the order of first
    assignment (problems go to ``section.sink``)."""
    run = _Run(section)
    run.statements(statements)
    assigned = set(run.order)
    out = []
    for name in run.order:
        value = run.env[name]
        early = sorted(names_in(value) & assigned)
        if early:
            section.sink.add(f"'{early[0]}' is read in this algorithm section before the section assigns it "
                             "(Modelica gives it its start value there): not supported; assign it first",
                             run.spans[name])
            continue
        ref = ast.ComponentRef((ast.RefPart(name, (), run.spans[name]),), run.spans[name])
        out.append(FlatEquation(lhs=ref, rhs=value, span=run.spans[name], origin="algorithm",
                                text=f"{name} := ..."))
    return out


def record_output(value, function: Callable[[str], object]) -> tuple[str, ...] | None:
    """The fields of the record a call of a user function returns (its one output a record), else None."""
    if not isinstance(value, ast.Call):
        return None
    func = function(value.name)
    records = dict(getattr(func, "records", ()))
    if func is None or len(func.outputs) == 0 or "." not in func.outputs[0]:
        return None
    record = func.outputs[0].split(".", 1)[0]
    return records.get(record)


def names_in(node, skip_pre: bool = False) -> set[str]:
    """The flat names an expression refers to (``skip_pre``: not those only under pre())."""
    found: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, (tuple, list)):
            stack.extend(n)
        elif skip_pre and isinstance(n, ast.Call) and n.func.dotted == "pre":
            continue
        elif isinstance(n, ast.ComponentRef):
            if len(n.parts) == 1:
                found.add(n.parts[0].name)
            stack.extend(p.subscripts for p in n.parts)
        elif hasattr(n, "__dataclass_fields__") and not isinstance(n, ast.Span):
            stack.extend(getattr(n, f) for f in n.__dataclass_fields__ if f != "span")
    return found
