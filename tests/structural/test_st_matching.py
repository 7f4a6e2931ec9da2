"""Maximum matching and the Dulmage–Mendelsohn decomposition on incidence graphs with known answers."""
from __future__ import annotations

import itertools

import numpy as np

from mdlsim.compiler.structural.matching import dulmage_mendelsohn, match

from .graphs import graph


def _maximum_matching_size(rows: list[list[int]], n_cols: int) -> int:
    """By exhaustion: the largest set of rows that can take distinct columns."""
    for size in range(min(len(rows), n_cols), 0, -1):
        for chosen in itertools.combinations(range(len(rows)), size):
            for cols in itertools.product(*(rows[i] for i in chosen)):
                if len(set(cols)) == size:
                    return size
    return 0


def _is_matching(rows: list[list[int]], m: np.ndarray) -> bool:
    taken = [j for j in m if j >= 0]
    return len(taken) == len(set(taken)) and all(j < 0 or j in rows[i] for i, j in enumerate(m))


def test_the_only_perfect_matching_is_found():
    # row 1 can only take column 0, so row 0 must take 1, row 2 column 2 and row 3 column 3
    rows = [[0, 1], [0], [1, 2], [2, 3]]
    assert list(match(graph(rows))) == [1, 0, 2, 3]


def test_the_matching_is_maximum_where_a_greedy_one_is_not():
    # taking (0, 0) first blocks row 1; the maximum matching has 3 pairs
    rows = [[0, 1], [0], [1, 2]]
    m = match(graph(rows))
    assert _is_matching(rows, m) and int((m >= 0).sum()) == 3


def test_matching_size_agrees_with_exhaustion_on_random_graphs():
    rng = np.random.default_rng(1)
    for _ in range(40):
        n_rows, n_cols = int(rng.integers(1, 6)), int(rng.integers(1, 6))
        rows = [sorted(set(rng.integers(0, n_cols, size=int(rng.integers(1, 4))).tolist())) for _ in range(n_rows)]
        m = match(graph(rows, n_cols))
        assert _is_matching(rows, m)
        assert int((m >= 0).sum()) == _maximum_matching_size(rows, n_cols)


def test_over_determined_every_row_can_be_left_out():
    # 3 equations in 2 unknowns, a chain: any one of the three can be the surplus equation
    dm = dulmage_mendelsohn(graph([[0], [0, 1], [1]]))
    assert not dm.perfect
    assert len(dm.unmatched_rows) == 1 and dm.unmatched_cols == ()
    assert dm.over_rows == (0, 1, 2) and dm.under_cols == ()


def test_under_determined_every_column_can_be_left_free():
    # 2 equations in 3 unknowns, each column free in some maximum matching
    dm = dulmage_mendelsohn(graph([[0, 1, 2], [1, 2]]))
    assert dm.unmatched_rows == () and len(dm.unmatched_cols) == 1
    assert dm.over_rows == () and dm.under_cols == (0, 1, 2)


def test_over_under_and_well_determined_parts_at_once():
    # rows 0 and 1 compete for column 0 (over), columns 1 and 2 share row 2 (under),
    # row 3 and column 3 are well determined
    dm = dulmage_mendelsohn(graph([[0], [0], [1, 2], [3]]))
    assert dm.over_rows == (0, 1)
    assert dm.under_cols == (1, 2)
    assert dm.row_match[3] == 3


def test_a_regular_system_is_perfect():
    dm = dulmage_mendelsohn(graph([[0, 1], [1], [1, 2]]))
    assert dm.perfect and dm.over_rows == () and dm.under_cols == ()
