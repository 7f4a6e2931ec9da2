"""The history of a forward run's ``delay()`` calls (Modelica 3.7.4.1).

``delay(expr, T)`` is expr(t - T) for t > t0 + T and expr(t0) before. The run keeps the solver's
dense output of every accepted step (the states there, to the solver's own order), over the last
seconds a delay reaches back only (its delayMax, plus those of the delays in its argument), and
evaluates the delay's argument (the module's
``_DELAY_ARGS``) at the state the dense output gives at t - T, with the inputs there. The values
at the grid points are kept as the run passes them (the run's results, its algebraic variables and
outputs, read those). The scipy integrator keeps the history (:mod:`.forward_scipy`); it ends its
segments at the breaking points t0 + k T of the constant delays, where a derivative of the
solution jumps, and bounds its steps by the least constant delay, so that t - T lies in the
history already. A delay time that varies is looked up where it falls (held in 0 .. delayMax at
the solver's trial points; at the grid points and the ends of accepted steps it must lie there);
a look-up past the history's end (such a delay shorter than a step) is extrapolated from the last
step's dense output, and counted (``stats["delays"]["extrapolated_lookups"]``).
"""
from __future__ import annotations

import bisect
import math
from typing import Callable

import numpy as np

from ..common import SimulationError

#: the entry of a run's ``guess`` dict (the per-run context generated functions receive) with its history
KEY = "_delays"
#: at most this many breaking points t0 + k T per constant delay become segment ends
MAX_BREAKS = 1000
#: a piece is dropped once it ended more than the longest delay (times this) ago
KEEP_MARGIN = 1.0 + 1e-9
#: compact the list of pieces when this many were dropped from its front
COMPACT_AFTER = 1024


