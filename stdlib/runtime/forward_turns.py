"""The scipy integrator's check for a pair of crossings inside one accepted step (``turns``): the
switching functions along the step's dense output, a bracket of the first one that reaches zero
and turns back, for the event location of forward_scipy.

Each step's end is evaluated anyway (the conditions there, with their switching functions from
the same evaluation: the module's ``_events_s``), so the check costs no model evaluation where the
functions stay clear of zero: the cubic through the switching function's values at the last four
step ends (their derivatives by differences, two more evaluations, at the first step of a solver
call, where there is no history) shows where it turns towards zero inside the step, with the
difference from the quadratic through the last three as its error. Only where the turn may reach
zero is the function evaluated on the dense output (at the turn, then its extreme by golden
section)."""
from __future__ import annotations

from typing import Callable

from . import turns

#: step ends kept for the interpolant (a cubic through four)
HISTORY = 4
#: a switching function on one side at the kept step ends by more than CLEAR times their range is
#: clear of zero (a cubic through them stays within a few ranges of them)
CLEAR = 4.0


class TurnWatch:
    """The check of one solver call's steps. ``events_at(s, y)``: (the conditions, every switching
    function) at (s, y); ``changed(s, y)``: the indices of the conditions whose value there differs
    from the frozen one."""

    __slots__ = ("events_at", "changed", "history", "clear_until")

    def __init__(self, events_at: Callable, changed: Callable):
        self.events_at = events_at
        self.changed = changed
        self.history: list[tuple[float, list]] = []      # (t, g) at the last step ends
        #: per switching function, the time up to which it is clear of zero (``_clear``)
        self.clear_until: list[float] = []

    def g(self, s: float, y) -> list:
        return self.events_at(s, y)[1]

    def check(self, dense, t0: float, t1: float, y1):
        """``(t0, s, fired)``: the bracket of the first condition whose switching function reaches
        zero inside the step (t0, t1) and turns back (s: where it is at or past zero, the condition
        changed there), None where none does. ``y1``: the state at t1 (the one the conditions
        there were evaluated on)."""
        h = t1 - t0
        history = self.history
        if not h > turns.SHORTEST_STEP * max(1.0, abs(t1)):
            history.clear()
            return None
        if not history or history[-1][0] != t0:
            history[:] = [(t0, self.g(t0, dense(t0)))]
            self.clear_until = [-float("inf")] * len(history[0][1])
        g1 = self.g(t1, y1)
        history.append((t1, g1))
        if len(history) > HISTORY:
            del history[0]
        slopes = self._slopes(dense, t0, t1) if len(history) == 2 else None
        long_enough = t1 - history[0][0] >= 2.0 * h
        first = None
        until = self.clear_until
        for k in range(len(g1)):
            if t1 <= until[k]:
                continue
            if long_enough:
                until[k] = self._clear(k)
                if t1 <= until[k]:
                    continue
            s = self._condition(dense, (t0, h, k), slopes)
            if s is not None and (first is None or s < first):
                first = s
        return None if first is None else (t0, first, self.changed(first, dense(first)))

    def _clear(self, k: int) -> float:
        """The time up to which switching function k is clear of zero by its values at the kept
        step ends (spanning at least twice the step): on one side at all of them by more than
        CLEAR times their range, it cannot reach zero before its distance from zero at its fastest
        rate there times CLEAR; -inf where it is not clear."""
        history = self.history
        values = [g[k] for _, g in history]
        lo, hi = min(values), max(values)
        near = lo if lo > 0.0 else -hi
        if not near > CLEAR * (hi - lo):
            return -float("inf")
        rate = max(abs(b[1][k] - a[1][k]) / (b[0] - a[0]) for a, b in zip(history[:-1], history[1:]))
        return history[-1][0] + (near / (CLEAR * rate) if rate > 0.0 else float("inf"))

    def _slopes(self, dense, t0: float, t1: float) -> tuple:
        """The θ-derivatives of every switching function at both ends (differences on the dense output)."""
        eps = turns.DIFFERENCE * (t1 - t0)
        g0, g1 = self.history[0][1], self.history[1][1]
        a, b = self.g(t0 + eps, dense(t0 + eps)), self.g(t1 - eps, dense(t1 - eps))
        return ([(v - u) / turns.DIFFERENCE for u, v in zip(g0, a)],
                [(v - u) / turns.DIFFERENCE for u, v in zip(b, g1)])

    def _condition(self, dense, step: tuple, slopes):
        """Where switching function k reaches zero inside the step, its condition changed; None."""
        t0, h, k = step
        points = [((t - t0) / h, g[k]) for t, g in self.history]
        g0, g1 = points[-2][1], points[-1][1]
        sg = turns.side(g0, g1)
        if sg == 0.0 or not all(abs(v) < float("inf") for _, v in points):
            return None
        if slopes is not None:
            cubic = (g0, slopes[0][k], g1, slopes[1][k])
            th, lo, hi = turns.turn(*cubic)
            if th < 0.0:
                return None
            predicted, error = turns.hermite(*cubic, th), 0.0
        else:
            found = _interpolated_turn(points, sg)
            if found is None:
                return None
            th, lo, hi, predicted, error = found
            if sg * predicted > turns.SAFETY * error:
                return None
        return self._on_dense(dense, step, (th, lo, hi), (sg, predicted))

    def _on_dense(self, dense, step: tuple, bracket: tuple, prediction: tuple):
        t0, h, k = step
        th, lo, hi = bracket
        sg, predicted = prediction

        def sg_g(theta: float) -> float:
            s = t0 + theta * h
            return sg * float(self.g(s, dense(s))[k])

        value = sg_g(th)
        if value > 0.0:
            if not turns.needs_search(sg, sg * value, predicted):
                return None
            th, value = _golden(sg_g, lo, hi)
        if not value <= 0.0:
            return None
        s = t0 + th * h
        return s if k in self.changed(s, dense(s)) else None


