"""The clocked partitions of a model in sympy (for ``symbolic``): each ``FlatPartition`` becomes
one when-clause on its base clock ``sample(0, interval)``, a time event at every tick.

At a tick the partition's equations are solved in dependency order (BLT, ``structural.blt``),
each block in closed form, with ``previous(x)`` as ``pre(x)`` (the value at x's last tick, its
start value before the first), sampled continuous expressions at their values at the tick and
the variables of earlier blocks substituted; so every variable's new value is an expression of
values before the tick, as a when-clause's action is. A variable on a slower or shifted sub-clock
keeps its value at the base ticks where its clock is not active (an if-expression on the tick's
index). The variables are then discrete states, as those of when-clauses are (``hybrid``).
"""
from __future__ import annotations

import numpy as np
import sympy as sp
from scipy.sparse import csr_matrix

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .clock_inference import integer_number
from .clock_partitions import tick_index
from .hybrid import as_number, integer_valued, place
from .ir import FlatModel, FlatPartition, WhenAction, WhenBranch, WhenClause
from .structural.blt import block_lower_triangular


class PartitionError(Exception):
    def __init__(self, message: str, span: ast.Span):
        super().__init__(message)
        self.message, self.span = message, span


def _active(base: ast.Expr, clock: tuple[int, int], span: ast.Span) -> ast.Expr | None:
    """Whether the sub-clock (factor, shift) ticks at the base tick (None: at every one)."""
    factor, shift = clock
    if clock == (1, 0):
        return None
    k = tick_index(base, span)
    started = ast.BinaryOp(op=">=", left=k, right=integer_number(shift, span), span=span)
    if factor == 1:
        return started
    offset = ast.BinaryOp(op="-", left=k, right=integer_number(shift, span), span=span)
    mod = ast.Call(func=ast.ComponentRef((ast.RefPart("mod", (), span),), span),
                   args=(offset, integer_number(factor, span)), span=span)
    divisible = ast.BinaryOp(op="==", left=mod, right=integer_number(0, span), span=span)
    return ast.BinaryOp(op="and", left=started, right=divisible, span=span)


class _Partition:
    """One partition's conversion with the model's converter ``conv``."""

    def __init__(self, part: FlatPartition, conv):
        self.part, self.conv = part, conv
        self.unknowns = [sp.Symbol(n, real=True) for n in part.variables]

    def expr(self, e: ast.Expr) -> sp.Basic:
        self.conv.in_when, self.conv.in_action = True, True
        try:
            return self.conv.expr(e)
        finally:
            self.conv.in_when, self.conv.in_action = False, False

    def residuals(self) -> list[sp.Expr]:
        out = []
        for eq in self.part.equations:
            lhs, rhs = as_number(self.expr(eq.lhs)), as_number(self.expr(eq.rhs))
            out.append(sp.sympify(lhs - rhs))
        return out

    def blocks(self, residuals: list[sp.Expr]) -> list[tuple[list[int], list[int]]]:
        index = {u: j for j, u in enumerate(self.unknowns)}
        rows, cols = [], []
        for i, r in enumerate(residuals):
            for s in r.free_symbols:
                if s in index:
                    rows.append(i)
                    cols.append(index[s])
        n_eq, n_var = len(residuals), len(self.unknowns)
        if n_eq != n_var:
            raise PartitionError(f"this clocked partition has {n_eq} equation(s) for {n_var} clocked variable(s) "
                                 f"({', '.join(self.part.variables)})", self.part.span)
        graph = csr_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_eq, n_var))
        try:
            return block_lower_triangular(graph)
        except ValueError:
            raise PartitionError("the equations of this clocked partition are structurally singular (a variable "
                                 "no equation determines: " + ", ".join(self.part.variables) + ")",
                                 self.part.span) from None

    def solve(self, residuals: list[sp.Expr], rows: list[int], cols: list[int], known: dict) -> dict:
        """The block's unknowns in closed form (linear, else sympy's one solution), then the
        values of the earlier blocks substituted."""
        unknowns = [self.unknowns[j] for j in cols]
        system = [residuals[i] for i in rows]
        solution = _linear(system, unknowns)
        if solution is None and not any(r.has(sp.Piecewise) for r in system):
            found = sp.solve(system, unknowns, dict=True)
            solution = found[0] if len(found) == 1 and set(found[0]) == set(unknowns) else None
        if solution is None:
            raise PartitionError("this clocked equation cannot be solved in closed form for "
                                 f"{', '.join(u.name for u in unknowns)}: clocked partitions are solved at each "
                                 "tick without iteration (a linear or explicitly solvable system)",
                                 self.part.equations[rows[0]].span)
        return {u: v.xreplace(known) for u, v in solution.items()}

    def check_integer(self, name: str, value: sp.Basic, span: ast.Span) -> None:
        var = self.conv.model.variable(name)
        if var is not None and var.type == "Integer" and not integer_valued(self.conv.model, value):
            raise PartitionError(f"'{name}' is an Integer, and this clocked equation gives it {sp.sstr(value)}, which "
                                 "is not an Integer expression (a Real value): round it with integer(...) or "
                                 "floor(...)", span)

    def clause(self, sample: sp.Symbol) -> WhenClause:
        residuals = self.residuals()
        known: dict = {}
        actions = []
        clocks = dict(zip(self.part.variables, self.part.variable_clocks))
        for rows, cols in self.blocks(residuals):
            solution = self.solve(residuals, rows, cols, known)
            for j in cols:
                var = self.unknowns[j]
                value = solution[var]
                self.check_integer(var.name, value, self.part.equations[rows[0]].span)
                active = _active(self.part.interval, clocks[var.name], self.part.span)
                if active is not None:
                    value = sp.Piecewise((value, self.expr(active)), (sp.Symbol(f"pre({var.name})", real=True), True))
                known[var] = value
                actions.append(WhenAction(kind="assign", target=var.name, value=value,
                                          span=self.part.equations[rows[0]].span))
        span = self.part.span
        branch = WhenBranch(condition=sample, actions=tuple(actions), span=span, text=f"{place(span)} (clocked)")
        return WhenClause(branches=(branch,), span=span)


def _linear(system: list[sp.Expr], unknowns: list[sp.Symbol]) -> dict | None:
    """The solution of a system linear in ``unknowns`` (none in a condition), or None."""
    wanted = set(unknowns)
    conditions = [c for r in system for p in r.atoms(sp.Piecewise) for _, c in p.args]
    if any(getattr(c, "free_symbols", set()) & wanted for c in conditions):
        return None
    jac = sp.Matrix([[sp.diff(r, u) for u in unknowns] for r in system])
    if any(entry.free_symbols & wanted for entry in jac):
        return None
    det = sp.simplify(jac.det())
    if det.is_zero or det.has(sp.nan, sp.zoo):
        return None
    rest = sp.Matrix([-r.xreplace({u: 0 for u in unknowns}) for r in system])
    values = jac.LUsolve(rest) if len(unknowns) > 1 else [rest[0] / jac[0, 0]]
    return dict(zip(unknowns, values))


def clauses(model: FlatModel, conv, sink: DiagnosticSink) -> tuple[WhenClause, ...]:
    """The when-clauses of the model's clocked partitions (problems reported to ``sink``)."""
    out = []
    for part in model.partitions:
        converter = _Partition(part, conv)
        sample = conv.sample([sp.Integer(0), converter.expr(part.interval)], part.span)
        try:
            out.append(converter.clause(sample))
        except PartitionError as err:
            sink.add(err.message, err.span)
    return tuple(out)
