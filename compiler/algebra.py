"""Equation-system algebra shared by the structural pass and the inversion pass.

A square system of sympy residuals is put in block lower triangular (BLT) order
(``structural.blt``) and each block is solved: explicitly where the unknown can be isolated
(linear, or occurring once under invertible operations), by symbolic linear algebra on a torn
block (``structural.tearing``) where the torn residuals are linear, otherwise by leaving a Newton
solve (tear variables, the causal inner assignments, residuals and their symbolic Jacobian) for
the generated code.
"""
from __future__ import annotations

from typing import Iterable, Mapping, Sequence

import numpy as np
import sympy as sp
from scipy.sparse import csr_matrix

from .ir import Assignment, Block, NewtonBlock
from .structural.blt import block_lower_triangular
from .structural.tearing import tear, tear_ranked
from .symbolic import NoEvent

#: operations ``_invert_once`` undoes at most
MAX_INVERSION_DEPTH = 64
#: torn blocks linear in at most this many tears are solved symbolically (larger ones by Newton)
MAX_LINEAR_TEARS = 3


# ============================================================================ explicit solving

def _in_condition(expr: sp.Expr, var: sp.Symbol) -> bool:
    for pw in expr.atoms(sp.Piecewise):
        for _, cond in pw.args:
            if cond is not sp.true and var in cond.free_symbols:
                return True
    return False


def _count(expr: sp.Basic, var: sp.Symbol) -> int:
    if expr == var:
        return 1
    return sum(_count(a, var) for a in expr.args)


def _invert_once(residual: sp.Expr, var: sp.Symbol) -> sp.Expr | None:
    """Isolate ``var`` in ``residual = 0`` when it occurs exactly once under invertible operations."""
    lhs, rhs = residual, sp.Integer(0)
    for _ in range(MAX_INVERSION_DEPTH):
        if lhs == var:
            return rhs
        step = _peel(lhs, rhs, var)
        if step is None:
            return None
        lhs, rhs = step
    return None


def _peel(lhs: sp.Expr, rhs: sp.Expr, var: sp.Symbol) -> tuple[sp.Expr, sp.Expr] | None:
    """``lhs = rhs`` with the outermost operation of ``lhs`` undone on both sides, or None."""
    if isinstance(lhs, (sp.Add, sp.Mul)):
        inside = [a for a in lhs.args if var in a.free_symbols]
        if len(inside) != 1:
            return None
        if isinstance(lhs, sp.Add):
            return inside[0], rhs - (lhs - inside[0])
        return inside[0], rhs / (lhs / inside[0])
    if isinstance(lhs, sp.Pow):
        return _peel_power(lhs, rhs, var)
    if isinstance(lhs, sp.exp):
        return lhs.args[0], sp.log(rhs)
    if isinstance(lhs, sp.log):
        return lhs.args[0], sp.exp(rhs)
    if isinstance(lhs, NoEvent):
        return lhs.args[0], rhs
    return None


def _peel_power(lhs: sp.Pow, rhs: sp.Expr, var: sp.Symbol) -> tuple[sp.Expr, sp.Expr] | None:
    base, exp = lhs.args
    if var in base.free_symbols and var not in exp.free_symbols:
        if exp == -1:
            return base, 1 / rhs
        if exp.is_Integer and int(exp) % 2 == 1:
            # odd real roots need sign care; leave to Newton
            return (base, rhs) if int(exp) == 1 else None
        if exp.is_number and not exp.is_Integer:
            # fractional powers of physical quantities: the principal (positive) branch
            return base, rhs ** (1 / exp)
        return None
    if var in exp.free_symbols and var not in base.free_symbols:
        return exp, sp.log(rhs) / sp.log(base)
    return None


def solve_explicit(residual: sp.Expr, var: sp.Symbol) -> sp.Expr | None:
    """``var`` from ``residual = 0`` in closed form, or None (then a Newton solve is needed)."""
    if var not in residual.free_symbols or _in_condition(residual, var):
        return None
    d = sp.diff(residual, var)
    if var not in d.free_symbols:
        if d == 0:
            return None
        rest = residual.xreplace({var: sp.Integer(0)})
        solution = -rest / d
        if solution.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            # the coefficient vanishes in a branch (x = if c then y else 0 solved for y): the
            # equation does not determine var there, so it cannot be its assignment
            return None
        return solution
    if _count(residual, var) == 1:
        return _invert_once(residual, var)
    # a rational equation whose numerator is linear in var (e.g. an EGR fraction W/(W + W_c))
    num, _den = sp.fraction(sp.together(residual))
    if var in num.free_symbols:
        dn = sp.diff(num, var)
        if var not in dn.free_symbols and dn != 0:
            return -num.xreplace({var: sp.Integer(0)}) / dn
    return None


# ============================================================================ structure of a system

def incidence(residuals: Sequence[sp.Expr], unknowns: Sequence[sp.Symbol],
              merged: Mapping[sp.Symbol, sp.Symbol] | None = None) -> csr_matrix:
    """The incidence graph: entry (i, j) when residual ``i`` contains unknown ``j`` (or a symbol
    that ``merged`` maps to unknown ``j``: a state's derivative counted as the state, structurally,
    where substituting it would cancel ``der(x) - x`` to 0)."""
    index = {u: j for j, u in enumerate(unknowns)}
    for s, u in (merged or {}).items():
        if u in index:
            index[s] = index[u]
    rows, cols = [], []
    for i, r in enumerate(residuals):
        for s in r.free_symbols:
            j = index.get(s)
            if j is not None:
                rows.append(i)
                cols.append(j)
    data = np.ones(len(rows), dtype=np.int8)
    return csr_matrix((data, (rows, cols)), shape=(len(residuals), len(unknowns)))


