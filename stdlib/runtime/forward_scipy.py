"""The scipy integrator of forward runs: scipy's ODE solvers (``LSODA``, ``RK45``, ...) step by step
between events.

Every switching condition of the model is frozen while the solver integrates a smooth system. An
event is a change of a condition's value: after every step the conditions are evaluated at the
step's end, and where one has changed the solver stops exactly where its zero-crossing function
vanishes (Brent's method on the dense output), the condition is flipped, and the integration
restarts just past the switching surface, so that a switch never smears over a step. A
zero-crossing function that depends on time itself (``sin(2*pi*time)``; the module's EVENT_TIME)
is integrated along with the states, so that the solver's error control keeps the steps short
enough to follow it: no step jumps over a pair of its crossings. A zero-crossing function that
stays at zero without the condition changing (``abs(f)`` with f = 0, ``sign(x)`` at x = 0) is no
event. The model is evaluated one point at a time by its plain-Python flavour (``_rhs_s``,
``_outputs_s``, ``_crossings_s``, ``_modes``).
"""
from __future__ import annotations

import warnings
from typing import Callable, NamedTuple

import numpy as np

from ..common import SimulationError
from . import delays
from .forward_hybrid import SAME_INSTANT, Discrete
from .forward_problem import (CRAWL_FRACTION, CRAWL_STEPS, ForwardProblem, bad_states, crawl_message, forward_result,
                              undefined_at)
from .forward_turns import TurnWatch
from .newton import numeric_jacobian
from .result import Result
from .signals import TabulatedSignal

#: scipy solvers that use the model's analytic Jacobian
IMPLICIT_METHODS = ("LSODA", "BDF", "Radau")
#: breaking points of delays closer than this (relative to max(1, |t|)) are one segment end
BREAK_MERGE = 1e-12
#: a step past a switching surface, relative to max(1, |t|)
EVENT_STEP = 1e-9
#: more events than CHATTER_EVENTS within CHATTER_SPAN (relative to max(1, |t|)) is chattering
CHATTER_EVENTS = 50
CHATTER_SPAN = 1e-6
#: the switching time is located to this, relative to max(1, |t|) (well inside EVENT_STEP)
EVENT_TIME_TOL = 1e-13
#: the step, relative to max(1, |t|), of the difference that gives the time derivative of a
#: zero-crossing function that depends on time itself
TIMED_DIFFERENCE = 1.4901161193847656e-08


class _Call(NamedTuple):
    """What one solver call produced: the step ends ``t`` and states ``y`` (n, len(t)), the dense
    output ``sol`` over them, ``status`` (0: at the end of the span, 1: at an event), the indices
    of the conditions that changed there, and the solver's counts."""

    t: np.ndarray
    y: np.ndarray
    sol: object
    status: int
    fired: tuple
    nfev: int
    njev: int


class _Integration:
    """The run's state between solver calls: the state, the trajectory so far (times and values
    on the grid), the recent events, the statistics. ``inputs_at(s, x, z, w, mode)``: u at one
    point; ``u_of(s)``: the tabulated inputs at s (None: a driver or callable)."""

    __slots__ = ("problem", "inputs_at", "u_of", "state", "times", "values", "recent_events", "stats", "timed",
                 "tracked",
                 "discrete", "delays")

    def __init__(self, problem: ForwardProblem, inputs_at: Callable, u_of: Callable | None):
        self.problem = problem
        self.inputs_at = inputs_at
        self.u_of = u_of
        self.state = np.concatenate([problem.x_init, problem.z_init])
        self.times: list = []
        self.values: list = []
        self.recent_events: list = []
        method = problem.options.method
        self.stats = {"method": method if isinstance(method, str) else getattr(method, "__name__", str(method)),
                      "steps": 0, "rhs_evaluations": 0, "jacobian_evaluations": 0, "events": 0, "segments": 0}
        #: the conditions whose zero-crossing functions depend on time itself (integrated with the states)
        self.timed = [k for k, timed in enumerate(getattr(problem.module, "EVENT_TIME", ())) if timed]
        #: the zero-crossing functions of noEvent relations on time itself, followed likewise
        self.tracked = int(getattr(problem.module, "TRACKED", 0))
        #: the when-clauses' event iteration and time events (None: a module without when-clauses)
        self.discrete = Discrete(problem) if getattr(problem.module, "HYBRID", False) else None
        #: the history of the delay() calls (None: a module without)
        self.delays = _delay_history(self) if getattr(problem.module, "DELAYS", ()) else None


