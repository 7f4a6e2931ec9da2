"""An algorithm section of a model with ``while``, ``break`` or ``return`` (Modelica 11.1), as a
function, for ``flatten``.

Such a section cannot be run on expressions (``algorithms``): how often a while-loop runs is
decided by the values of the model when it runs. It becomes a function instead, whose inputs are
the variables and parameters the section reads and whose outputs are the variables it assigns,
in the order of first assignment; each output gets one equation ``v = f(inputs)`` (the k-th
output), and the function is compiled from its algorithm (``function_source``, with its bound on
the iterations of a while-loop). Its for-loops are unrolled over their constant ranges, its names
are the flat names of the instance (``x[2]``, ``sub.y``).

Refused (with the place): reading a variable the section assigns before the section assigns it
on every path there (a while-loop may run no time; the value would be the start value, Modelica
11.1.2), a variable not assigned on every path to the end of the section or to a ``return``, and
a relation outside ``noEvent()`` on a variable that changes continuously (the section runs as one
function, whose relations generate no events: an event would be missed).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace

import numpy as np

from mdlsim.dsl import ast

from .algorithms import REFUSED, Section
from .arrays import ArrayError, substitute
from .ir import FlatEquation, FlatFunction

#: the statements that make a section a function
LOOP_STATEMENTS = (ast.WhileStatement, ast.Break, ast.Return)
_RELATIONS = ("<", "<=", ">", ">=", "==", "<>")


def needs_function(statements) -> bool:
    """Whether a section's statements hold a while-loop, a break or a return (at any depth)."""
    stack = list(statements)
    while stack:
        s = stack.pop()
        if isinstance(s, LOOP_STATEMENTS):
            return True
        if isinstance(s, ast.IfStatement):
            stack += [st for _, body in s.branches for st in body] + list(s.else_)
        elif isinstance(s, ast.ForStatement):
            stack += list(s.body)
    return False


@dataclass
class _Names:
    """Flat names <-> the function's identifiers."""

    ident: dict[str, str] = field(default_factory=dict)
    flat: dict[str, str] = field(default_factory=dict)

    def of(self, name: str) -> str:
        if name not in self.ident:
            base = re.sub(r"\W", "_", name).strip("_") or "v"
            ident, k = base, 1
            while ident in self.flat:
                k += 1
                ident = f"{base}_{k}"
            self.ident[name], self.flat[ident] = ident, name
        return self.ident[name]


class _Translate:
    """The section's statements over the function's identifiers (qualified, scalarised, for-loops
    unrolled)."""

    def __init__(self, section: Section):
        self.s = section
        self.names = _Names()

    def expr(self, e: ast.Expr) -> ast.Expr:
        value = self.s.expand(self.s.qualify(e))
        if isinstance(value, np.ndarray):
            raise ArrayError("an array expression in an algorithm section with a while-loop, break or return "
                             "is not supported: write it element by element", e.span)
        return self.rename(value)

    def rename(self, e):
        refs = _references(e)
        for ref in refs:
            if ref.parts[0].subscripts or len(ref.parts) != 1:
                raise ArrayError(f"'{_text(ref)}' has a subscript the section computes: not supported in an "
                                 "algorithm section with a while-loop, break or return (the subscripts of "
                                 "its arrays must be constants or for-loop indices)", ref.span)
        names = {r.parts[0].name for r in refs}
        return substitute(e, {n: ast.ComponentRef(self.names.of(n), e.span) for n in names})

    def target(self, t: ast.ComponentRef):
        flat = self.s.expand(self.s.qualify(t))
        return flat if isinstance(flat, np.ndarray) else self.rename(flat)

    def statements(self, stmts) -> tuple:
        out: list = []
        for stmt in stmts:
            try:
                out += self.statement(stmt)
            except ArrayError as err:
                self.s.sink.add(err.message, err.span or stmt.span)
        return tuple(out)

    def statement(self, s) -> list:
        if isinstance(s, ast.Assignment):
            return self.assignment(s)
        if isinstance(s, ast.TupleAssignment):
            targets = tuple(self.target(t) if t is not None else None for t in s.targets)
            if any(isinstance(t, np.ndarray) for t in targets):
                raise ArrayError("an array target of (a, b) := f(...) is not supported in an algorithm section "
                                 "with a while-loop, break or return", s.span)
            return [replace(s, targets=targets, call=self.expr(s.call))]
        if isinstance(s, ast.IfStatement):
            branches = tuple((self.expr(c), self.statements(body)) for c, body in s.branches)
            return [replace(s, branches=branches, else_=self.statements(s.else_))]
        if isinstance(s, ast.ForStatement):
            indices = tuple(replace(i, range=self.s.qualify(i.range) if i.range is not None else None)
                            for i in s.indices)
            return [st for body in self.s.unroll(s.body, indices) for st in self.statements(body)]
        if isinstance(s, ast.WhileStatement):
            return [replace(s, condition=self.expr(s.condition), body=self.statements(s.body))]
        if isinstance(s, (ast.Break, ast.Return)):
            return [s]
        self.s.sink.add(REFUSED.get(type(s), f"this statement ({type(s).__name__}) is not supported in "
                                             "algorithm sections of models"), s.span)
        return []

    def assignment(self, s: ast.Assignment) -> list:
        target = self.target(s.target)
        value = self.s.expand(self.s.qualify(s.value))
        if not isinstance(target, np.ndarray) and not isinstance(value, np.ndarray):
            return [replace(s, target=target, value=self.rename(value))]
        if np.shape(target) != np.shape(value):
            raise ArrayError(f"the two sides of this assignment have the sizes {list(np.shape(target))} and "
                             f"{list(np.shape(value))}", s.span)
        return [ast.Assignment(self.rename(target[k]), self.rename(value[k]), s.span)
                for k in np.ndindex(np.shape(target))]


