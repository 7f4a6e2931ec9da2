"""If-equations (Modelica 8.3.4) as equations with if-expressions, for ``flatten``.

``if c1 then A elseif c2 then B else C end if;`` holds the equations of the first branch whose
condition is true; every branch has the same number of equations. Each equation of one branch is
paired with one of every other branch, and each pair becomes one equation: where every branch
defines the same variable by an equation ``v = ...`` (or ``der(v) = ...``), the pair is
``v = if c1 then a elseif c2 then b else c``; otherwise, by position, the residuals
``0 = if c1 then a_l - a_r elseif ... else c_l - c_r``. The switches are then the if-expressions'
own, with their events. Nested if-equations are flattened first.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from mdlsim.dsl import ast
from mdlsim.dsl.ast import Span
from mdlsim.dsl.diagnostics import DiagnosticSink

#: the branch names of the messages: the first, the elseifs, the else
_THEN, _ELSE = "'then'", "'else'"


@dataclass(frozen=True)
class BranchEquation:
    """One equation of a branch: ``lhs = rhs`` (qualified), where it was written."""

    lhs: ast.Expr
    rhs: ast.Expr
    span: Span


def equations_of(item: ast.IfEquation, qualify: Callable[[ast.Expr], ast.Expr],
                 sink: DiagnosticSink) -> list[BranchEquation]:
    """The equations that ``item`` stands for (none after reporting a problem to ``sink``)."""
    conditions = [qualify(c) for c, _ in item.branches]
    bodies = [_body(body, qualify, sink) for _, body in item.branches]
    if not item.else_ and any(bodies):
        sink.add("an if-equation with equations needs an 'else' branch (with as many equations)", item.span)
        return []
    bodies.append(_body(item.else_, qualify, sink))
    if any(b is None for b in bodies):
        return []
    counts = [len(b) for b in bodies]
    if len(set(counts)) > 1:
        sink.add(f"the branches of this if-equation have different numbers of equations: {_counts(counts)}; "
                 "each branch must define the same number of equations", item.span)
        return []
    return [_merge(conditions, [bodies[j][i] for j in range(len(bodies))]) for i in range(counts[0])]


def _counts(counts: list[int]) -> str:
    names = [_THEN] + [f"'elseif' {k}" for k in range(1, len(counts) - 1)] + [_ELSE]
    return " and ".join(f"{n} equation{'s' if n != 1 else ''} in the {name} branch" for n, name in zip(counts, names))


def _body(items, qualify, sink) -> list[BranchEquation] | None:
    """A branch's equations, nested if-equations flattened (None: something there is refused)."""
    out: list[BranchEquation] = []
    for item in items:
        if isinstance(item, ast.Equation):
            out.append(BranchEquation(qualify(item.lhs), qualify(item.rhs), item.span))
        elif isinstance(item, ast.IfEquation):
            out += equations_of(item, qualify, sink)
        else:
            what = ("connect()" if isinstance(item, ast.Connect) else
                    "a for-equation" if isinstance(item, ast.ForEquation) else "this equation")
            sink.add(f"{what} inside an if-equation is not supported: only equations 'a = b' and if-equations",
                     item.span)
            return None
    return _paired(out)


def _paired(equations: list[BranchEquation]) -> list[BranchEquation]:
    """The equations sorted by the variable they define where each defines a different one
    (``v = ...``, ``der(v) = ...``), so that the branches pair by variable; else as written."""
    keys = [_defined(e) for e in equations]
    if None in keys or len(set(keys)) != len(keys):
        return equations
    return [e for _, e in sorted(zip(keys, equations), key=lambda pair: pair[0])]


def _defined(eq: BranchEquation) -> str | None:
    lhs = eq.lhs
    if isinstance(lhs, ast.ComponentRef):
        return lhs.dotted
    if isinstance(lhs, ast.Call) and lhs.name == "der" and len(lhs.args) == 1 \
            and isinstance(lhs.args[0], ast.ComponentRef):
        return f"der({lhs.args[0].dotted})"
    return None


def _merge(conditions: list[ast.Expr], pieces: list[BranchEquation]) -> BranchEquation:
    """One equation from the i-th equation of every branch (the else branch last); it is placed
    where the first branch's is written."""
    span = pieces[0].span
    keys = {_defined(p) for p in pieces}
    if len(keys) == 1 and None not in keys:
        rhs = ast.IfExpr(tuple(zip(conditions, (p.rhs for p in pieces[:-1]))), pieces[-1].rhs, span)
        return BranchEquation(pieces[0].lhs, rhs, span)
    residuals = [ast.BinaryOp("-", p.lhs, p.rhs, p.span) for p in pieces]
    zero = ast.Number(0.0, "0", span, is_integer=True)
    return BranchEquation(ast.IfExpr(tuple(zip(conditions, residuals[:-1])), residuals[-1], span), zero, span)


# ============================================================================ structural conditions

#: the relations and operators a condition on Boolean/Integer parameters is decided with
_DECIDE = {
    "==": lambda a, b: a == b, "<>": lambda a, b: a != b, "<": lambda a, b: a < b, "<=": lambda a, b: a <= b,
    ">": lambda a, b: a > b, ">=": lambda a, b: a >= b, "and": lambda a, b: bool(a) and bool(b),
    "or": lambda a, b: bool(a) or bool(b), "+": lambda a, b: a + b, "-": lambda a, b: a - b,
    "*": lambda a, b: a * b,
}


def chosen_branch(item: ast.IfEquation, qualify: Callable[[ast.Expr], ast.Expr],
                  value_of: Callable[[str], float | bool | None]):
    """``(equations, parameters)`` of the branch an if-equation takes when its conditions are
    decided by Boolean, Integer and enumeration parameters and constants with literal values
    (``if useHeatPort then ...``: Modelica's structural parameters), and the parameters that
    decided it; None when a condition depends on anything else (the if-equation then switches
    at run time)."""
    taken = decided_branch([qualify(cond) for cond, _ in item.branches], value_of)
    if taken is None:
        return None
    k, used = taken
    return (item.else_ if k is None else item.branches[k][1]), used


def decided_branch(conditions, value_of: Callable[[str], float | bool | None]):
    """``(k, parameters)``: the first of the (qualified) ``conditions`` that holds (k None: none,
    the else branch) when they are decided by literals and by the parameters ``value_of`` gives
    a value, and the parameters that decided it; None when one depends on anything else."""
    used: set[str] = set()
    for k, cond in enumerate(conditions):
        decided = _decide(cond, value_of, used)
        if decided is None:
            return None
        if decided:
            return k, used
    return None, used


def _decide(expr, value_of, used: set[str]):
    if isinstance(expr, ast.Bool):
        return expr.value
    if isinstance(expr, ast.Number):
        return expr.value
    if isinstance(expr, ast.ComponentRef) and len(expr.parts) == 1 and not expr.parts[0].subscripts:
        value = value_of(expr.parts[0].name)
        if value is not None:
            used.add(expr.parts[0].name)
        return value
    if isinstance(expr, ast.UnaryOp):
        a = _decide(expr.operand, value_of, used)
        return None if a is None else (not a) if expr.op == "not" else -a if expr.op == "-" else a
    if isinstance(expr, ast.BinaryOp) and expr.op in _DECIDE:
        a, b = _decide(expr.left, value_of, used), _decide(expr.right, value_of, used)
        return None if a is None or b is None else _DECIDE[expr.op](a, b)
    return None