def _delay_history(run: _Integration) -> delays.DelayHistory:
    """The run's history of its delays, in its ``guess`` (where generated code looks it up)."""
    problem = run.problem
    module, P, guess, n_x = problem.module, problem.P, problem.guess, problem.n_x

    def point(s, y):
        yl = list(y)
        x, z = yl[:n_x], np.asarray(yl[n_x:])
        wv = tuple(sig(s) for sig in problem.signals)
        return x, run.inputs_at(s, x, z, wv, None), wv

    def argument(k, s, y):
        x, u, wv = point(s, y)
        return float(module._DELAY_ARGS[k](s, x, u, wv, P, None, guess)[0])

    def times(s, y):
        x, u, wv = point(s, y)
        return module._delay_times_s(s, x, u, wv, P, None, guess)

    history = delays.DelayHistory(module, P, problem.t, (argument, times), run.state)
    guess[delays.KEY] = history
    history.start()
    return history


def _with_breaking_points(problem: ForwardProblem, history: delays.DelayHistory) -> ForwardProblem:
    """The segments ended at the breaking points of the constant delays (t0 + k T, where a derivative
    of the solution jumps), the steps bounded by the least constant delay."""
    cuts = np.unique(np.concatenate([problem.cuts, history.breaking_points(float(problem.t[-1]))]))
    # breaking points of two delays that coincide to rounding (0.3*4, 0.4*3) are one
    close = np.diff(cuts) <= BREAK_MERGE * np.maximum(1.0, np.abs(cuts[1:]))
    cuts = np.concatenate([cuts[:1], cuts[1:][~close]])
    cuts[-1] = problem.cuts[-1]
    options, bound = problem.options, history.max_step()
    if bound is not None and (options.max_step is None or options.max_step > bound):
        options = options._replace(max_step=bound)
    return problem._replace(cuts=cuts, options=options)


def simulate(problem: ForwardProblem, started: float) -> Result:
    """Integrate ``problem`` with the scipy solver ``problem.options.method``;
    ``stats["wall_time"]`` from ``started``."""
    inputs_at, u_of = _input_functions(problem)
    run = _Integration(problem, inputs_at, u_of)
    if run.delays is not None:
        run.problem = problem = _with_breaking_points(problem, run.delays)
    cuts = problem.cuts
    if run.discrete is not None:
        _discrete_event(run, float(cuts[0]), _held(problem, cuts[0], cuts[1]), "start")
    for a, b in zip(cuts[:-1], cuts[1:]):
        _segment(run, a, b)
        if run.discrete is not None and run.discrete.terminated is not None:
            break
    else:
        if run.discrete is not None:
            _discrete_event(run, float(cuts[-1]), _held(problem, cuts[-2], cuts[-1]), "end")
    if run.discrete is not None:
        problem = _discrete_stats(run)
    traj = _on_grid(problem.t, run.times, run.values)
    if run.delays is not None:
        run.stats["delays"] = {"calls": list(problem.module.DELAYS), "breaking_points": int(problem.cuts.size - 2),
                               "steps_kept_at_most": run.delays.kept_max,
                               "extrapolated_lookups": run.delays.extrapolated}
    return forward_result(problem, traj[:problem.n_x], traj[problem.n_x:], run.stats, started)


