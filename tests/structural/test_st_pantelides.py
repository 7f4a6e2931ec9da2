"""Pantelides' algorithm on incidence structures of known index.

The pendulum in Cartesian coordinates, x' = u, y' = v, u' = -λx, v' = -λy - g, x² + y² = L²,
is of index 3: the constraint is differentiated twice and the two velocity equations once
(Pantelides 1988; the same result as ModelingToolkit's test of its implementation), which
brings in x'' and y''.
"""
from __future__ import annotations

import pytest

from mdlsim.compiler.structural.pantelides import IndexStructure, SingularSystem, pantelides

X, Y, U, V, LAM, DX, DY, DU, DV = range(9)


def _structural_derivative(structure: IndexStructure):
    """The incidence of an equation's derivative: its variables and their derivatives."""
    def differentiate(eq: int) -> list[int]:
        old = structure.incidence[eq]
        return sorted(set(old) | {structure.var_derivative[j] for j in old})
    return differentiate


def _pendulum() -> IndexStructure:
    return IndexStructure(
        incidence=[[DX, U], [DY, V], [DU, LAM, X], [DV, LAM, Y], [X, Y]],
        var_derivative=[DX, DY, DU, DV, -1, -1, -1, -1, -1])


def test_pendulum_differentiates_the_constraint_twice_and_the_velocity_equations_once():
    s = _pendulum()
    added = []
    assign = pantelides(s, _structural_derivative(s), added.append)
    assert len(s.incidence) == 9                                  # 5 equations + 4 derivatives
    constraint_1 = s.eq_derivative[4]
    constraint_2 = s.eq_derivative[constraint_1]
    assert constraint_1 >= 0 and constraint_2 >= 0 and s.eq_derivative[constraint_2] == -1
    assert s.eq_derivative[0] >= 0 and s.eq_derivative[1] >= 0    # x' = u and y' = v, once
    assert s.eq_derivative[2] == s.eq_derivative[3] == -1         # the force equations never
    assert s.depth(constraint_2) == 2 and s.index() == 3
    # the new variables are x'' and y''
    assert sorted(added) == [DX, DY]
    assert {s.var_derivative[DX], s.var_derivative[DY]} == {9, 10}
    # the highest derivatives (u', v', λ, x'', y'') are matched one to one to the highest equations
    highest_vars = [j for j in range(len(s.var_derivative)) if s.var_derivative[j] < 0]
    highest_eqs = [k for k in range(len(s.incidence)) if s.eq_derivative[k] < 0]
    assert sorted(highest_vars) == sorted([DU, DV, LAM, 9, 10])
    assert sorted(assign[j] for j in highest_vars) == sorted(highest_eqs)
    assert all(j in s.incidence[assign[j]] for j in highest_vars)


def test_an_index_two_system_differentiates_its_constraint_once():
    # x' = y, 0 = x - g(t): the constraint is differentiated once and then determines x', and y
    # comes from the first equation
    x, y, dx = range(3)
    s = IndexStructure(incidence=[[dx, y], [x]], var_derivative=[dx, -1, -1])
    assign = pantelides(s, _structural_derivative(s))
    assert s.eq_derivative == [-1, 2, -1] and s.eq_parent == [-1, -1, 1]
    assert s.index() == 2
    assert assign[dx] == 2 and assign[y] == 0


def test_an_index_one_system_is_left_alone():
    x, z, dx = range(3)
    s = IndexStructure(incidence=[[dx, z], [z, x]], var_derivative=[dx, -1, -1])
    pantelides(s, _structural_derivative(s))
    assert len(s.incidence) == 2 and s.index() == 1


def test_a_system_that_stays_singular_is_refused():
    # two equations in the one algebraic variable z: no differentiation helps
    x, z, dx = range(3)
    s = IndexStructure(incidence=[[dx, x], [z], [z]], var_derivative=[dx, -1, -1])
    with pytest.raises(SingularSystem):
        pantelides(s, _structural_derivative(s))