def _interpolated_turn(points: list, sg: float):
    """``(θ, lo, hi, p(θ), error)``: the turn of σ·p towards zero inside (0, 1), p the polynomial
    through ``points`` ((θ, g), the last two at θ = 0 and 1), error its difference there from the
    one through all but the oldest point; None where it has none."""
    p = _newton(points)
    c = _monomial(p, [x for x, _ in points])
    # p' = c1 + 2 c2 θ + 3 c3 θ² as turns.turn's a θ² + b θ + c form, through its Hermite data
    d0 = c[1]
    d1 = sum(j * c[j] for j in range(1, len(c)))
    g0, g1 = points[-2][1], points[-1][1]
    if len(c) < 4:
        th = -c[1] / (2.0 * c[2]) if len(c) == 3 and c[2] != 0.0 else -1.0
        if not (0.0 < th < 1.0 and sg * c[2] > 0.0):
            return None
        lo, hi = 0.0, 1.0
    else:
        th, lo, hi = turns.turn(g0, d0, g1, d1)      # p is a cubic: its own Hermite interpolant
        if th < 0.0:
            return None
    value = _evaluate(c, th)
    lower = _evaluate(_monomial(_newton(points[1:]), [x for x, _ in points[1:]]), th)
    return th, lo, hi, value, abs(value - lower)


def _newton(points: list) -> list:
    """The divided differences of ``points`` ((x, y) pairs)."""
    xs = [x for x, _ in points]
    coef = [y for _, y in points]
    for j in range(1, len(points)):
        for i in range(len(points) - 1, j - 1, -1):
            coef[i] = (coef[i] - coef[i - 1]) / (xs[i] - xs[i - j])
    return coef


def _monomial(coef: list, xs: list) -> list:
    """The Newton form's coefficients (``coef`` at nodes ``xs``) as monomial ones, lowest first."""
    out = [0.0] * len(coef)
    for i in range(len(coef) - 1, -1, -1):
        # out = out * (θ - xs[i]) + coef[i]
        shifted = [0.0] + out[:-1]
        out = [s - xs[i] * o for s, o in zip(shifted, out)]
        out[0] += coef[i]
    return out


def _evaluate(c: list, th: float) -> float:
    out = 0.0
    for v in reversed(c):
        out = out * th + v
    return out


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
