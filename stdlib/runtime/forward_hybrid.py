"""The discrete part of a forward run on the scipy integrator: time events and the event
iteration of a hybrid module (one with when-clauses, ``HYBRID``).

At an event instant (the start of the run, a state event the solver located, a scheduled time
event) the when-clauses are iterated as Modelica's specification defines it (8.6, appendix B): a
branch fires where its condition becomes true (it was false after the previous event, or at the
start for an assert) and no earlier branch of its clause fires; the firing branches set their
discrete states and reinit their states from the values before the iteration (``pre``); then the
conditions are evaluated again with the new values, until no branch fires. ``sample(start,
interval)`` is true at ``start + k interval`` (k = 0, 1, ...) only, and those instants and the
times where a condition on time alone switches (``time >= T``) are scheduled: the solver
integrates up to them exactly, no root search. ``initial()`` is true at the start's iteration,
``terminal()`` at the end's. An assert that fails stops the run with its message and time (level
error) or warns (level warning); ``terminate()`` ends the run at its time.
"""
from __future__ import annotations

import math
import warnings

from ..common import SimulationError

#: the most iterations of one event instant before it is an error (the clauses keep firing)
MAX_ITERATIONS = 100
#: two times closer than this (relative to max(1, |t|)) are one instant
SAME_INSTANT = 1e-12
#: the most event instants where a when-clause acts (ForwardOptions.max_events where given)
DEFAULT_MAX_EVENTS = 100_000
#: Zeno behaviour: a branch whose last ZENO_FIRINGS intervals each shrink by about the same ratio
#: below ZENO_RATIO (none by much less: within ZENO_RATIO_SPREAD above their mean; faster, as where
#: the solver's tolerance distorts the last tiny bounces, is accumulation too), the last shorter
#: than ZENO_INTERVAL (relative to max(1, |t|)); equal intervals (a fast sample) are no Zeno behaviour
ZENO_FIRINGS, ZENO_RATIO, ZENO_RATIO_SPREAD, ZENO_INTERVAL = 10, 0.99, 0.1, 1e-4
#: ... and, for an accumulation point found before the intervals are that short, a ratio below
#: ZENO_EARLY_RATIO and no trend in the ratios (the means of the window's two halves within
#: ZENO_TREND of 1 - ratio): the teeth of a shaft that speeds up pass at intervals whose ratio
#: rises toward 1 as 1 - c/k (c = 1 for exponential growth), a geometric look that is no Zeno
ZENO_EARLY_RATIO, ZENO_TREND = 0.95, 0.1