def _held(problem: ForwardProblem, a: float, b: float) -> tuple:
    """The known inputs held over the segment (a, b)."""
    return tuple(sig(0.5 * (a + b)) for sig in problem.signals)


def _discrete_event(run: _Integration, s: float, wv: tuple, kind: str) -> None:
    """The event iteration of the when-clauses at ``s`` (forward_hybrid) on the run's state."""
    problem = run.problem
    n_x = problem.n_x
    z = run.state[n_x:]
    x = run.discrete.iterate(s, run.state[:n_x].tolist(), lambda xx: run.inputs_at(s, xx, z, wv, None), wv, kind)
    run.discrete.instant = None
    run.state = np.concatenate([np.asarray(x, dtype=float), z])


def _discrete_stats(run: _Integration) -> ForwardProblem:
    """The discrete part's statistics; the problem on the grid up to a terminate() (the run's end)."""
    problem, discrete = run.problem, run.discrete
    run.stats["when_events"] = discrete.events
    run.stats["when_fired"] = list(discrete.fired)
    run.stats["warnings"] = list(discrete.warnings)
    if discrete.terminated is None:
        return problem
    end, message = discrete.terminated
    run.stats["terminated"] = {"time": end, "message": message}
    warnings.warn(message + " (the run ends there)", RuntimeWarning, stacklevel=3)
    keep = problem.t <= end * (1 + EVENT_TIME_TOL) + EVENT_TIME_TOL
    return problem._replace(t=problem.t[keep], U=None if problem.U is None else problem.U[:, keep])


def _input_functions(problem: ForwardProblem):
    """``(inputs_at, u_of)``: u at one point (s, x, z, w, mode) from the tabulated inputs, the
    driver's law or the user's callable on the outputs at INPUT_START; u_of: the tabulated
    inputs at a time (None where u depends on the state)."""
    module, P, guess, driver, u = problem.module, problem.P, problem.guess, problem.driver, problem.u_func
    n_u = len(module.INPUTS)
    outputs_s = module._outputs_s
    u_start = tuple(float(v) for v in module.INPUT_START)
    u_of = None
    if problem.U is not None:
        u_sig = [TabulatedSignal(problem.t, problem.U[k], hold=False) for k in range(n_u)]

        def u_of(s):
            return [sig(s) for sig in u_sig]

    def inputs_at(s, x, z, wv, mode):
        if u_of is not None:
            return u_of(s)
        y = outputs_s(s, x, u_start, wv, P, mode, guess)
        if driver is not None:
            return np.asarray(driver.control(s, z, y), dtype=float).reshape(n_u).tolist()
        return np.asarray(u(s, np.asarray(x), y), dtype=float).reshape(n_u).tolist()

    return inputs_at, u_of


def _segment(run: _Integration, a: float, b: float) -> None:
    """Integrate from ``a`` to ``b`` (held known inputs constant), stopping at every event."""
    problem = run.problem
    wv = _held(problem, a, b)
    seg_t = a
    discrete = run.discrete
    if discrete is not None and a > problem.cuts[0] and problem.signals:
        _discrete_event(run, a, wv, "event")     # a condition on a known input that changed here
    while seg_t < b:
        scheduled = discrete.next_time_event(seg_t) if discrete is not None else np.inf
        end = min(b, scheduled)
        mode = _modes(run, seg_t, run.state, wv)
        f = _rhs_function(run, wv, mode)
        sol = _solve(run, f, (seg_t, end), wv, mode)
        at_event = end == scheduled and sol.status != 1
        _record(run, sol, seg_t, SAME_INSTANT * max(1.0, abs(end)) if at_event else 0.0)
        located = sol.t[-1]
        seg_t = _past_event(run, sol, f, wv, mode) if sol.status == 1 else end
        if discrete is not None and (sol.status == 1 or end == scheduled):
            # just past the surface (conditions on time itself hold their new value there), the
            # instant reported as the located time
            discrete.instant = float(located) if sol.status == 1 else None
            _discrete_event(run, seg_t, wv, "event")
            if discrete.terminated is not None:
                return
        if problem.options.progress is not None:
            problem.options.progress(seg_t)