def blt(residuals: Sequence[sp.Expr], unknowns: Sequence[sp.Symbol]) -> list[tuple[list[int], list[int]]]:
    """Block lower triangular order of a square, structurally regular system (``structural.blt``):
    ``[(equation indices, unknown indices), ...]`` in evaluation order."""
    return block_lower_triangular(incidence(residuals, unknowns))


# ============================================================================ solving blocks

def solve_block(residuals: list[sp.Expr], unknowns: list[sp.Symbol], sources: list[int],
                keep_roots: bool = False, constants: frozenset[str] | None = None) -> list[Block]:
    """Explicit assignments for one BLT block, or a Newton block where it must stay implicit.

    ``keep_roots``: inside a loop, solve an equation for a variable only where its coefficient
    is free of the loop's other unknowns (``x*(a - b*y) = 0`` is not solved for y: dividing by x
    drops the root x = 0), so that a system with several solutions is solved by Newton from the
    start values and gives the solution they lead to, as Modelica's initialization does.

    ``constants``: the names of the parameters; with them, a loop is torn so as to divide by
    varying quantities as little as it can (``tearing.tear_ranked``): ``i = P/v`` from ``P = v*i``
    fails where v passes through 0."""
    if len(unknowns) == 1:
        expr = solve_explicit(residuals[0], unknowns[0])
        if expr is not None:
            return [Assignment(var=unknowns[0], expr=expr, source=sources[0])]
    unknown_set = set(unknowns)

    def solve(i: int, var: sp.Symbol) -> sp.Expr | None:
        if keep_roots and sp.diff(residuals[i], var).free_symbols & (unknown_set - {var}):
            return None
        return solve_explicit(residuals[i], var)

    incidence = [r.free_symbols & unknown_set for r in residuals]
    if constants is None:
        torn_loop = tear(incidence, unknowns, solve, key=lambda s: s.name)
    else:
        torn_loop = tear_ranked(incidence, unknowns, solve, lambda s: s.name,
                                lambda i, var: _coefficient_rank(residuals[i], var, constants))
    tears, rest = list(torn_loop.tears), list(torn_loop.residuals)
    if len(rest) != len(tears):
        raise ValueError("tearing failed: the block is structurally singular")
    # residuals of the tears, with the inner assignments substituted (innermost last)
    sub: dict[sp.Symbol, sp.Expr] = {}
    for var, expr, _ in torn_loop.assignments:
        sub[var] = expr.xreplace(sub)
    closed = [residuals[i].xreplace(sub) for i in rest]
    inner = tuple(Assignment(var=v, expr=e, source=sources[i]) for v, e, i in torn_loop.assignments)
    jac = sp.Matrix([[sp.diff(r, t) for t in tears] for r in closed])
    explicit = _linear_tears(tears, closed, jac, [sources[i] for i in rest])
    if explicit is not None:
        return explicit + list(inner)
    return [NewtonBlock(tears=tuple(tears), inner=inner, residuals=tuple(closed),
                        jacobian=tuple(tuple(jac[i, j] for j in range(len(tears))) for i in range(len(tears))),
                        sources=tuple(sources[i] for i in rest))]


def _coefficient_rank(residual: sp.Expr, var: sp.Symbol, constants: frozenset[str]) -> int:
    """0 when ``var``'s coefficient in ``residual`` is made of numbers and ``constants`` only, else 1."""
    return int(any(s.name not in constants for s in sp.diff(residual, var).free_symbols))


def _linear_tears(tears, closed, jac: sp.Matrix, sources) -> list[Block] | None:
    """The tears in closed form when the torn residuals are linear in them (and few), else None."""
    linear = all(not (entry.free_symbols & set(tears)) for entry in jac) and \
        not any(_in_condition(r, t) for r in closed for t in tears)
    if not linear or len(tears) > MAX_LINEAR_TEARS:
        return None
    rhs = sp.Matrix([-r.xreplace({t: 0 for t in tears}) for r in closed])
    try:
        sol = jac.LUsolve(rhs)
    except (ValueError, ZeroDivisionError):
        return None
    if any(s.has(sp.nan, sp.zoo) for s in sol):
        return None
    return [Assignment(var=t, expr=sp.together(s) if len(tears) > 1 else s, source=sources[k])
            for k, (t, s) in enumerate(zip(tears, sol))]


def solve_system(residuals: Sequence[sp.Expr], unknowns: Sequence[sp.Symbol]) -> list[Block]:
    """BLT-sort a square system and solve each block (see ``solve_block``)."""
    blocks: list[Block] = []
    for rows, cols in blt(residuals, unknowns):
        blocks.extend(solve_block([residuals[i] for i in rows], [unknowns[j] for j in cols], rows))
    return blocks


def substitute_blocks(blocks: Iterable[Block]) -> dict[sp.Symbol, sp.Expr]:
    """Closed forms of every explicitly assigned unknown (raises if a Newton block is present)."""
    sub: dict[sp.Symbol, sp.Expr] = {}
    for b in blocks:
        if isinstance(b, NewtonBlock):
            raise ValueError("implicit block")
        sub[b.var] = b.expr.xreplace(sub)
    return sub
