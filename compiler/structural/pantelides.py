"""Pantelides' algorithm (1988): which equations of a high-index system to differentiate, and how
often, so that the highest derivatives of the variables can be matched to the equations.

The structure is an incidence list (the variables of each equation) with the derivative links
of variables and equations. When an augmenting path from an equation fails, every variable it
visited gets its derivative (``add_derivative``) and every equation it visited is differentiated
(``differentiate``, which returns the incidence of the new equation); the search then goes on
from the derivative of the equation. What a variable or an equation is does not matter here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

#: augmenting-path rounds per equation before the system is declared singular
MAX_ROUNDS = 50


@dataclass(kw_only=True)
class IndexStructure:
    """Equations × variables with their derivative links (``-1``: none); grown in place."""

    incidence: list[list[int]]                     # variables of each equation
    var_derivative: list[int]                      # the variable that is the derivative of each one
    eq_derivative: list[int] = field(default_factory=list)    # the differentiated equation
    eq_parent: list[int] = field(default_factory=list)        # the equation it is the derivative of

    def __post_init__(self) -> None:
        n = len(self.incidence)
        self.eq_derivative = self.eq_derivative or [-1] * n
        self.eq_parent = self.eq_parent or [-1] * n

    def depth(self, equation: int) -> int:
        """How often ``equation`` is differentiated from an equation of the model."""
        d = 0
        while self.eq_parent[equation] >= 0:
            equation = self.eq_parent[equation]
            d += 1
        return d

    def index(self) -> int:
        """The differentiation index: one more than the deepest differentiation."""
        return 1 + max((self.depth(k) for k in range(len(self.incidence))), default=0)


class SingularSystem(RuntimeError):
    """The system stays singular however often its equations are differentiated."""


def pantelides(structure: IndexStructure, differentiate: Callable[[int], list[int]],
               add_derivative: Callable[[int], None] = lambda j: None, max_rounds: int = MAX_ROUNDS) -> list[int]:
    """Run the algorithm on ``structure`` (grown in place); returns the matching, variable → equation
    (``-1``: unmatched), of the highest derivatives to the highest equations.

    ``add_derivative(j)`` is called when variable ``j`` gets its derivative (the new variable's index
    is the next free one); ``differentiate(l)`` when equation ``l`` is differentiated, after the
    variables' derivatives exist."""
    assign = [-1] * len(structure.var_derivative)
    for k in range(len(structure.incidence)):
        i = k
        rounds = 0
        while True:
            rounds += 1
            if rounds > max_rounds:
                raise SingularSystem("index reduction does not terminate")
            colored_eq: set[int] = set()
            colored_var: set[int] = set()
            if _augment(structure, i, assign, colored_eq, colored_var):
                break
            _differentiate(structure, colored_eq, colored_var, assign, differentiate, add_derivative)
            i = structure.eq_derivative[i]
    return assign


def _differentiate(structure, colored_eq, colored_var, assign, differentiate, add_derivative) -> None:
    """Pantelides' step after a failed path: derivatives of the visited variables and equations."""
    for j in sorted(colored_var):
        if structure.var_derivative[j] < 0:
            add_derivative(j)
            structure.var_derivative.append(-1)
            assign.append(-1)
            structure.var_derivative[j] = len(structure.var_derivative) - 1
    for eq in sorted(colored_eq):
        if structure.eq_derivative[eq] < 0:
            structure.incidence.append(differentiate(eq))
            structure.eq_parent.append(eq)
            structure.eq_derivative.append(-1)
            structure.eq_derivative[eq] = len(structure.incidence) - 1
    for j in sorted(colored_var):
        assign[structure.var_derivative[j]] = structure.eq_derivative[assign[j]]


def _augment(structure: IndexStructure, i: int, assign: list[int], colored_eq: set[int],
             colored_var: set[int]) -> bool:
    """An augmenting path from equation ``i`` over the highest derivatives (depth first)."""
    colored_eq.add(i)
    inc = [j for j in structure.incidence[i] if structure.var_derivative[j] < 0]
    for j in inc:
        if assign[j] < 0:
            assign[j] = i
            return True
    for j in inc:
        if j not in colored_var:
            colored_var.add(j)
            if _augment(structure, assign[j], assign, colored_eq, colored_var):
                assign[j] = i
                return True
    return False