def _modes(run: _Integration, s: float, state: np.ndarray, wv: tuple):
    """The event conditions at (s, state), to freeze them (None for a model without events)."""
    problem = run.problem
    if not problem.module.EVENTS:
        return None
    n_x = problem.n_x
    x, z = state[:n_x], state[n_x:]
    u_now = run.inputs_at(s, x.tolist(), z, wv, None)
    return problem.module._modes(s, x, np.asarray(u_now), wv, problem.P, problem.guess)


def _rhs_function(run: _Integration, wv: tuple, mode) -> Callable:
    """The right-hand side f(s, y, mode) of the plant and the driver's states, the conditions
    frozen at ``mode``."""
    problem = run.problem
    inputs_at, rhs_s, outputs_s = run.inputs_at, problem.module._rhs_s, problem.module._outputs_s
    P, guess, driver, n_x, n_z = problem.P, problem.guess, problem.driver, problem.n_x, problem.n_z

    def f(s, y, mode=mode):
        yl = y.tolist()
        x, z = yl[:n_x], y[n_x:]
        uu = inputs_at(s, x, z, wv, mode)
        try:
            dx = rhs_s(s, x, uu, wv, P, mode, guess)
        except ArithmeticError as err:       # 1/k with k = 0, a power past the largest float
            raise SimulationError(undefined_at(problem.module, s, x, err)) from None
        if mode is not None and not np.isfinite(dx).all():
            # a trial point beyond a switching surface, outside the frozen branch's domain:
            # evaluate the branch that holds there (the event logic stops at the surface)
            dx = rhs_s(s, x, uu, wv, P, None, guess)
        if n_z:
            yy = outputs_s(s, x, uu, wv, P, mode, guess)
            return np.concatenate([dx, np.asarray(driver.state_derivative(s, z, yy), dtype=float)])
        return dx

    return f


def _jacobian_function(run: _Integration, wv: tuple, mode) -> Callable | None:
    """The analytic ∂f/∂x for the implicit methods with tabulated inputs (forward differences
    where it is not finite), else None (the solver differences)."""
    problem = run.problem
    u_of = run.u_of
    if problem.options.method not in IMPLICIT_METHODS or problem.n_z or u_of is None:
        return None
    module, P, guess = problem.module, problem.P, problem.guess

    def jac(s, y, mode=mode):
        uu = np.asarray(u_of(s))
        J = module._jacobian(s, y, uu, wv, P, mode, guess)
        if not np.isfinite(J).all():
            # e.g. 0 * (negative)**0.8 in a branch that contributes nothing: the analytic
            # form is not evaluable there, forward differences are
            J = numeric_jacobian(lambda xx: module._rhs(s, xx, uu, wv, P, mode, guess), y)
        return J

    return jac


def _events_function(run: _Integration, wv: tuple) -> Callable:
    """``events_at(s, y)``: (the event conditions, their zero-crossing functions) at (s, y), the
    inputs from the model as it holds there; the last point's kept (the check of a step's end and
    the watch for a pair of crossings ask for the same point)."""
    module, P, guess, n_x = run.problem.module, run.problem.P, run.problem.guess, run.problem.n_x
    inputs_at = run.inputs_at
    events_s = getattr(module, "_events_s", None)
    last = [None, None, None]

    def events_at(s, y):
        if y is last[1] and s == last[0]:
            return last[2]
        yl = y.tolist()
        x, z = yl[:n_x], y[n_x:]
        u = inputs_at(s, x, z, wv, None)
        if events_s is not None:
            out = events_s(s, x, u, wv, P, guess)
        else:
            out = (module._modes(s, x, np.asarray(u), wv, P, guess),
                   module._crossings_s(s, x, u, wv, P, guess).tolist())
        last[0], last[1], last[2] = s, y, out
        return out

    return events_at


