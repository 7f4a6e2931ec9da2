"""Incidence structures for the structural tests, written down directly (no .mdl text)."""
from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix


def graph(rows: list[list[int]], n_cols: int | None = None) -> csr_matrix:
    """The incidence matrix whose row ``i`` has entries in the columns ``rows[i]``."""
    n_cols = 1 + max((j for r in rows for j in r), default=-1) if n_cols is None else n_cols
    r = [i for i, cols in enumerate(rows) for _ in cols]
    c = [j for cols in rows for j in cols]
    return csr_matrix((np.ones(len(r), dtype=np.int8), (r, c)), shape=(len(rows), n_cols))