class _Check:
    """Definite assignment over the translated statements (Modelica 11.1.2)."""

    def __init__(self, assigned: set[str], names: _Names, sink):
        self.assigned, self.names, self.sink = assigned, names, sink
        self.reported: set[str] = set()

    def reads(self, e, defined: set[str], span) -> None:
        for ref in _references(e):
            name = ref.parts[0].name
            if name in self.assigned and name not in defined and name not in self.reported:
                self.reported.add(name)
                self.sink.add(f"'{self.names.flat[name]}' is read in this algorithm section before the section "
                              "assigns it on every path to here (Modelica gives it its start value there): not "
                              "supported; assign it first (a while-loop may run no time)", span)

    def complete(self, defined: set[str], span, where: str) -> None:
        for name in sorted(self.assigned - defined - self.reported):
            self.reported.add(name)
            self.sink.add(f"'{self.names.flat[name]}' is not assigned on every path to {where} (a while-loop may "
                          "run no time, a break or return skip the rest): assign it before", span)

    def block(self, stmts, defined: set[str]) -> set[str] | None:
        """The names assigned after ``stmts`` (None: they end in a break or return)."""
        defined = set(defined)
        for s in stmts:
            if isinstance(s, ast.Assignment):
                self.reads(s.value, defined, s.span)
                defined.add(s.target.parts[0].name)
            elif isinstance(s, ast.TupleAssignment):
                self.reads(s.call, defined, s.span)
                defined |= {t.parts[0].name for t in s.targets if t is not None}
            elif isinstance(s, ast.IfStatement):
                defined = self.branches(s, defined)
            elif isinstance(s, ast.WhileStatement):
                self.reads(s.condition, defined, s.span)
                self.block(s.body, defined)
            elif isinstance(s, ast.Return):
                self.complete(defined, s.span, "this 'return'")
                return None
            elif isinstance(s, ast.Break):
                return None
            if defined is None:
                return None
        return defined

    def branches(self, s: ast.IfStatement, defined: set[str]) -> set[str] | None:
        after = []
        for cond, body in s.branches:
            self.reads(cond, defined, s.span)
            after.append(self.block(body, defined))
        after.append(self.block(s.else_, defined))
        ends = [a for a in after if a is not None]
        return set.intersection(*ends) if ends else None


def _references(e) -> list[ast.ComponentRef]:
    """The variable references in an expression (not the names of called functions)."""
    out, stack = [], [e]
    while stack:
        n = stack.pop()
        if isinstance(n, (tuple, list)):
            stack.extend(n)
        elif isinstance(n, ast.ComponentRef):
            out.append(n)
        elif isinstance(n, ast.Call):
            stack.extend((n.args, tuple(a.value for a in n.named_args)))
        elif hasattr(n, "__dataclass_fields__") and not isinstance(n, (ast.Span, ast.Number, ast.String, ast.Bool)):
            stack.extend(getattr(n, f) for f in n.__dataclass_fields__ if f != "span")
    return out


def _text(ref: ast.ComponentRef) -> str:
    return ".".join(p.name + ("[...]" if p.subscripts else "") for p in ref.parts)


def _assigned_in_order(stmts, out: list[str]) -> list[str]:
    for s in stmts:
        if isinstance(s, ast.Assignment):
            names = [s.target.parts[0].name]
        elif isinstance(s, ast.TupleAssignment):
            names = [t.parts[0].name for t in s.targets if t is not None]
        else:
            names = []
            for body in _bodies(s):
                _assigned_in_order(body, out)
        out += [n for n in names if n not in out]
    return out


def _bodies(s) -> list:
    if isinstance(s, ast.IfStatement):
        return [body for _, body in s.branches] + [s.else_]
    return [s.body] if isinstance(s, ast.WhileStatement) else []