def _changed_conditions(run: _Integration, wv: tuple, mode, events_at: Callable | None = None) -> Callable:
    """``changed(s, y)``: the indices of the conditions whose value at (s, y) differs from the
    frozen ``mode`` (the inputs from the model as it holds there)."""
    events_at = events_at or _events_function(run, wv)

    def changed(s, y):
        now = events_at(s, y)[0]
        return tuple(k for k, (a, b) in enumerate(zip(now, mode)) if a != b)

    return changed


def _crossings_function(run: _Integration, wv: tuple, mode) -> Callable:
    """``crossings_at(s, y)``: the zero-crossing functions of every condition at (s, y), an array."""
    problem = run.problem
    crossings_s, P, guess, n_x = problem.module._crossings_s, problem.P, problem.guess, problem.n_x
    inputs_at = run.inputs_at

    def crossings_at(s, y):
        yl = y.tolist()
        x, z = yl[:n_x], y[n_x:]
        return np.asarray(crossings_s(s, x, inputs_at(s, x, z, wv, mode), wv, P, guess), dtype=float)

    return crossings_at


def _crossing(run: _Integration, wv: tuple, mode, dense, k: int) -> Callable:
    """The zero-crossing function of condition k along the dense output ``dense``."""
    crossings_at = _crossings_function(run, wv, mode)

    def g(s):
        return float(crossings_at(s, dense(s))[k])

    return g


def _locate(run: _Integration, wv: tuple, mode, dense, bracket: tuple) -> float:
    """The switching time inside ``bracket`` = (a, b, fired): the earliest zero of the changed
    conditions' crossing functions (Brent's method), or where the condition itself changes
    (bisection) for a crossing function that does not change sign there."""
    from scipy.optimize import brentq

    a, b, fired = bracket
    tol = EVENT_TIME_TOL * max(1.0, abs(b))
    best = b
    for k in fired:
        g = _crossing(run, wv, mode, dense, k)
        ga, gb = g(a), g(b)
        if np.isfinite(ga) and np.isfinite(gb) and (ga < 0.0) != (gb < 0.0) and ga != gb:
            best = min(best, brentq(g, a, b, xtol=tol))
            continue
        changed = _changed_conditions(run, wv, mode)
        lo, hi = a, b
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if k in changed(mid, dense(mid)) else (mid, hi)
        best = min(best, hi)
    return best


def _with_timed_crossings(run: _Integration, f: Callable, jac: Callable | None, wv: tuple, mode, t0: float):
    """``(f, jac, y0, atol)`` of the system extended by the zero-crossing functions that depend on
    time itself (their total derivative by a difference along the trajectory): the solver's error
    control then keeps each step short enough to follow them, so that no pair of crossings lies
    inside one step unseen (the states alone say nothing about sin(2 pi t))."""
    problem, timed, n = run.problem, run.timed, run.state.shape[0]
    crossings_s, P, guess, n_x, inputs_at = problem.module._crossings_s, problem.P, problem.guess, problem.n_x, \
        run.inputs_at
    tracked_s = problem.module._tracked_s if run.tracked else None

    def g(s, y):
        yl = y.tolist()
        x, z = yl[:n_x], y[n_x:]
        uu = inputs_at(s, x, z, wv, mode)
        values = [crossings_s(s, x, uu, wv, P, guess)[k] for k in timed] if timed else []
        if tracked_s is not None:           # noEvent relations on time: followed, never events
            values += list(tracked_s(s, x, uu, wv, P, guess))
        return np.array(values, dtype=float)

    def f_ext(s, y):
        dx = np.asarray(f(s, y[:n]), dtype=float)
        eps = TIMED_DIFFERENCE * max(1.0, abs(s))
        return np.concatenate([dx, (g(s + eps, y[:n] + eps * dx) - g(s, y[:n])) / eps])

    g0 = g(t0, run.state)

    def jac_ext(s, y):
        out = np.zeros((n + g0.size, n + g0.size))
        out[:n, :n] = jac(s, y[:n])
        return out

    atol = np.concatenate([np.broadcast_to(np.asarray(problem.atol, dtype=float), (n,)),
                           problem.options.rtol * np.maximum(np.abs(g0), 1.0)])
    return f_ext, (jac_ext if jac is not None else None), np.concatenate([run.state, g0]), atol


