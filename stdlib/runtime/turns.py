"""Pairs of crossings inside one accepted step: a switching function that turns within the step.

An event is seen where a condition's value differs at the end of a step from the value it was
frozen at; a switching function that reaches zero and turns back within one step (``x > 0.999``
where x peaks at 1 between two steps) leaves the condition unchanged at both ends, and the pair of
crossings would be stepped over, a silently wrong result. After every accepted step the
switching function g of each condition is checked between the step's ends: the cubic Hermite
interpolant of g (its values and its derivatives along the trajectory at both ends, in the step's
fraction θ) shows where g turns towards zero inside the step; g on the dense output there (and,
where that is not clearly on the safe side, its minimum on the dense output found by golden
section) decides whether it reaches zero. Real simulators do the same (extremum checks of the
zero-crossing functions between steps).

Pure arithmetic, also compiled by numba for the compiled integrator (forward_kernel): no function
here calls another.
"""
from __future__ import annotations

import math

#: the step fraction of the differences that give g's derivative at a step's ends
DIFFERENCE = 1e-6
#: steps shorter than this (relative to max(1, |t|)) are not checked (a pair of crossings inside
#: is a tangency to rounding)
SHORTEST_STEP = 1e-7
#: g at the cubic's turning point on the safe side by more than SAFETY times the cubic's error
#: there: it does not reach zero (else its minimum on the dense output is searched)
SAFETY = 10.0
#: golden-section iterations of that search (the bracket shrinks to 0.618**40 ~ 4e-9 of the step)
GOLDEN_ITERATIONS = 40
GOLDEN = 0.6180339887498949


def side(g0: float, g1: float) -> float:
    """The side the condition holds over the step: the sign of g at its start (at its end where
    g starts at zero), 0.0 where g is zero at both ends (it stays there: no event)."""
    if g0 > 0.0 or (g0 == 0.0 and g1 > 0.0):
        return 1.0
    if g0 < 0.0 or (g0 == 0.0 and g1 < 0.0):
        return -1.0
    return 0.0


def hermite(g0: float, d0: float, g1: float, d1: float, th: float) -> float:
    """The cubic Hermite interpolant at θ of values g0, g1 and θ-derivatives d0, d1 at θ = 0, 1."""
    s = 1.0 - th
    return (g0 * (1.0 + 2.0 * th) + d0 * th) * s * s + (g1 * (3.0 - 2.0 * th) - d1 * s) * th * th


def turn(g0: float, d0: float, g1: float, d1: float) -> tuple:
    """``(θ, lo, hi)``: the interior local minimum θ of σ·p (p the cubic Hermite interpolant, σ =
    side(g0, g1)), the turning point of g towards zero, inside the bracket (lo, hi) between the
    cubic's other critical point and the step's ends; θ = -1.0 where it has none."""
    # (the arithmetic of side() inline: numba compiles this function alone)
    sg = 1.0 if g0 > 0.0 or (g0 == 0.0 and g1 > 0.0) else (-1.0 if g0 < 0.0 or (g0 == 0.0 and g1 < 0.0) else 0.0)
    if sg == 0.0:
        return -1.0, 0.0, 1.0
    # p'(θ) = a θ² + b θ + c
    a = 6.0 * (g0 - g1) + 3.0 * (d0 + d1)
    b = 6.0 * (g1 - g0) - 4.0 * d0 - 2.0 * d1
    c = d0
    r1, r2 = -1.0, -1.0
    scale = abs(a) + abs(b) + abs(c)
    if scale == 0.0:
        return -1.0, 0.0, 1.0
    if abs(a) <= 1e-12 * scale:
        if b != 0.0:
            r1 = -c / b
    else:
        disc = b * b - 4.0 * a * c
        if disc < 0.0:
            return -1.0, 0.0, 1.0
        q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
        r1 = q / a
        r2 = c / q if q != 0.0 else -1.0
    th, other = -1.0, -1.0
    for r in (r1, r2):
        if 0.0 < r < 1.0:
            if sg * (2.0 * a * r + b) > 0.0:
                th = r
            else:
                other = r
    if th < 0.0:
        return -1.0, 0.0, 1.0
    if 0.0 < other < th:
        return th, other, 1.0
    if th < other < 1.0:
        return th, 0.0, other
    return th, 0.0, 1.0


def needs_search(sg: float, g: float, cubic: float) -> bool:
    """Whether g = ``g`` at the cubic's turning point (``cubic`` there), on the safe side of zero
    (σ·g > 0), may still reach zero nearby: not farther from it than SAFETY times the cubic's error."""
    return sg * g <= SAFETY * abs(g - cubic)
