"""Precedence and associativity: random well-formed expressions parse to the value sympy gives.

Expressions are generated as Modelica text (numbers, + - * / ^, unary minus where Modelica allows
it, parentheses, comparisons, and/or/not, true/false), parsed by our parser, evaluated exactly
(fractions) by a small evaluator over the AST, and compared with sympy's value for the same text
(``^`` -> ``**``, ``<>`` -> ``!=``). Modelica's unary minus binds looser than ``^`` (-2^2 = -4), as
in Python and sympy; ``2^3^2`` is a syntax error.
"""
from __future__ import annotations

from decimal import Decimal
from fractions import Fraction

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sympy.parsing.sympy_parser import parse_expr, rationalize, standard_transformations

from mdlsim.dsl import ast
from mdlsim.dsl.diagnostics import MdlError
from mdlsim.dsl.parser import parse_expression

# ----------------------------------------------------------------------------- generator
# Syntactic levels of Modelica's expression grammar, loosest first; a text of level L may stand
# where level L or lower is required, otherwise it is put in parentheses.
OR, AND, NOT, REL, ARITH, TERM, FACTOR, PRIMARY = range(1, 9)

numbers = st.one_of(
    st.integers(0, 20).map(str),
    st.tuples(st.integers(0, 9), st.integers(0, 99)).map(lambda t: f"{t[0]}.{t[1]}"),
    st.tuples(st.integers(1, 9), st.sampled_from(["e", "E"]), st.sampled_from(["", "+", "-"]),
              st.integers(0, 2)).map(lambda t: f"{t[0]}{t[1]}{t[2]}{t[3]}"),
)


def at_least(level: int, text_level: tuple[str, int], parens: bool) -> str:
    text, own = text_level
    return f"({text})" if own < level or parens else text


@st.composite
def num_expr(draw, depth: int = 4) -> tuple[str, int]:
    """Numeric Modelica expression text and its level."""
    if depth <= 0 or draw(st.integers(0, 4)) == 0:
        return draw(numbers), PRIMARY
    kind = draw(st.sampled_from(["paren", "pow", "mul", "add", "neg"]))
    extra = lambda: draw(st.integers(0, 7)) == 0          # noqa: E731  an optional extra pair of ()
    if kind == "paren":
        return f"({draw(num_expr(depth - 1))[0]})", PRIMARY
    if kind == "pow":                                      # primary ^ primary, a small integer power
        base = at_least(PRIMARY, draw(num_expr(depth - 1)), False)
        exponent = draw(st.sampled_from(["0", "1", "2", "3", "(-1)", "(-2)", "(1)"]))
        return f"{base}^{exponent}", FACTOR
    if kind == "mul":                                      # term (* | /) factor
        left = at_least(TERM, draw(num_expr(depth - 1)), extra())
        right = at_least(FACTOR, draw(num_expr(depth - 1)), extra())
        return f"{left}{draw(st.sampled_from(['*', '/', ' * ', ' / ']))}{right}", TERM
    if kind == "add":                                      # arith (+ | -) term
        left = at_least(ARITH, draw(num_expr(depth - 1)), extra())
        right = at_least(TERM, draw(num_expr(depth - 1)), extra())
        return f"{left}{draw(st.sampled_from(['+', '-', ' + ', ' - ']))}{right}", ARITH
    operand = at_least(TERM, draw(num_expr(depth - 1)), extra())   # - term, first of an arith
    return f"-{operand}", ARITH


@st.composite
def bool_expr(draw, depth: int = 3) -> tuple[str, int]:
    """Boolean Modelica expression text and its level."""
    if depth <= 0 or draw(st.integers(0, 3)) == 0:
        if draw(st.booleans()):
            return draw(st.sampled_from(["true", "false"])), PRIMARY
        op = draw(st.sampled_from(["<", "<=", ">", ">=", "==", "<>"]))
        left = at_least(ARITH, draw(num_expr(2)), False)
        right = at_least(ARITH, draw(num_expr(2)), False)
        return f"{left} {op} {right}", REL
    kind = draw(st.sampled_from(["paren", "not", "and", "or"]))
    if kind == "paren":
        return f"({draw(bool_expr(depth - 1))[0]})", PRIMARY
    if kind == "not":                                      # not relation
        return f"not {at_least(REL, draw(bool_expr(depth - 1)), False)}", NOT
    if kind == "and":                                      # and-term and not-factor
        left = at_least(AND, draw(bool_expr(depth - 1)), False)
        right = at_least(NOT, draw(bool_expr(depth - 1)), False)
        return f"{left} and {right}", AND
    left = at_least(OR, draw(bool_expr(depth - 1)), False)
    right = at_least(AND, draw(bool_expr(depth - 1)), False)
    return f"{left} or {right}", OR


