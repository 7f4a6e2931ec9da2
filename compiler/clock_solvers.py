"""Solver clocks (Modelica 16.8.2, for ``clock_partitions``): a clocked sub-partition with
``der()`` is a continuous-time partition discretized by the solver method of its clock,
``Clock(c, solverMethod="ExplicitEuler")`` (or "ImplicitEuler"), with the step h = interval().

Each ``der(x)`` becomes a clocked variable ``der_x`` (``a.der_x`` for ``a.x``; start 0), solved
at the tick with the partition's other equations, and x gets the method's update:

- ExplicitEuler: ``x = previous(x) + interval()*previous(der_x)``, so x_i = x_{i-1} + h·ẋ_{i-1}
  and ẋ_i = f(x_i, u_i, t_i); at the first tick x is its start value (ẋ before it is 0);
- ImplicitEuler: ``x = previous(x) + (if firstTick() then 0 else interval())*der_x``, so
  x_i = x_{i-1} + h·ẋ_i solved together with ẋ_i = f(x_i, u_i, t_i) (a closed-form system, as
  every clocked block is); at the first tick x is its start value.

A sub-partition without a method takes the one of the sub-partitions it is linked to by
subSample, superSample or shiftSample (16.8.4: sets without a method merge with their neighbours
until none can): two different methods in one set are refused, and so is ``der()`` in a set
without one (by ``clock_partitions``, which says why the equation is clocked).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

from mdlsim.dsl import ast

from .clock_inference import ClockError, call_of, children, integer_number
from .ir import FlatEquation, FlatVariable


@dataclass(frozen=True)
class Method:
    """The solver method of a set of sub-partitions and the place that names it."""

    name: str
    span: ast.Span


def methods(subs: dict, links: list) -> dict:
    """Each sub-partition's solver method (None: none), inferred through the conversions: a
    sub-partition without one is merged with every sub-partition it is linked to."""
    parent = {key: key for key in subs}

    def find(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    own = {key: [Method(c.method, c.method_span) for c in sub.clocks if c.method is not None]
           for key, sub in subs.items()}
    for a, b, _ in links:
        if not own[a] or not own[b]:
            parent[find(a)] = find(b)
    found: dict = {}
    for key in subs:
        for method in own[key]:
            _merge_method(found, find(key), method)
    return {key: found.get(find(key)) for key in subs}


def _merge_method(own: dict, key, method: Method) -> None:
    known = own.setdefault(key, method)
    if known.name != method.name:
        raise ClockError(f"this solverMethod \"{method.name}\" differs from the \"{known.name}\" of the clocked "
                         f"partition it is linked to (at line {known.span.line}): one set of linked sub-partitions "
                         "is discretized by one solver method", method.span)


class Discretizer:
    """Rewrites the ``der()`` of clocked sub-partitions with their method (``variables`` by name)."""

    def __init__(self, equations: tuple[FlatEquation, ...], variables: Mapping[str, FlatVariable]):
        self.equations = list(equations)
        self.variables = variables
        self.added: list[FlatVariable] = []

    def sub(self, sub, method: Method) -> None:
        """The sub-partition ``sub`` (its equations by index, its names) discretized in place."""
        states: dict[str, tuple[str, ast.Span]] = {}
        for i in list(sub.equations):
            eq = self.equations[i]
            self.equations[i] = replace(eq, lhs=self.rewrite(eq.lhs, states), rhs=self.rewrite(eq.rhs, states))
        for name, (derivative, span) in states.items():
            self.added.append(FlatVariable(name=derivative, type="Real", variability="continuous",
                                           causality="local", description=f"der({name}) ({method.name})",
                                           span=span))
            sub.names.add(derivative)
            sub.equations.append(len(self.equations))
            self.equations.append(_update(name, derivative, method.name, span))

    def derivative_name(self, name: str) -> str:
        """``der_x`` for x, ``a.der_x`` for a.x (with '_' appended while the name is taken)."""
        head, dot, last = name.rpartition(".")
        out = f"{head}{dot}der_{last}"
        taken = {v.name for v in self.added}
        while out in self.variables or out in taken:
            out += "_"
        return out

    def rewrite(self, e: ast.Expr, states: dict[str, tuple[str, ast.Span]]) -> ast.Expr:
        if isinstance(e, ast.Call) and e.name == "der" and len(e.func.parts) == 1:
            name = self.state(e)
            if name not in states:
                states[name] = (self.derivative_name(name), e.span)
            return _ref(states[name][0], e.span)
        if not children(e):
            return e
        if isinstance(e, ast.UnaryOp):
            return replace(e, operand=self.rewrite(e.operand, states))
        if isinstance(e, ast.BinaryOp):
            return replace(e, left=self.rewrite(e.left, states), right=self.rewrite(e.right, states))
        if isinstance(e, ast.IfExpr):
            return replace(e, branches=tuple((self.rewrite(c, states), self.rewrite(v, states)) for c, v in e.branches),
                           else_=self.rewrite(e.else_, states))
        if isinstance(e, ast.Call):
            return replace(e, args=tuple(self.rewrite(a, states) for a in e.args))
        if isinstance(e, ast.ArrayLit):
            return replace(e, elements=tuple(self.rewrite(a, states) for a in e.elements))
        return e

    def state(self, e: ast.Call) -> str:
        arg = e.args[0] if len(e.args) == 1 else None
        var = self.variables.get(arg.dotted) if isinstance(arg, ast.ComponentRef) else None
        if var is None or var.is_parameter or var.type != "Real":
            raise ClockError("der() in a clocked partition takes a Real variable, der(x): introduce a variable for "
                             "an expression", e.span)
        return var.name


def _ref(name: str, span: ast.Span) -> ast.ComponentRef:
    return ast.ComponentRef((ast.RefPart(name, (), span),), span)


def _update(name: str, derivative_name: str, method: str, span: ast.Span) -> FlatEquation:
    """The method's equation for x: x = previous(x) + h*previous(der_x) or h'*der_x."""
    x, derivative = _ref(name, span), _ref(derivative_name, span)
    step = call_of("interval", (), span)
    if method == "ExplicitEuler":
        slope = call_of("previous", (derivative,), span)
    else:
        slope = derivative
        first = call_of("firstTick", (), span)
        step = ast.IfExpr(branches=((first, integer_number(0, span)),), else_=step, span=span)
    increment = ast.BinaryOp(op="*", left=step, right=slope, span=span)
    rhs = ast.BinaryOp(op="+", left=call_of("previous", (x,), span), right=increment, span=span)
    return FlatEquation(lhs=x, rhs=rhs, span=span, origin="clocked",
                        text=f"{name} = previous({name}) + ... ({method} of der({name}))")
