"""Dummy derivatives (Mattsson and Söderlind, 1993): after Pantelides, which derivatives become
algebraic unknowns ("dummies") so that the index-1 system keeps as many equations as unknowns.

Level by level, from the highest differentiated equations down to the once-differentiated ones:
the candidates are the highest derivatives in the level's equations (below the first level, the
derivatives one order below the last level's dummies); the dummies are the first candidates, in
the caller's order of preference, whose columns of the level's Jacobian are linearly independent
(a non-singular square submatrix at the point the Jacobian was evaluated at).
"""
from __future__ import annotations

from typing import Hashable, Protocol, Sequence

import numpy as np


class DummyProblem(Protocol):
    """What the selection needs to know about the system (the caller's variables are opaque)."""

    def candidates(self, equations: Sequence[int], among: set | None) -> list[Hashable]:
        """The candidate derivatives of ``equations``, most preferred as dummy first; ``among``
        (from the second level on) the derivatives one order below the last level's dummies."""

    def jacobian(self, equations: Sequence[int], variables: Sequence[Hashable]) -> np.ndarray:
        """∂ equations / ∂ variables, evaluated at a point."""

    def lower(self, variable: Hashable) -> Hashable:
        """The derivative one order below ``variable``."""


class NoRegularChoice(ValueError):
    """No choice of dummies makes a level's Jacobian non-singular."""

    def __init__(self, equations: Sequence[int]):
        super().__init__("no dummy derivatives make the differentiated constraints regular")
        self.equations = tuple(equations)


def independent_columns(matrix: np.ndarray) -> list[int]:
    """The first columns, in order, that keep the selection of full column rank, until there are as
    many as rows."""
    chosen: list[int] = []
    for j in range(matrix.shape[1]):
        trial = chosen + [j]
        if np.linalg.matrix_rank(matrix[:, trial]) == len(trial):
            chosen = trial
        if len(chosen) == matrix.shape[0]:
            break
    return chosen


def dummy_derivatives(problem: DummyProblem, highest: Sequence[int], parent: Sequence[int],
                      depth: Sequence[int]) -> set:
    """The dummy derivatives, given the highest differentiated equations and, for every equation,
    the one it is the derivative of (``parent``) and how often it is differentiated (``depth``)."""
    dummies: set = set()
    level = list(highest)
    among = None
    while level:
        ranked = problem.candidates(level, among)
        chosen = independent_columns(problem.jacobian(level, ranked))
        if len(chosen) < len(level):
            raise NoRegularChoice(level)
        picked = {ranked[j] for j in chosen}
        dummies |= picked
        # next level: the same equations one differentiation lower, for the lower derivatives
        level = [parent[k] for k in level if depth[k] > 1]
        among = {problem.lower(v) for v in picked}
    return dummies