# ----------------------------------------------------------------------------- evaluation
def evaluate(e):
    """The exact value of an expression AST (Fraction or bool)."""
    if isinstance(e, ast.Number):
        return Fraction(Decimal(e.text))
    if isinstance(e, ast.Bool):
        return e.value
    if isinstance(e, ast.UnaryOp):
        v = evaluate(e.operand)
        return {"-": lambda: -v, "+": lambda: v, "not": lambda: not v}[e.op]()
    if isinstance(e, ast.BinaryOp):
        a = evaluate(e.left)
        if e.op == "and":
            return a and evaluate(e.right)
        if e.op == "or":
            return a or evaluate(e.right)
        b = evaluate(e.right)
        ops = {"+": lambda: a + b, "-": lambda: a - b, "*": lambda: a * b, "/": lambda: a / b,
               "^": lambda: a ** b, "<": lambda: a < b, "<=": lambda: a <= b, ">": lambda: a > b,
               ">=": lambda: a >= b, "==": lambda: a == b, "<>": lambda: a != b}
        return ops[e.op]()
    raise AssertionError(f"unexpected node {e!r}")


TRANSFORMS = standard_transformations + (rationalize,)


def sympy_value(text: str):
    """sympy's value of the Modelica text (exact); None where it is not a finite number."""
    python = text.replace("^", "**").replace("<>", "!=").replace("true", "True").replace("false", "False")
    try:
        value = parse_expr(python, transformations=TRANSFORMS)
    except (TypeError, ZeroDivisionError):      # e.g. a comparison with zoo (a division by zero)
        return None
    if isinstance(value, bool) or value.is_Boolean:
        return bool(value)
    if not value.is_Rational:
        return None                              # zoo, nan
    return Fraction(int(value.p), int(value.q))


def assert_same_value(text: str) -> None:
    tree = parse_expression(text)                # must parse: the text is well-formed Modelica
    try:
        ours = evaluate(tree)
    except ZeroDivisionError:
        return                                   # undefined: sympy's zoo/nan arithmetic is no reference
    assert ours == sympy_value(text), f"{text!r}: parsed as {tree!r}"


@settings(max_examples=300, deadline=None)
@given(num_expr())
def test_arithmetic_matches_sympy(expr):
    assert_same_value(expr[0])


@settings(max_examples=200, deadline=None)
@given(bool_expr())
def test_relations_and_logic_match_sympy(expr):
    assert_same_value(expr[0])


@pytest.mark.parametrize("text, value", [
    ("-2^2", -4), ("2^3*2", 16), ("2*3^2", 18), ("(2^3)^2", 64), ("2^(3^2)", 512), ("-2*3 + 1", -5),
    ("8/4/2", 1), ("8/(4/2)", 4), ("1 - 2 - 3", -4), ("2^(-1)", Fraction(1, 2)), ("-(2 - 3)", 1),
    ("1 + 2 < 4", True), ("not 1 > 2 and 2 > 3", False), ("true or false and false", True),
    ("not (true and false) or false", True), ("1 <> 1", False), ("-1 < -(2)", False),
])
def test_known_values(text, value):
    assert evaluate(parse_expression(text)) == value
    assert sympy_value(text) == value


@pytest.mark.parametrize("text", ["2^3^2", "a < b < c", "x * -y", "a + -b", "2^-1", "x / -2", "not not a",
                                  "a and or b", "(1 + 2"])
def test_not_modelica(text):
    with pytest.raises(MdlError):
        parse_expression(text)
