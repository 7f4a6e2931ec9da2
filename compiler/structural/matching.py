"""Maximum bipartite matching of equations to variables, and the Dulmage–Mendelsohn decomposition.

The incidence graph is a sparse matrix: row ``i`` (an equation) has an entry in column ``j`` when
the equation contains variable ``j``. The matching is scipy's Hopcroft–Karp; the decomposition
follows alternating paths from the unmatched rows (the over-determined part) and from the
unmatched columns (the under-determined part).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import maximum_bipartite_matching


def match(graph: csr_matrix) -> np.ndarray:
    """``m[i]`` = column matched to row ``i`` or -1 (scipy's Hopcroft–Karp)."""
    if graph.shape[0] == 0 or graph.shape[1] == 0:
        return -np.ones(graph.shape[0], dtype=int)
    return np.asarray(maximum_bipartite_matching(graph, perm_type="column"))


@dataclass(frozen=True, kw_only=True)
class Decomposition:
    """Dulmage–Mendelsohn view of a (possibly non-square) system after maximum matching."""

    row_match: tuple[int, ...]
    unmatched_rows: tuple[int, ...]
    unmatched_cols: tuple[int, ...]
    over_rows: tuple[int, ...]        # rows in the over-determined part
    under_cols: tuple[int, ...]       # columns in the under-determined part

    @property
    def perfect(self) -> bool:
        return not self.unmatched_rows and not self.unmatched_cols


def _reachable(start: list[int], neighbours, partner) -> set[int]:
    """Nodes reached from ``start`` by alternating paths: a node's neighbours, then their partners."""
    seen = set(start)
    stack = list(start)
    while stack:
        node = stack.pop()
        for other in neighbours(node):
            nxt = partner[other]
            if nxt >= 0 and nxt not in seen:
                seen.add(nxt)
                stack.append(nxt)
    return seen


def dulmage_mendelsohn(graph: csr_matrix) -> Decomposition:
    """Maximum matching, then the over-/under-determined parts by alternating paths."""
    m = match(graph)
    n_rows, n_cols = graph.shape
    col_match = -np.ones(n_cols, dtype=int)
    for i, j in enumerate(m):
        if j >= 0:
            col_match[j] = i
    unmatched_rows = [i for i in range(n_rows) if m[i] < 0]
    unmatched_cols = [j for j in range(n_cols) if col_match[j] < 0]
    csc = graph.tocsc()
    # over-determined: rows reachable from unmatched rows by (row -col-> matched row) paths
    over = _reachable(unmatched_rows, lambda i: graph.indices[graph.indptr[i]:graph.indptr[i + 1]], col_match)
    # under-determined: columns reachable from unmatched columns by (col -row-> matched col)
    under = _reachable(unmatched_cols, lambda j: csc.indices[csc.indptr[j]:csc.indptr[j + 1]], m)
    return Decomposition(row_match=tuple(int(x) for x in m), unmatched_rows=tuple(unmatched_rows),
                         unmatched_cols=tuple(unmatched_cols), over_rows=tuple(sorted(over)),
                         under_cols=tuple(sorted(under)))