def _reads_in_order(stmts, out: list[str]) -> list[str]:
    for s in stmts:
        exprs = {ast.Assignment: lambda: [s.value], ast.TupleAssignment: lambda: [s.call],
                 ast.IfStatement: lambda: [c for c, _ in s.branches],
                 ast.WhileStatement: lambda: [s.condition]}.get(type(s), lambda: [])()
        for r in _references(exprs):
            if r.parts[0].name not in out:
                out.append(r.parts[0].name)
        for body in _bodies(s):
            _reads_in_order(body, out)
    return out


def _taint(stmts, tainted: set[str], under: bool) -> bool:
    """Mark what the values of ``tainted`` reach (also through the conditions a statement is
    under); whether anything was added."""
    added = False
    for s in stmts:
        if isinstance(s, (ast.Assignment, ast.TupleAssignment)):
            value = s.value if isinstance(s, ast.Assignment) else s.call
            targets = [s.target] if isinstance(s, ast.Assignment) else [t for t in s.targets if t is not None]
            if under or _reads(value) & tainted:
                new = {t.parts[0].name for t in targets} - tainted
                tainted |= new
                added |= bool(new)
        elif isinstance(s, (ast.IfStatement, ast.WhileStatement)):
            conds = [c for c, _ in s.branches] if isinstance(s, ast.IfStatement) else [s.condition]
            inner = under or any(_reads(c) & tainted for c in conds)
            for body in _bodies(s):
                added |= _taint(body, tainted, inner)
    return added


def _reads(e) -> set[str]:
    return {r.parts[0].name for r in _references(e)}


def _relations(e, out: list) -> list:
    """The relations in ``e`` outside noEvent()."""
    stack = [e]
    while stack:
        n = stack.pop()
        if isinstance(n, (tuple, list)):
            stack.extend(n)
        elif isinstance(n, ast.Call):
            if n.name != "noEvent":
                stack.extend(n.args)
        elif isinstance(n, ast.BinaryOp) and n.op in _RELATIONS:
            out.append(n)
        elif hasattr(n, "__dataclass_fields__") and not isinstance(n, (ast.Span, ast.ComponentRef)):
            stack.extend(getattr(n, f) for f in n.__dataclass_fields__ if f != "span")
    return out


def _check_events(body, continuous: set[str], names: _Names, sink) -> None:
    """Refuse a relation outside noEvent() on what changes continuously (it would need an event)."""
    tainted = set(continuous)
    while _taint(body, tainted, False):
        pass
    stack = list(body)
    while stack:
        s = stack.pop()
        exprs = {ast.Assignment: lambda: [s.value], ast.TupleAssignment: lambda: [s.call],
                 ast.IfStatement: lambda: [c for c, _ in s.branches],
                 ast.WhileStatement: lambda: [s.condition]}.get(type(s), lambda: [])()
        for rel in _relations(exprs, []):
            hit = sorted(_reads(rel) & tainted)
            if hit:
                sink.add(f"a relation on '{names.flat[hit[0]]}', which changes continuously, outside noEvent() in "
                         "an algorithm section with a while-loop, break or return: the section runs as one "
                         "function, whose relations generate no events (one would be missed here); write "
                         "noEvent(...) around the relation", rel.span if rel.span != ast.NOWHERE else s.span)
                return
        for body_ in _bodies(s):
            stack.extend(body_)


def lifted(statements: tuple, section: Section, name: str) -> tuple[FlatFunction, list[FlatEquation]]:
    """The function ``name`` a section's statements become, and the equations of the variables it
    assigns (problems go to ``section.sink``)."""
    tr = _Translate(section)
    body = tr.statements(statements)
    outputs = _assigned_in_order(body, [])
    check = _Check(set(outputs), tr.names, section.sink)
    span = statements[0].span
    end = check.block(body, set())
    if end is not None:
        check.complete(end, span, "the end of the section")
    inputs = [n for n in _reads_in_order(body, []) if n not in outputs]
    variables = {n: section.variable(tr.names.flat[n]) for n in inputs + outputs}
    continuous = {n for n in inputs if variables[n] is None
                  or variables[n].variability == "continuous" and variables[n].type == "Real"}
    _check_events(body, continuous, tr.names, section.sink)
    func = FlatFunction(name=name, inputs=tuple((n, None) for n in inputs), outputs=tuple(outputs), locals=(),
                        algorithm=body, span=span,
                        real_inputs=tuple(n for n in inputs if variables[n] is None or variables[n].type == "Real"),
                        integer_variables=tuple(n for n in inputs + outputs if variables[n] is not None
                                                and variables[n].type in ("Integer", "Boolean")))
    args = tuple(ast.ComponentRef(tr.names.flat[n], span) for n in inputs)
    equations = [FlatEquation(lhs=ast.ComponentRef(tr.names.flat[n], span),
                              rhs=ast.Call(ast.ComponentRef(name, span), args, span=span, output=k),
                              span=span, origin="algorithm", text=f"{tr.names.flat[n]} := ...")
                 for k, n in enumerate(outputs)]
    return func, equations