class Discrete:
    """The discrete part of one run: the module's when-functions, its sample and time events, and
    the conditions' values after the last event (for the rising edges of the next)."""

    def __init__(self, problem):
        module, P = problem.module, problem.P
        self.module, self.P, self.guess = module, P, problem.guess
        grid = getattr(problem, "t", None)
        self.t_end = float(grid[-1]) if grid is not None else math.inf
        self.samples = [(float(s), float(i)) for s, i in module._samples(P)]
        #: per sample, the last k whose instant start + k interval an event iteration has served
        self.served = [-1] * len(self.samples)
        for start, interval in self.samples:
            if not interval > 0:
                raise SimulationError(f"sample({start:g}, {interval:g}): the interval must be positive")
        self.times = sorted(float(v) for v in module._time_events(P))
        self.at_start = module.WHEN_AT_START
        #: per branch: an equation v = f(pre(v)), which acts wherever its condition holds
        self.level = getattr(module, "WHEN_LEVEL", (False,) * len(self.at_start))
        self.clause_of = [c for c, _ in module.WHEN_BRANCHES]
        self._held = frozenset(module.DISCRETE_STATES)
        self.before: list | None = None
        self.warnings: list[str] = []
        self.terminated: tuple[float, str] | None = None
        self.events = 0
        self.fired: list[tuple[float, int]] = []     # (time, branch) of every firing
        #: clause -> (branch, warning) of an accumulation the run goes on through until another branch ends it
        self.zeno_open: dict[int, tuple[int, str]] = {}
        #: the time an event instant is reported at (a state event's located time), None: its own
        self.instant: float | None = None
        options = getattr(problem, "options", None)
        self.max_events = getattr(options, "max_events", DEFAULT_MAX_EVENTS)

    # ------------------------------------------------------------------ time events
    def next_time_event(self, t: float) -> float:
        """The first scheduled instant after ``t`` (inf without one)."""
        tol = SAME_INSTANT * max(1.0, abs(t))
        best = math.inf
        for start, interval in self.samples:
            k = max(0, math.floor((t - start) / interval))
            while start + k * interval <= t + tol:
                k += 1
            best = min(best, start + k * interval)
        return min([best] + [s for s in self.times if s > t + tol])

    def sample_flags(self, t: float) -> list[bool]:
        """Which samples are due at ``t``: at ``t`` itself, or, for a state event, between its
        located instant and ``t`` just past the surface (a sample there is this event's: the
        integration goes on from ``t`` and would step over it)."""
        tol = SAME_INSTANT * max(1.0, abs(t))
        lo = t if self.instant is None else min(self.instant, t)
        out = []
        for j, (start, interval) in enumerate(self.samples):
            k = math.ceil((lo - tol - start) / interval)
            due = k >= 0 and start + k * interval <= t + tol and k > self.served[j]
            if due:              # (an instant a few ulp later, another event's, is not this sample's again)
                self.served[j] = k
            out.append(due)
        return out

    # ------------------------------------------------------------------ the event iteration
    def _conditions(self, t, x, u, w, pre, flags) -> list[bool]:
        return self.module._when_conditions_s(t, x, u, w, self.P, pre, flags, self.guess)

    def _firing(self, conditions: list[bool], previous: list[bool]) -> list[bool]:
        """The first branch of each clause whose condition has become true (or holds, for an
        equation v = f(pre(v)): its value differs from pre(v))."""
        fire, taken = [], set()
        for k, (now, was) in enumerate(zip(conditions, previous)):
            clause = self.clause_of[k]
            on = now and (self.level[k] or not was) and clause not in taken
            if on:
                taken.add(clause)
            fire.append(on)
        return fire

    def iterate(self, t: float, x: list, inputs, w, kind: str = "event") -> list:
        """The states after the event iteration at ``t`` from ``x`` (``inputs(x)``: u there);
        ``kind``: 'start' (initial() true, asserts checked), 'end' (terminal() true) or 'event'."""
        flags = [kind == "start", kind == "end"] + self.sample_flags(t)
        if self.before is None:
            quiet = [False, False] + [False] * len(self.samples)
            held = self._conditions(t, x, inputs(x), w, list(x), quiet)
            self.before = [False if at_start else c for c, at_start in zip(held, self.at_start)]
        previous = self.before
        for _ in range(MAX_ITERATIONS):
            x, conditions, fire = self._step(t, x, inputs, w, (flags, previous))
            if not any(fire):
                break
            previous = conditions
        else:
            self._unsettled(self.instant if self.instant is not None else t, fire)
        quiet = [False, False] + [False] * len(self.samples)
        self.before = self._conditions(t, x, inputs(x), w, list(x), quiet)
        if kind == "end":
            self._check_zeno_ended(t)
        return x

    def _step(self, t: float, x: list, inputs, w, edges: tuple) -> tuple:
        """One step of the event iteration with ``pre`` the states before it: the branches whose
        conditions rise (against ``previous``) act, with the conditions evaluated again on their
        results until the firing set and the states settle (the step's equations hold
        together, as Modelica solves them); the states, the conditions, the branches fired."""
        flags, previous = edges
        pre, acted, notes = list(x), [False] * len(previous), []
        for _ in range(MAX_ITERATIONS):
            u = inputs(x)
            conditions = self._conditions(t, x, u, w, pre, flags)
            fire = self._firing(conditions, previous)
            if not any(fire):
                break
            seen = self._as_acted_on(x, pre)
            new, notes = self.module._when_actions_s(t, seen, inputs(seen), w, self.P, pre, fire, self.guess)
            acted = [a or f for a, f in zip(acted, fire)]
            if new == x:
                break
            x = new
        else:
            self._unsettled(self.instant if self.instant is not None else t, fire)
        if any(acted):
            self._acted(self.instant if self.instant is not None else t, acted, notes)
        return x, conditions, acted

    def _as_acted_on(self, x: list, pre: list) -> list:
        """The values a step's actions read: the discrete states as the step has set them so far
        (the step's equations hold together), the continuous ones as before the step: reinit(v,
        -e*v) takes v before the event once (Modelica 8.3.6), not again on its own result."""
        held = self._held
        return [x[i] if i in held else pre[i] for i in range(len(x))]

    def _acted(self, t: float, acted: list, notes) -> None:
        """Count an instant where branches acted (at ``t``), check for too many and for Zeno
        behaviour, and raise or record its assertions and terminations."""
        self.events += 1
        if self.events > self.max_events:
            where = self.module.WHEN_BRANCHES[acted.index(True)][1]
            raise SimulationError(f"more than {self.max_events} event instants where when-clauses act: stopping "
                                  f"at t = {t:.9g} s (the when-clause at {where})")
        self.fired += [(t, k) for k, on in enumerate(acted) if on]
        self._close_zeno(acted)
        for k in (k for k, on in enumerate(acted) if on):
            self._zeno(k)
        self._notes(t, notes)

    def _zeno(self, branch: int) -> None:
        """An error where ``branch`` fires at times that accumulate (a bouncing ball coming to rest):
        past that point the model has no solution, and the solver would miss a crossing. Unless
        another condition of the same when-clause has not fired during the accumulation and can
        end it (``when {h < 0, h < -eps}``): then the run goes on with a warning, the accumulation
        ends where its intervals fall below the solver's resolution, and that other condition must
        fire before the run ends (:meth:`_check_zeno_ended`)."""
        times = [t for t, k in self.fired if k == branch][-(ZENO_FIRINGS + 2):]
        if len(times) < ZENO_FIRINGS + 2 or self.clause_of[branch] in self.zeno_open:
            return
        found = self._accumulation(times)
        if found is None:
            return
        mean, limit = found
        where = self.module.WHEN_BRANCHES[branch][1]
        text = (f"Zeno behaviour at t = {times[-1]:.9g} s: the when-clause at {where} fires at times that "
                f"accumulate at t = {limit:.9g} s (each interval {mean:.3g} times the one before)")
        if not self._other_conditions(branch, times[0]):
            raise SimulationError(f"{text}; the model has no solution past that point (e.g. hold the ball once "
                                  "it comes to rest)")
        text += (f"; the run goes on because another condition of that when-clause can end it: the events end "
                 f"where their intervals fall below the solver's resolution, and the result from t = {limit:.9g} s "
                 f"until that condition fires depends on the tolerances")
        self.zeno_open[self.clause_of[branch]] = (branch, text)
        self.warnings.append(text)
        warnings.warn(text, RuntimeWarning, stacklevel=2)

    def _accumulation(self, times: list) -> tuple[float, float] | None:
        """``(ratio, limit)`` where the intervals of ``times`` shrink geometrically and accumulate
        at ``limit``: the last interval shorter than ZENO_INTERVAL (none of the intervals shrinking
        much less than their mean ratio), or the limit before the run's end (then every ratio
        within ZENO_RATIO_SPREAD of the mean: a clear pattern, found while the solver still resolves
        the events; at loose tolerances it loses them before they are that short)."""
        gaps = [b - a for a, b in zip(times[:-1], times[1:])]
        if min(gaps) <= 0:
            return None
        ratios = [b / a for a, b in zip(gaps[:-1], gaps[1:])]
        mean = sum(ratios) / len(ratios)
        if not mean < ZENO_RATIO or max(ratios) - mean > ZENO_RATIO_SPREAD * mean:
            return None
        limit = times[-1] + gaps[-1] * mean / (1 - mean)
        if gaps[-1] <= ZENO_INTERVAL * max(1.0, abs(times[-1])):
            return mean, limit
        if (limit < self.t_end and mean <= ZENO_EARLY_RATIO and mean - min(ratios) <= ZENO_RATIO_SPREAD * mean
                and _no_trend(ratios, mean)):
            return mean, limit
        return None

    def _other_conditions(self, branch: int, since: float) -> list[int]:
        """The other branches of ``branch``'s when-clause that have not fired since ``since``."""
        clause = self.clause_of[branch]
        recent = {k for t, k in self.fired if t >= since}
        return [k for k, c in enumerate(self.clause_of) if c == clause and k != branch and k not in recent]

    def _close_zeno(self, acted: list) -> None:
        """An accumulation the run went on through ends where another branch of its clause acts."""
        self.zeno_open = {c: (branch, text) for c, (branch, text) in self.zeno_open.items()
                          if not any(on and self.clause_of[k] == c and k != branch for k, on in enumerate(acted))}

    def _check_zeno_ended(self, t: float) -> None:
        """At the end of the run: an accumulation the run went on through must have ended by then."""
        for _, text in self.zeno_open.values():
            raise SimulationError(f"{text}; but that condition has not fired by the end of the run at "
                                  f"t = {t:.9g} s: the model has no solution past the accumulation")

    def _unsettled(self, t: float, fire: list) -> None:
        places = sorted({self.module.WHEN_BRANCHES[k][1] for k, on in enumerate(fire) if on})
        raise SimulationError(f"the event iteration at t = {t:.9g} s does not settle: the when-clauses at "
                              f"{', '.join(places)} keep firing ({MAX_ITERATIONS} iterations)")

    def _notes(self, t: float, notes) -> None:
        for kind, message, where in notes:
            if kind == "error":
                raise SimulationError(f"assertion failed at t = {t:.9g} s ({where}): {message}")
            if kind == "warning":
                text = f"assertion (warning) at t = {t:.9g} s ({where}): {message}"
                self.warnings.append(text)
                warnings.warn(text, RuntimeWarning, stacklevel=2)
            elif self.terminated is None:
                self.terminated = (t, f"terminate() at t = {t:.9g} s ({where}): {message}")


def _no_trend(ratios: list[float], mean: float) -> bool:
    """Whether the interval ratios hold steady (ZENO_TREND): the mean of the later half of the
    window differs from the earlier half's by less than ZENO_TREND * (1 - mean)."""
    half = len(ratios) // 2
    early, late = ratios[:half], ratios[half:]
    return abs(sum(late) / len(late) - sum(early) / len(early)) <= ZENO_TREND * (1.0 - mean)
