"""Block lower triangular order on incidence graphs whose order is known."""
from __future__ import annotations

import pytest

from mdlsim.compiler.structural.blt import block_lower_triangular

from .graphs import graph

A, B, C, D = 0, 1, 2, 3


def test_a_permuted_triangular_system_is_a_chain_of_single_blocks():
    # r1 gives a; r0 then c; r2 then b (it needs a and c); r3 then d (it needs b)
    rows = [[C, A], [A], [B, C, A], [D, B]]
    assert block_lower_triangular(graph(rows)) == [([1], [A]), ([0], [C]), ([2], [B]), ([3], [D])]


def test_an_algebraic_loop_is_one_block_after_what_it_needs():
    # r0 gives c, r1 then a; r2 and r3 both hold b and d: a 2x2 loop that needs a
    rows = [[C], [C, A], [A, B, D], [B, D]]
    assert block_lower_triangular(graph(rows)) == [([0], [C]), ([1], [A]), ([2, 3], [B, D])]


def test_a_fully_coupled_system_is_one_block():
    rows = [[A, B], [B, C], [C, A]]
    assert block_lower_triangular(graph(rows)) == [([0, 1, 2], [A, B, C])]


def test_a_structurally_singular_system_is_refused():
    with pytest.raises(ValueError, match="structurally singular"):
        block_lower_triangular(graph([[A], [A]], n_cols=2))
