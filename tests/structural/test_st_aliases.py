"""Alias elimination on residuals written down directly, with hand-derived results."""
from __future__ import annotations

import sympy as sp

from mdlsim.compiler.ir import Alias
from mdlsim.compiler.structural.aliases import eliminate_aliases
from mdlsim.compiler.symbolic import der_symbol

a, b, c, d, e, f, u, w, x, y, z = sp.symbols("a b c d e f u w x y z", real=True)
k, p = sp.symbols("k p", real=True)


def _alphabetical(name: str, differentiated: set[str]) -> tuple:
    """Keep a differentiated variable, else the name that comes first in the alphabet."""
    return (name in differentiated, -ord(name[0]))


def _eliminate(residuals, unknowns, inputs=(), parameters=(k, p)):
    """``unknowns`` are the model's variables (their derivatives are not among them)."""
    return eliminate_aliases(residuals, unknowns=set(unknowns), inputs=set(inputs), parameters=set(parameters),
                             priority=_alphabetical)


def test_equalities_signs_parameter_factors_and_constants():
    # b = a, c = -b, d = 2 k a, e = p + 1; f + a c = e is no alias and stays
    result = _eliminate([a - b, b + c, d - 2 * k * a, e - p - 1, f + a * c - e], [a, b, c, d, e, f])
    assert set(result.aliases) == {Alias(name="b", coefficient=1, target="a"),
                                   Alias(name="c", coefficient=-1, target="a"),
                                   Alias(name="d", coefficient=2 * k, target="a"),
                                   Alias(name="e", coefficient=p + 1, target=None)}
    assert result.kept == (4,)
    assert sp.expand(result.residuals[0] - (f - a**2 - p - 1)) == 0


def test_an_alias_chain_ends_at_the_kept_variable():
    # c = b and b = a: c is an alias of a, whatever the order the equations come in
    result = _eliminate([c - b, b - a, f - c**2], [a, b, c, f])
    assert {al.name: (al.coefficient, al.target) for al in result.aliases} == {"b": (1, "a"), "c": (1, "a")}
    assert result.residuals == (f - a**2,)


def test_an_input_is_kept_even_against_the_priority():
    # u is a top-level input: the unknown a becomes its alias although a would be preferred;
    # b = 1 then makes f = u b an alias of u too
    result = _eliminate([a - u, f - a * b, b - 1], [a, b, f], inputs=[u])
    assert set(result.aliases) == {Alias(name="a", coefficient=1, target="u"),
                                   Alias(name="b", coefficient=1, target=None),
                                   Alias(name="f", coefficient=1, target="u")}
    assert result.residuals == ()


def test_states_equal_up_to_sign_merge_with_their_derivatives():
    # x = y with both differentiated: y goes, and der(y) becomes der(x)
    dx, dy = der_symbol("x"), der_symbol("y")
    result = _eliminate([dx - a, dy - b, x - y], [x, y, a, b])
    assert result.aliases == (Alias(name="y", coefficient=1, target="x"),)
    assert result.residuals == (dx - a, dx - b)


def test_states_in_another_ratio_are_left_to_index_reduction():
    # x = 2 y with both differentiated is a constraint between states; z = x is an alias
    dx, dy = der_symbol("x"), der_symbol("y")
    result = _eliminate([dx - a, dy - b, x - 2 * y, z - x, a + z], [x, y, z, a, b])
    assert [al.name for al in result.aliases] == ["z", "a"]
    assert result.kept == (0, 1, 2)
    assert result.residuals == (dx + x, dy - b, x - 2 * y)


def test_a_differentiated_variable_is_never_set_to_a_constant():
    dx = der_symbol("x")
    result = _eliminate([dx - a, x - p], [x, a])
    assert result.aliases == () and result.kept == (0, 1)
