"""Tearing of an algebraic loop (Cellier's heuristic): causal assignments where possible, otherwise
tear the open variable that occurs in the most remaining equations, and go on.

The loop is given by its incidence (the unknowns of each equation) and a ``solve(equation,
variable)`` that returns the closed form of ``variable`` from ``equation`` or None when it cannot
be isolated there; what a closed form is does not matter here.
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


def tear(incidence: Sequence[set], unknowns: Sequence[Hashable], solve: Callable[[int, Hashable], Any],
         key: Callable[[Hashable], Any] | None = None) -> Tearing:
    """Tear the loop ``incidence`` (see the module docstring); ``key`` orders the variables to break
    ties between equally busy candidates (the first in that order is torn)."""
    remaining = list(range(len(incidence)))
    known: set = set()
    tears: list = []
    assignments: list[tuple[Hashable, Any, int]] = []
    while len(known) < len(unknowns):
        step = _causal_step(incidence, remaining, known, solve)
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


def _causal_step(incidence, remaining, known, solve):
    """The first remaining equation with one open variable that it can be solved for."""
    for i in remaining:
        open_vars = incidence[i] - known
        if len(open_vars) == 1:
            (var,) = open_vars
            solution = solve(i, var)
            if solution is not None:
                return var, solution, i
    return None


def _busiest(incidence, remaining, known, key):
    """The open variable that occurs in the most remaining equations (ties: the first by ``key``)."""
    counts: dict = {}
    for i in remaining:
        for v in incidence[i] - known:
            counts[v] = counts.get(v, 0) + 1
    if not counts:
        return None
    return max(sorted(counts, key=key), key=lambda v: counts[v])
