"""The scipy integrator's check for a pair of crossings inside one accepted step (``turns``): the
switching functions along the step's dense output, a bracket of the first one that reaches zero
and turns back, for the event location of forward_scipy."""
from __future__ import annotations

from typing import Callable

import numpy as np

from . import turns


class TurnWatch:
    """The check of one solver call's steps. ``crossings_at(s, y)``: every switching function at
    (s, y); ``changed(s, y)``: the indices of the conditions whose value there differs from the
    frozen one. The switching functions and their derivatives at a step's end are kept for the
    next step's start."""

    __slots__ = ("crossings_at", "changed", "last")

    def __init__(self, crossings_at: Callable, changed: Callable):
        self.crossings_at = crossings_at
        self.changed = changed
        self.last: tuple | None = None

    def _ends(self, dense, t0: float, t1: float) -> tuple:
        """g and its θ-derivative at both ends of the step (from the previous step where it ended at t0)."""
        h = t1 - t0
        eps = turns.DIFFERENCE * h
        if self.last is not None and self.last[0] == t0:
            g0, d0 = self.last[1], self.last[2]
        else:
            g0 = self.crossings_at(t0, dense(t0))
            d0 = (self.crossings_at(t0 + eps, dense(t0 + eps)) - g0) / turns.DIFFERENCE
        g1 = self.crossings_at(t1, dense(t1))
        d1 = (g1 - self.crossings_at(t1 - eps, dense(t1 - eps))) / turns.DIFFERENCE
        self.last = (t1, g1, d1)
        return g0, d0, g1, d1

    def check(self, dense, t0: float, t1: float):
        """``(t0, s, fired)``: the bracket of the first condition whose switching function reaches
        zero inside the step (t0, t1) and turns back (s: where it is at its extreme, the condition
        changed there), None where none does."""
        h = t1 - t0
        if not h > turns.SHORTEST_STEP * max(1.0, abs(t1)):
            self.last = None
            return None
        ends = self._ends(dense, t0, t1)
        if not all(np.isfinite(e).all() for e in ends):
            return None
        first = None
        for k, (g0, d0, g1, d1) in enumerate(zip(*(e.tolist() for e in ends))):
            th, lo, hi = turns.turn(g0, d0, g1, d1)
            if th < 0.0:
                continue
            s = self._extreme(dense, (t0, h, k), (g0, d0, g1, d1), (th, lo, hi))
            if s is not None and (first is None or s < first):
                first = s
        return None if first is None else (t0, first, self.changed(first, dense(first)))

    def _extreme(self, dense, step: tuple, cubic: tuple, bracket: tuple) -> float | None:
        """The time inside the step where switching function k, turned towards zero, is at or past
        zero with its condition changed; None where it stays on its side."""
        t0, h, k = step
        th, lo, hi = bracket
        sg = turns.side(cubic[0], cubic[2])

        def sg_g(theta: float) -> float:
            s = t0 + theta * h
            return sg * float(self.crossings_at(s, dense(s))[k])

        value = sg_g(th)
        if value > 0.0:
            if not turns.needs_search(sg, sg * value, turns.hermite(*cubic, th)):
                return None
            th, value = _golden(sg_g, lo, hi)
        if value > 0.0 or not np.isfinite(value):
            return None
        s = t0 + th * h
        return s if k in self.changed(s, dense(s)) else None


def _golden(fun: Callable, lo: float, hi: float) -> tuple:
    """(θ, fun(θ)) at the minimum of ``fun`` on (lo, hi) by golden section (stopping early where
    it reaches zero or below)."""
    c = hi - turns.GOLDEN * (hi - lo)
    d = lo + turns.GOLDEN * (hi - lo)
    fc, fd = fun(c), fun(d)
    for _ in range(turns.GOLDEN_ITERATIONS):
        if fc <= 0.0:
            return c, fc
        if fd <= 0.0:
            return d, fd
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - turns.GOLDEN * (hi - lo)
            fc = fun(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + turns.GOLDEN * (hi - lo)
            fd = fun(d)
    return (c, fc) if fc < fd else (d, fd)
