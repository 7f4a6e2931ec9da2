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


def _by_differentiation(r, unknowns, params):
    """linear_pair's answer by sympy's diff and expand alone (the definition it must keep)."""
    syms = r.free_symbols
    uk = [s for s in syms if s in unknowns]
    if not uk or len(uk) > 2 or any(s not in unknowns and s not in params for s in syms) or r.atoms(sp.Piecewise):
        return None
    coeffs = [sp.diff(r, s) for s in uk]
    if any(cf.free_symbols & set(uk) for cf in coeffs):
        return None
    rest = sp.expand(r - sum(cf * s for cf, s in zip(coeffs, uk)))
    if len(uk) == 2:
        return None if rest != 0 else (uk[0], coeffs[0], uk[1], coeffs[1])
    return None if rest.free_symbols - params else (uk[0], coeffs[0], None, rest)


def test_linear_pair_reads_the_coefficients_diff_gives_on_random_residuals():
    """The terms read off one by one (the fast way) give what differentiation gives, on sums,
    products of sums, powers, quotients and functions of unknowns and parameters."""
    import random

    from mdlsim.compiler.structural.aliases import linear_pair
    rng = random.Random(7)
    unknowns, params = {a, b, c}, {k, p}
    atoms = [a, b, c, k, p, sp.Integer(2), sp.Rational(1, 3)]

    def term(depth):
        kind = rng.randrange(6 if depth else 1)
        if kind == 0:
            return rng.choice(atoms)
        x, y = term(depth - 1), term(depth - 1)
        return [None, x * y, x + y, x / (k + 2), sp.exp(p) * x, x ** 2][kind]

    for _ in range(400):
        r = sum(term(2) for _ in range(rng.randrange(1, 4)))
        assert linear_pair(r, unknowns, params) == _by_differentiation(r, unknowns, params), r
