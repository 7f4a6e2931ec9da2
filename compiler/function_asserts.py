"""``assert(condition, message, level)`` as a statement of a function (Modelica 11.2.2, 8.3.7):
inlined with the function, each becomes an assertion of the model at its call, checked as an
assert-equation is (at the start and wherever the condition becomes false, located as a state
event), with the message and the time when it fails. Under an if-statement of the function the
condition applies where the branch is taken only. The message is text known when the function is
inlined: string literals joined by ``+`` and ``String(x)`` of numbers (the function's inputs are
known there when the call gives numbers, such as an interpolation table)."""
from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import DiagnosticSink

from .hybrid import DEFAULT_LEVEL, LEVELS, place
from .ir import WhenAction, WhenBranch, WhenClause

#: the significant digits of String(x) without significantDigits (Modelica's default)
STRING_DIGITS = 6


@dataclass(frozen=True)
class FunctionAssert:
    """One assert statement of an inlined function call."""

    holds: sp.Basic                  # the condition that must hold (where its branch is taken)
    message: str
    level: str                       # 'error' | 'warning'
    span: ast.Span                   # the statement
    function: str
    call: ast.Span                   # the call that was inlined


@dataclass(frozen=True)
class InlineContext:
    """Where an assert statement is met: the function, its call, and the conditions of the
    if-branches of the function that lead to it."""

    function: str
    call: ast.Span
    path: tuple[sp.Basic, ...] = ()


def assertion(conv, stmt: ast.CallStatement, env: dict, where: InlineContext,
              sink: DiagnosticSink) -> FunctionAssert | None:
    """The ``FunctionAssert`` of ``stmt`` run with the function's values ``env`` (``conv`` the
    symbolic converter); None after reporting a message that is not known text or a bad level."""
    call = stmt.call
    condition = conv.expr(call.args[0], env)
    if where.path:
        condition = sp.Or(sp.Not(sp.And(*where.path)), condition)
    message = message_text(conv, call.args[1], env)
    if message is None:
        sink.add("the message of assert() in a function must be text known when the function is inlined: string "
                 "literals joined by '+' and String() of numbers", stmt.span)
        return None
    levels = list(call.args[2:]) + [n.value for n in call.named_args if n.name == "level"]
    level = DEFAULT_LEVEL
    if levels:
        name = levels[0].dotted if isinstance(levels[0], ast.ComponentRef) else ""
        if name not in LEVELS:
            sink.add("the level of assert() must be AssertionLevel.error or AssertionLevel.warning", stmt.span)
            return None
        level = LEVELS[name]
    return FunctionAssert(holds=condition, message=message, level=level, span=stmt.span,
                          function=where.function, call=where.call)


def message_text(conv, e: ast.Expr, env: dict) -> str | None:
    """The text of an assert's message (None: not known when inlined)."""
    if isinstance(e, ast.String):
        return e.value
    if isinstance(e, ast.BinaryOp) and e.op == "+":
        left, right = message_text(conv, e.left, env), message_text(conv, e.right, env)
        return None if left is None or right is None else left + right
    if isinstance(e, ast.Call) and e.name == "String" and len(e.args) == 1:
        value = conv.expr(e.args[0], env)
        digits = [conv.expr(n.value, env) for n in e.named_args if n.name == "significantDigits"]
        if not value.is_number or any(not d.is_Integer for d in digits):
            return None
        if value.is_Integer:
            return str(int(value))
        return f"{float(value):.{int(digits[0]) if digits else STRING_DIGITS}g}"
    return None


def clauses(asserts: list[FunctionAssert]) -> tuple[WhenClause, ...]:
    """The assertions as when-clauses checked at the start (as assert-equations are), one per
    distinct condition and message."""
    out, seen = [], set()
    for a in asserts:
        key = (a.holds, a.message, a.level)
        if key in seen:
            continue
        seen.add(key)
        where = f"{place(a.span)}, in function '{a.function}' called at {place(a.call)}"
        text = f"{where} (assert)"
        action = WhenAction(kind="assert", value=a.holds, message=a.message, level=a.level, span=a.span,
                            where=where)
        branch = WhenBranch(condition=sp.Not(a.holds), actions=(action,), span=a.span, text=text)
        out.append(WhenClause(branches=(branch,), span=a.span, checked_at_start=True))
    return tuple(out)