def _solve(run: _Integration, f: Callable, span: tuple, wv: tuple, mode) -> _Call:
    """One solver call over ``span`` from the run's state, step by step, to the first event."""
    import scipy.integrate

    options, problem, n = run.problem.options, run.problem, run.state.shape[0]
    kw = {"max_step": options.max_step} if options.max_step is not None else {}
    jac, y0, atol = _jacobian_function(run, wv, mode), run.state, problem.atol
    if run.timed or run.tracked:
        f, jac, y0, atol = _with_timed_crossings(run, f, jac, wv, mode, span[0])
    if jac is not None:
        kw["jac"] = jac
    method = getattr(scipy.integrate, options.method) if isinstance(options.method, str) else options.method
    changed, turns = None, None
    if problem.module.EVENTS:
        events_at = _events_function(run, wv)
        changed = _changed_conditions(run, wv, mode, events_at)
        turns = TurnWatch(events_at, changed)
    ts, ys, dense_outputs, status, fired = [span[0]], [y0], [], 0, ()
    crawl = _crawl_watch(problem)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        solver = method(f, span[0], y0, span[1], rtol=options.rtol, atol=atol, **kw)
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                raise SimulationError(f"the solver failed at t = {solver.t:.6g} s: {message}")
            dense = solver.dense_output()
            dense_outputs.append(dense)

            def state_at(s, dense=dense):
                return dense(s)[:n]

            bracket = None
            if changed is not None:
                y_new = state_at(solver.t)
                fired = changed(solver.t, y_new)
                # a condition changed over the step, or a pair of crossings inside it
                bracket = (solver.t_old, solver.t, fired) if fired else turns.check(state_at, solver.t_old,
                                                                                     solver.t, y_new)
            if bracket is not None:
                t_event = _locate(run, wv, mode, state_at, bracket)
                if t_event > ts[-1]:
                    if run.delays is not None:
                        run.delays.accept(solver.t_old, t_event, dense, n)
                    ts.append(t_event)
                    ys.append(dense(t_event))
                else:               # the switch at the step's start: the step is not taken
                    dense_outputs.pop()
                status, fired = 1, bracket[2]
                break
            if run.delays is not None:
                run.delays.accept(solver.t_old, solver.t, dense, n)
            ts.append(solver.t)
            ys.append(solver.y.copy())
            crawl(ts)
    from scipy.integrate import OdeSolution
    call = _Call(t=np.asarray(ts), y=np.stack(ys, axis=1), sol=OdeSolution(ts, dense_outputs) if dense_outputs
                 else None, status=status, fired=fired, nfev=int(solver.nfev), njev=int(getattr(solver, "njev", 0)))
    stats = run.stats
    stats["steps"] += max(len(call.t) - 1, 0)
    stats["rhs_evaluations"] += call.nfev
    stats["jacobian_evaluations"] += call.njev
    stats["segments"] += 1
    return call


def _crawl_watch(problem: ForwardProblem) -> Callable:
    """``crawl(ts)`` after each step (ts: the step ends so far): an error where the last
    CRAWL_STEPS steps advanced less than CRAWL_FRACTION of the run's span. A right-hand side that
    jumps where the solver is not told (a switch under noEvent() that flips back and forth at a
    sliding point) makes it take ever-repeated tiny steps: a run that would never end."""
    span = float(problem.t[-1] - problem.t[0])

    def crawl(ts: list) -> None:
        if len(ts) <= CRAWL_STEPS or ts[-1] - ts[-1 - CRAWL_STEPS] >= CRAWL_FRACTION * span:
            return
        raise SimulationError(crawl_message(ts[-1], ts[-1] - ts[-2], ts[-1] - ts[-1 - CRAWL_STEPS], span))

    return crawl



