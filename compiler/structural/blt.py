"""Block lower triangular (BLT) order of a square, structurally regular system.

After a perfect matching, equation ``i`` depends on equation ``k`` when it contains the variable
that ``k`` is matched to; the strongly connected components of that graph (scipy) are the blocks,
and a topological order of the components is the evaluation order.
"""
from __future__ import annotations

from graphlib import TopologicalSorter

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from .matching import match


def block_lower_triangular(graph: csr_matrix) -> list[tuple[list[int], list[int]]]:
    """``[(equation indices, variable indices), ...]`` in evaluation order: each block only needs
    variables of earlier blocks. Raises ``ValueError`` when the system is structurally singular."""
    m = match(graph)
    if (m < 0).any():
        raise ValueError("system is structurally singular")
    n = graph.shape[0]
    col_to_row = np.empty(n, dtype=int)
    col_to_row[m] = np.arange(n)
    # edge i -> k when equation i uses the unknown solved by equation k
    coo = graph.tocoo()
    src = coo.row
    dst = col_to_row[coo.col]
    keep = src != dst
    dep = csr_matrix((np.ones(int(keep.sum()), dtype=np.int8), (src[keep], dst[keep])), shape=(n, n))
    n_comp, labels = connected_components(dep, directed=True, connection="strong")
    members: dict[int, list[int]] = {}
    for i, lab in enumerate(labels):
        members.setdefault(int(lab), []).append(i)
    sorter: TopologicalSorter = TopologicalSorter()
    for lab in range(n_comp):
        sorter.add(lab)
    for a, b in zip(src[keep], dst[keep]):
        la, lb = int(labels[a]), int(labels[b])
        if la != lb:
            sorter.add(la, lb)        # la depends on lb
    # static_order is deterministic for a given insertion order
    order = list(sorter.static_order())
    return [(sorted(members[lab]), sorted(int(m[i]) for i in members[lab])) for lab in order]
