"""Tearing of an algebraic loop (Cellier's heuristic): causal assignments where possible, otherwise
tear the open variable that occurs in the most remaining equations, and go on.

The loop is given by its incidence (the unknowns of each equation) and a ``solve(equation,
variable)`` that returns the closed form of ``variable`` from ``equation`` or None when it cannot
be isolated there; what a closed form is does not matter here.

``tear_ranked`` weighs the assignments too: given ``rank(equation, variable)`` (0: the variable's
coefficient there is a constant, 1: it varies, and the solution divides by something that may
vanish, as ``i = P/v`` from ``P = v*i``), it keeps Cellier's tearing unless another first tear gives
no more tears and fewer such divisions (tearing ``i`` rather than ``P`` in a resistor heated by its
own loss power: ``P = v*i``, ``T = P/G + T0``, ``R = R0*(1 + a*(T - T0))``, the residual ``v - R*i``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Hashable, Sequence


@dataclass(frozen=True, kw_only=True)
class Tearing:
    """The tear variables, the causal assignments ``(variable, solution, equation)`` in evaluation
    order once the tears are known, and the equations left as residuals of the tears."""

    tears: tuple[Hashable, ...]
    assignments: tuple[tuple[Hashable, Any, int], ...]
    residuals: tuple[int, ...]


#: the largest loop whose first tear ``tear_ranked`` chooses by trying each unknown
MAX_RANKED_LOOP = 12


def tear(incidence: Sequence[set], unknowns: Sequence[Hashable], solve: Callable[[int, Hashable], Any],
         key: Callable[[Hashable], Any] | None = None, rank: Callable[[int, Hashable], int] | None = None,
         first: Hashable | None = None) -> Tearing:
    """Tear the loop ``incidence`` (see the module docstring); ``key`` orders the variables to break
    ties between equally busy candidates (the first in that order is torn). With ``rank``, each
    causal step takes the assignment of the lowest rank; ``first``: the variable torn first."""
    remaining = list(range(len(incidence)))
    known: set = set()
    tears: list = [] if first is None else [first]
    known |= set(tears)
    assignments: list[tuple[Hashable, Any, int]] = []
    while len(known) < len(unknowns):
        step = _causal_step(incidence, remaining, known, solve, rank)
        if step is not None:
            assignments.append(step)
            known.add(step[0])
            remaining.remove(step[2])
            continue
        var = _busiest(incidence, remaining, known, key)
        if var is None:
            break
        tears.append(var)
        known.add(var)
    return Tearing(tears=tuple(tears), assignments=tuple(assignments), residuals=tuple(remaining))


def tear_ranked(incidence: Sequence[set], unknowns: Sequence[Hashable], solve: Callable[[int, Hashable], Any],
                key: Callable[[Hashable], Any], rank: Callable[[int, Hashable], int]) -> Tearing:
    """``tear``, or the tearing from another first tear (each unknown tried, in ``key`` order, in a
    loop of at most ``MAX_RANKED_LOOP``) with no more tears and a lower sum of ranks (see the module
    docstring); the ranked causal steps there."""
    memo: dict = {}

    def solved(i, var):
        if (i, var) not in memo:
            memo[(i, var)] = solve(i, var)
        return memo[(i, var)]

    best = tear(incidence, unknowns, solved, key)
    score = _score(best, rank)
    if score[1] == 0 or len(unknowns) > MAX_RANKED_LOOP:
        return best
    for var in sorted(unknowns, key=key):
        other = tear(incidence, unknowns, solved, key, rank, first=var)
        if len(other.residuals) == len(other.tears) and _score(other, rank) < score:
            best, score = other, _score(other, rank)
    return best


def _score(torn: Tearing, rank) -> tuple[int, int]:
    """(the number of tears, the sum of the assignments' ranks)."""
    return len(torn.tears), sum(rank(i, var) for var, _, i in torn.assignments)


def _causal_step(incidence, remaining, known, solve, rank=None):
    """The first remaining equation with one open variable that it can be solved for (with
    ``rank``: the first of the lowest rank)."""
    found = None
    for i in remaining:
        open_vars = incidence[i] - known
        if len(open_vars) == 1:
            (var,) = open_vars
            solution = solve(i, var)
            if solution is None:
                continue
            if rank is None or rank(i, var) == 0:
                return var, solution, i
            found = found or (var, solution, i)
    return found


def _busiest(incidence, remaining, known, key):
    """The open variable that occurs in the most remaining equations (ties: the first by ``key``)."""
    counts: dict = {}
    for i in remaining:
        for v in incidence[i] - known:
            counts[v] = counts.get(v, 0) + 1
    if not counts:
        return None
    return max(sorted(counts, key=key), key=lambda v: counts[v])