def _record(run: _Integration, sol, seg_t: float, slack: float = 0.0) -> None:
    """Keep the solution on the grid points the call covered, and its end state (finite);
    ``slack``: at a time event, the grid points that are its instant to rounding (a grid's
    0.7000000000000001 for the 21st tick of 1/30 s, 0.69999999999999996) hold the value before
    it, as the instant's own grid point does."""
    t, n_x, n = run.problem.t, run.problem.n_x, run.state.shape[0]
    end = sol.t[-1] + slack
    inside = (t > run.times[-1][-1]) & (t <= end) if run.times else (t >= seg_t) & (t <= end)
    grid = t[inside]
    if grid.size:
        # a call that took no step (an event at its start) holds its one state on its instant
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            run.times.append(grid)
            run.values.append(sol.sol(grid)[:n] if sol.sol is not None else
                              np.repeat(sol.y[:n, -1:], grid.size, axis=1))
    run.state = sol.y[:n, -1].copy()
    if not np.all(np.isfinite(run.state)):
        # where it happened: the first solver step with a non-finite state
        bad = np.nonzero(~np.all(np.isfinite(sol.y[:n_x]), axis=0))[0]
        k = int(bad[0]) if bad.size else len(sol.t) - 1
        since = f" (finite until t = {sol.t[k - 1]:.6g} s)" if k > 0 else ""
        raise SimulationError(f"the state became NaN or infinite at t = {sol.t[k]:.6g} s{since} "
                              f"({bad_states(run.problem.module, sol.y[:n_x, k])}): the model is not "
                              "defined there (a tighter rtol keeps the solver in its domain)")


def _past_event(run: _Integration, sol, f: Callable, wv: tuple, mode) -> float:
    """After an event at the end of ``sol``: count it (too many, or chattering, is an error) and
    step just past the surface with the dynamics that hold there (not the old branch's, which
    would leave an error of the step times the jump of the derivative); the time after the step."""
    problem, stats = run.problem, run.stats
    end = sol.t[-1]
    delta = EVENT_STEP * max(1.0, abs(end))
    state = run.state
    probe = state + delta * np.asarray(f(end, state, mode), dtype=float)
    after = _modes(run, end + delta, probe, wv)
    run.state = state + delta * np.asarray(f(end, state, after), dtype=float)
    if tuple(after) == tuple(mode):
        return end + delta                # the condition changed back within the step: no event
    stats["events"] += 1
    run.recent_events.append(end)
    if stats["events"] > problem.options.max_events:
        raise SimulationError(f"more than {problem.options.max_events} events: stopping at t = {end:.6g} s")
    run.recent_events = [e for e in run.recent_events if end - e < CHATTER_SPAN * max(1.0, abs(end))]
    if len(run.recent_events) > CHATTER_EVENTS:
        what = problem.module.EVENTS[sol.fired[0]] if sol.fired else "a switching condition"
        raise SimulationError(f"chattering at t = {end:.6g} s: the condition {what!r} switches "
                              "back and forth; smooth the model there or use noEvent()")
    return end + delta


def _on_grid(t: np.ndarray, times: list, values: list) -> np.ndarray:
    """The trajectory (n_states, len(t)) from the pieces the solver calls produced."""
    tt = np.concatenate(times)
    traj = np.concatenate(values, axis=1)
    # the solver may have produced a grid point twice at a boundary: keep the first
    _, first = np.unique(tt, return_index=True)
    tt, traj = tt[first], traj[:, first]
    if tt.shape != t.shape or not np.allclose(tt, t):
        traj = np.stack([np.interp(t, tt, row) for row in traj])
    return traj