class DelayHistory:
    """The history of one run: ``arg_at(k, s, x)`` is delay k's argument at time s with state x
    (the run's inputs at s), ``times_at(s, x)`` their delay times there."""

    def __init__(self, module, P, grid: np.ndarray, functions: tuple[Callable, Callable], x0):
        self.module = module
        self.arg_at, self.times_at = functions
        self.bounds = tuple((float(a), float(b)) for a, b in module._delay_bounds(P))
        for k, (delay, largest) in enumerate(self.bounds):
            _check_bound(module, k, delay, largest)
        self.span = max(_horizons(self.bounds, getattr(module, "DELAY_NESTED", ())))
        self.varying = any(math.isnan(d) for d, _ in self.bounds)
        self.t0 = float(grid[0])
        self.grid = grid
        self.starts: list[float] = []
        self.ends: list[float] = []
        self.pieces: list = []
        self.first = 0                                   # pieces before it are dropped
        self.kept_max = 0
        self.start_args = np.full(len(self.bounds), np.nan)
        self.x0 = x0
        self.on_grid = np.full((len(self.bounds), grid.size), np.nan)
        self.filled = 1
        #: look-ups past the history's end (a varying delay shorter than a step): extrapolated
        self.extrapolated = 0

    # ------------------------------------------------------------------ the run's side
    def start(self) -> None:
        """The arguments at t0 (each delay's value up to t0 + T): as many passes as there are
        delays, so that a delay of a delay takes its inner one's value at t0 (NaN before)."""
        for _ in self.bounds:
            self.start_args = np.array([self.arg_at(k, self.t0, self.x0) for k in range(len(self.bounds))])
        self.on_grid[:, 0] = self.start_args

    def breaking_points(self, end: float) -> list[float]:
        """t0 + k T of each constant delay T > 0, up to ``end`` (MAX_BREAKS at most each)."""
        out = []
        for delay, _ in self.bounds:
            if math.isnan(delay) or delay <= 0:
                continue
            count = min(int((end - self.t0) / delay), MAX_BREAKS)
            out += [self.t0 + k * delay for k in range(1, count + 1)]
        return out

    def max_step(self) -> float | None:
        """The least constant delay (a step no longer keeps t - T inside the history)."""
        constant = [d for d, _ in self.bounds if not math.isnan(d) and d > 0]
        return min(constant) if constant else None

    def accept(self, t_old: float, t_end: float, dense: Callable, n: int) -> None:
        """A step of the solver over [t_old, t_end] with its dense output: kept, the grid points
        it covers filled in, the pieces older than the longest delay dropped."""
        self.starts.append(t_old)
        self.ends.append(t_end)
        self.pieces.append((dense, n))
        grid = self.grid
        while self.filled < grid.size and grid[self.filled] <= t_end:
            s = float(grid[self.filled])
            x = dense(s)[:n]
            times = self.times_at(s, x)
            self.check_times(s, times)
            self.on_grid[:, self.filled] = [self.value(k, s, times[k]) for k in range(len(self.bounds))]
            self.filled += 1
        if self.varying:
            self.check_times(t_end, self.times_at(t_end, dense(t_end)[:n]))
        horizon = t_end - self.span * KEEP_MARGIN
        while self.first < len(self.ends) - 1 and self.ends[self.first] < horizon:
            self.pieces[self.first] = None
            self.first += 1
        if self.first >= COMPACT_AFTER:
            del self.starts[:self.first], self.ends[:self.first], self.pieces[:self.first]
            self.first = 0
        self.kept_max = max(self.kept_max, len(self.ends) - self.first)

    def state_at(self, s: float):
        """The state at ``s`` from the dense output of the step that covers it (the last step's,
        extrapolated, past the history's end); None before the first step."""
        if len(self.ends) == self.first:
            return None
        if s < self.starts[self.first] and self.first > 0:
            raise SimulationError(f"the history of the delays no longer reaches t = {s:.6g} s (kept from "
                                  f"t = {self.starts[self.first]:.6g} s): a delay reaches back farther than its "
                                  "delayMax")
        k = max(bisect.bisect_left(self.ends, s, lo=self.first), self.first)
        dense, n = self.pieces[min(k, len(self.ends) - 1)]
        return dense(s)[:n]

    # ------------------------------------------------------------------ the model's side
    def value(self, k: int, t: float, delay: float) -> float:
        """delay k's value at ``t`` with the delay time ``delay`` (held in 0 .. delayMax: a trial
        point of the solver may leave it; an accepted step may not, see ``check_times``)."""
        s = t - min(max(delay, 0.0), self.bounds[k][1])
        if s <= self.t0:
            return float(self.start_args[k])
        x = self.state_at(s)
        if x is None:
            return float(self.start_args[k])
        if s > self.ends[-1]:
            self.extrapolated += 1
        return self.arg_at(k, s, x)

    def check_times(self, t: float, times) -> None:
        """The delay times at an accepted point must lie in 0 .. delayMax (Modelica 3.7.4.1)."""
        for k, delay in enumerate(times):
            largest = self.bounds[k][1]
            if not 0.0 <= delay <= largest * KEEP_MARGIN:
                raise SimulationError(f"the delay time of {self.module.DELAYS[k]} is {delay:.6g} s at t = {t:.6g} s, "
                                      f"outside 0 .. delayMax = {largest:.6g} s (Modelica 3.7.4.1)")

    def on_run_grid(self, k: int, t) -> np.ndarray:
        """delay k on the run's grid (the values kept as the run passed the grid points)."""
        t = np.asarray(t, dtype=float)
        if t.shape == self.grid.shape and np.array_equal(t, self.grid):
            return self.on_grid[k]
        n = min(t.size, self.filled)
        if t.ndim == 1 and np.array_equal(t[:n], self.grid[:n]) and n == t.size:
            return self.on_grid[k, :n]          # a run that ended early (terminate())
        raise SimulationError(f"{self.module.DELAYS[k]}: its values are kept on the run's grid only, not at other "
                              "times")


def _horizons(bounds, nested) -> list[float]:
    """How far back each delay reaches: its delayMax, plus the farthest of the delays inside its
    argument (a delay of a delay looks up its inner one at t - T)."""
    out: dict[int, float] = {}

    def reach(k: int, depth: int = 0) -> float:
        if k not in out:
            inner = nested[k] if k < len(nested) and depth <= len(bounds) else ()
            out[k] = bounds[k][1] + max((reach(j, depth + 1) for j in inner), default=0.0)
        return out[k]

    return [reach(k) for k in range(len(bounds))]


def _check_bound(module, k: int, delay: float, largest: float) -> None:
    what = module.DELAYS[k]
    if not largest >= 0 or not math.isfinite(largest):
        raise SimulationError(f"the delayMax of {what} is {largest:g}: it must be a finite number at least 0")
    if not math.isnan(delay) and delay > largest:
        raise SimulationError(f"the delay time of {what} is {delay:g} s, larger than its delayMax {largest:g} s")
    if not math.isnan(delay) and delay == 0:
        raise SimulationError(f"the delay time of {what} is 0 with these parameters: write the expression itself "
                              "(a delay of 0 has no history)")


def delayed(guess, k: int, t, delay):
    """The value of the module's delay ``k`` at ``t`` (a point, or the run's grid) with the delay
    time ``delay`` (what generated code calls)."""
    history = guess.get(KEY) if guess is not None else None
    if history is None:
        raise SimulationError("a model with delay() is evaluated outside a run (its delays need the run's "
                              "history): use simulate()")
    if np.ndim(t) == 0:
        return history.value(k, float(t), float(delay))
    return history.on_run_grid(k, t)
