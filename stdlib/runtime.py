"""Run-time support for generated modules: parameters, broadcasting, Newton solves, forward solver.

Generated modules carry only the model (rhs, outputs, Jacobian, event functions); the loops live
here, once. ``simulate_forward`` integrates with scipy's ``solve_ivp`` between *events*: every
switching condition of the model is frozen while the solver integrates a smooth system, and the
solver stops exactly where the condition's zero-crossing function changes sign, flips that
condition and restarts, so that a switch never smears over a step.
"""
from __future__ import annotations

import math
import time as _time
from typing import Callable, Mapping

import numpy as np

from .result import Result, as_params


class SimulationError(RuntimeError):
    """A run that cannot go on: it says when, where and why (never a silent NaN)."""


# ============================================================================ parameters and shapes

def merge_parameters(defaults: Mapping[str, float], p: Mapping | None) -> dict:
    """Defaults overridden by ``p``; values may be scalars or 1-D arrays of one batch length."""
    merged = as_params(defaults, p)
    n_batch = None
    # only the values given need checking: the defaults are floats (PARAMETERS of a generated module)
    for name in (p or ()):
        value = merged[name]
        arr = np.asarray(value, dtype=float)
        if arr.ndim > 1:
            raise ValueError(f"parameter {name!r}: expected a scalar or an array (n_batch,), got shape {arr.shape}")
        if arr.ndim == 1:
            if n_batch is None:
                n_batch = arr.shape[0]
            elif arr.shape[0] != n_batch:
                raise ValueError(f"parameter {name!r} has {arr.shape[0]} values, others have {n_batch}")
            merged[name] = arr
        else:
            merged[name] = float(arr)
    return merged


def batch_size(P) -> int | None:
    for v in P:
        if isinstance(v, np.ndarray) and v.ndim >= 1:
            return v.shape[0]
    return None


def align_batch(P: tuple, trailing: int) -> tuple:
    """Reshape batch parameters (n_batch,) to broadcast with arrays (n_batch, n_times...)."""
    if trailing <= 1:
        return P
    shape_tail = (1,) * (trailing - 1)
    return tuple(v.reshape(v.shape[:1] + shape_tail) if isinstance(v, np.ndarray) and v.ndim == 1 else v
                 for v in P)


def known_values(module, w, n_times=None) -> tuple:
    """Known inputs as a tuple in KNOWN order (defaults: their start values)."""
    names = module.KNOWN
    if w is None:
        w = {}
    if not isinstance(w, Mapping):
        arr = np.asarray(w, dtype=float)
        if len(names) and arr.shape[0] != len(names):
            raise ValueError(f"w: expected {len(names)} known inputs {names}, got {arr.shape[0]}")
        return tuple(arr[k] for k in range(len(names)))
    unknown = [k for k in w if k not in names]
    if unknown:
        from difflib import get_close_matches
        hint = get_close_matches(unknown[0], list(names), n=1)
        more = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise KeyError(f"{unknown[0]!r} is not a known input of {module.MODEL}{more}; known inputs: {names}")
    return tuple(np.asarray(w[n], dtype=float) if n in w else module.KNOWN_START[k] for k, n in enumerate(names))


def prepare_call(module, x, u, w, p):
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float) if u is not None else np.asarray(module.INPUT_START, dtype=float)
    wt = known_values(module, w)
    P = module.parameters(p)
    P = align_batch(P, x.ndim - 1)
    return x, u, wt, P


def stack(items) -> np.ndarray:
    arrays = [np.asarray(a, dtype=float) for a in items]
    if all(a.ndim == 0 for a in arrays):
        return np.array([float(a) for a in arrays])
    return np.stack(np.broadcast_arrays(*arrays))


def stack2(rows) -> np.ndarray:
    """A matrix (n, m, ...) from rows of entries that broadcast together."""
    if not rows:
        return np.zeros((0, 0))
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for r in rows for e in r])
    return np.stack(arrays).reshape((len(rows), len(rows[0])) + arrays[0].shape)


def rpow(base: float, exp: float) -> float:
    """``base ** exp`` for real numbers: NaN (not complex) for a negative base, as NumPy does."""
    if base < 0.0:
        return math.nan
    return base ** exp


def power(base, exp):
    """``base ** exp`` for an exponent of parameters: ``exp(e log b)`` when e is one non-integer
    number (a third faster than NumPy's pow, the same values to rounding, NaN for b < 0 as pow),
    pow itself for an integer exponent (defined for b < 0) or a batch of exponents."""
    if np.ndim(exp) == 0 and np.size(base) > 64:   # (for a few points pow's call is cheaper)
        e = float(exp)
        if math.isfinite(e) and e % 1.0 != 0.0:
            return np.exp(e * np.log(base))
    return base ** exp


def sqrt(x: float) -> float:
    return math.sqrt(x) if x >= 0.0 else math.nan


#: relative step of the forward differences of :func:`numeric_jacobian`
DIFFERENCE_STEP = 1e-7


def numeric_jacobian(f: Callable, x) -> np.ndarray:
    """∂f/∂x by forward differences, ``f(x)`` the right-hand side at the other arguments held
    (used only for models whose blocks stay implicit)."""
    x = np.asarray(x, dtype=float)
    f0 = f(x)
    n = x.shape[0]
    jac = np.empty((f0.shape[0], n) + f0.shape[1:])
    for j in range(n):
        h = DIFFERENCE_STEP * np.maximum(1.0, np.abs(x[j]))
        xp = np.array(x, dtype=float, copy=True)
        xp[j] = xp[j] + h
        jac[:, j] = (f(xp) - f0) / h
    return jac


# ============================================================================ Newton solves

def newton(fn: Callable, start, guess: dict | None, t, label: str, tol: float = 1e-10, maxiter: int = 50):
    """Vectorised damped Newton: ``fn(*tears) -> (residuals, jacobian)``; returns the tears.

    ``start``: the block's start values (the unknowns' start attributes). ``guess``: the warm
    starts of one simulation call (``label`` -> the last solution of that block), or None: the
    last solution is the guess when the next call has the same shape (the previous time point,
    or the previous iterate of a trajectory), and it is stored back into ``guess``. Converged
    when every step is below ``tol`` relative to the unknown's size; otherwise a
    ``SimulationError`` names the block, the time and the residual.
    """
    start = [np.asarray(g, dtype=float) for g in start]
    # the shape of the problem from the residual at the start guess; the last solution is the
    # better guess when it has that shape (the previous time point or trajectory iterate)
    res, jac = fn(*start)
    shape = np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res])[0].shape
    last = guess.get(label) if guess is not None else None
    if last is not None and all(np.shape(v) == shape for v in last):
        z = [np.array(v, dtype=float) for v in last]
        res, jac = fn(*z)
    else:
        z = [np.broadcast_to(v, shape).astype(float) for v in start]
    n = len(z)

    def residual_size(res):
        return np.max(np.abs(np.stack(np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res]))), axis=0)

    for it in range(maxiter):
        # res, jac: at z (the evaluation at the accepted trial point of the previous iteration)
        res = np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res])
        if n == 1:
            d = np.asarray(jac[0][0], dtype=float)
            with np.errstate(all="ignore"):
                step = [np.broadcast_to(-res[0] / d, shape)]
        else:
            J = np.empty((n, n) + shape)
            for i in range(n):
                for j in range(n):
                    J[i, j] = jac[i][j]
            R = np.stack(res)
            sol = solve_small(J, -R[:, None])[:, 0]
            if not np.all(np.isfinite(sol)) and np.all(np.isfinite(J)) and np.all(np.isfinite(R)):
                raise SimulationError(f"the Newton solve of {label} is singular at t = {_fmt_t(t)}")
            step = [sol[k] for k in range(n)]
        # damping: halve the step where it makes the residual worse or undefined
        before = residual_size(res)
        factor = np.ones(shape)
        for _ in range(6):
            trial = [zi + factor * si for zi, si in zip(z, step)]
            with np.errstate(all="ignore"):
                res, jac = fn(*trial)
                after = residual_size(res)
            bad = ~np.isfinite(after) | (after > before * (1 + 1e-12)) & (after > tol)
            if not np.any(bad):
                break
            factor = np.where(bad, 0.5 * factor, factor)
        z = trial
        size = max(float(np.max(np.abs(factor * si) / (1.0 + np.abs(zi)))) if np.size(si) else 0.0
                   for si, zi in zip(step, z))
        if not np.isfinite(size):
            break
        if size < tol:
            if guess is not None:
                guess[label] = tuple(z)
            return z
    res, _ = fn(*z)
    worst = max(float(np.nanmax(np.abs(np.asarray(r, dtype=float)))) if np.size(r) else 0.0 for r in res)
    raise SimulationError(f"the Newton solve of {label} does not converge at t = {_fmt_t(t)} "
                          f"(residual {worst:.3g} after {maxiter} iterations)")


def _fmt_t(t) -> str:
    arr = np.atleast_1d(np.asarray(t, dtype=float))
    if arr.size == 1:
        return f"{arr[0]:.6g} s"
    return f"{arr.min():.6g}..{arr.max():.6g} s"


# ============================================================================ signals

class _Signal:
    """A tabulated signal on the grid ``t``: linear between samples, or held (zero-order)."""

    def __init__(self, t: np.ndarray, values, hold: bool):
        self.t = t
        arr = np.asarray(values, dtype=float)
        self.const = arr.ndim == 0
        self.values = arr
        self.hold = hold

    def __call__(self, s: float):
        if self.const:
            return float(self.values)
        if self.hold:
            k = int(np.searchsorted(self.t, s, side="right")) - 1
            return float(self.values[min(max(k, 0), len(self.values) - 1)])
        return float(np.interp(s, self.t, self.values))

    def on(self, grid: np.ndarray) -> np.ndarray:
        if self.const:
            return np.full(grid.shape, float(self.values))
        if self.hold:
            k = np.clip(np.searchsorted(self.t, grid, side="right") - 1, 0, len(self.values) - 1)
            return self.values[k]
        return np.interp(grid, self.t, self.values)

    def breakpoints(self) -> np.ndarray:
        if self.const or not self.hold:
            return np.empty(0)
        change = np.nonzero(np.diff(self.values) != 0)[0] + 1
        return self.t[change]


def _known_signals(module, t, w):
    names = module.KNOWN
    if w is None:
        w = {}
    values = known_values(module, w)
    out = []
    for name, v in zip(names, values):
        arr = np.asarray(v, dtype=float)
        if arr.ndim == 1 and arr.shape[0] != len(t):
            raise ValueError(f"known input {name!r}: {arr.shape[0]} values for {len(t)} time points")
        out.append(_Signal(t, arr, hold=name in module.DISCRETE))
    return out


# ============================================================================ forward simulation

def simulate_forward(module, t, u, p=None, x0=None, w=None, method="LSODA", rtol=1e-6, atol=None,
                     max_step=None, max_events=100000, progress=None) -> Result:
    """Integrate a generated forward module over the grid ``t`` (see the module docstring)."""
    from scipy.integrate import solve_ivp

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not (t[1:] > t[:-1]).all():
        raise ValueError("t must be a strictly increasing 1-D array of at least two times")
    P = module.parameters(p)
    n_batch = batch_size(P)
    if n_batch is not None:
        runs = []
        for k in range(n_batch):
            pk = {name: (float(np.asarray(v)[k]) if np.ndim(v) == 1 else v)
                  for name, v in _as_dict(module, p).items()}
            x0k = None if x0 is None else np.asarray(x0, dtype=float)[:, k] if np.ndim(x0) == 2 else x0
            runs.append(simulate_forward(module, t, u, pk, x0k, w, method, rtol, atol, max_step, max_events,
                                         progress))
        return _stack_results(runs)
    if isinstance(method, str) and (method == "compiled" or method.startswith("compiled:")):
        from . import fastode            # the numba-compiled integrator (falls back here without numba)
        return fastode.simulate(module, t, u, p=p, x0=x0, w=w, method=method, rtol=rtol, atol=atol,
                                max_step=max_step, max_events=max_events, progress=progress)
    started = _time.perf_counter()
    guess: dict = {}                 # the Newton warm starts of this run
    n_x = len(module.STATES)
    n_u = len(module.INPUTS)
    n_y = len(module.OUTPUTS)
    x_init = np.asarray(module.initial_state(p) if x0 is None else x0, dtype=float).reshape(n_x)
    signals = _known_signals(module, t, w)

    # the input: a tabulated array, a callable u(t, x, y), or a driver with states
    driver = None
    if hasattr(u, "bind"):
        driver = u.bind(module)
        n_z = int(driver.n_states)
        z_init = np.asarray(driver.initial_state(), dtype=float).reshape(n_z)
        u_of = None
    elif callable(u):
        n_z, z_init = 0, np.empty(0)
        u_of = None
    else:
        n_z, z_init = 0, np.empty(0)
        # a model without inputs takes u=None (or an empty array)
        ua = np.zeros((0, len(t))) if n_u == 0 and (u is None or np.size(u) == 0) else np.asarray(u, dtype=float)
        if ua.ndim == 1 and n_u == 1:
            ua = ua[None, :]
        if ua.ndim == 0 or (ua.ndim == 1 and ua.shape[0] == n_u):
            ua = np.broadcast_to(np.reshape(ua, (n_u, 1)), (n_u, len(t)))
        if ua.shape != (n_u, len(t)):
            raise ValueError(f"u must have shape ({n_u}, {len(t)}) for the inputs {module.INPUTS}, got {ua.shape}")
        u_sig = [_Signal(t, ua[k], hold=False) for k in range(n_u)]
        u_of = lambda s: [sig(s) for sig in u_sig]  # noqa: E731

    def w_at(s):
        return tuple(sig(s) for sig in signals)

    rhs_s = module._rhs_s
    outputs_s = module._outputs_s
    crossings_s = module._crossings_s
    u_start = tuple(float(v) for v in module.INPUT_START)

    def inputs_at(s, x, z, wv, mode):
        if u_of is not None:
            return u_of(s)
        y = outputs_s(s, x, u_start, wv, P, mode, guess)
        if driver is not None:
            return np.asarray(driver.control(s, z, y), dtype=float).reshape(n_u).tolist()
        return np.asarray(u(s, np.asarray(x), y), dtype=float).reshape(n_u).tolist()

    # segment boundaries: changes of held known inputs and the driver's reference kinks
    cuts = [t[0], t[-1]]
    for sig in signals:
        cuts.extend(sig.breakpoints())
    if driver is not None and hasattr(driver, "breakpoints"):
        cuts.extend(np.asarray(driver.breakpoints(), dtype=float))
    cuts = np.unique(np.clip(np.asarray(cuts, dtype=float), t[0], t[-1]))

    state = np.concatenate([x_init, z_init])
    times, values = [], []
    stats = {"steps": 0, "rhs_evaluations": 0, "jacobian_evaluations": 0, "events": 0, "segments": 0}
    if atol is None:
        nominal = np.concatenate([np.asarray(getattr(module, "NOMINAL", np.ones(n_x)), dtype=float),
                                  np.ones(n_z)])
        atol_v = rtol * np.maximum(np.maximum(np.abs(state), nominal), 1e-12) * 1e-2
    else:
        atol_v = atol
    n_events = len(module.EVENTS)
    recent_events: list[float] = []

    for a, b in zip(cuts[:-1], cuts[1:]):
        seg_t = a
        wv = w_at(0.5 * (a + b))      # held inputs are constant inside a segment
        while seg_t < b:
            x_now, z_now = state[:n_x], state[n_x:]
            mode = None
            if n_events:
                u_now = inputs_at(seg_t, x_now.tolist(), z_now, wv, None)
                mode = module._modes(seg_t, x_now, np.asarray(u_now), wv, P, guess)

            def f(s, y, mode=mode):
                yl = y.tolist()
                x, z = yl[:n_x], y[n_x:]
                uu = inputs_at(s, x, z, wv, mode)
                dx = rhs_s(s, x, uu, wv, P, mode, guess)
                if mode is not None and not np.isfinite(dx).all():
                    # a trial point beyond a switching surface, outside the frozen branch's domain:
                    # evaluate the branch that holds there (the event logic stops at the surface)
                    dx = rhs_s(s, x, uu, wv, P, None, guess)
                if n_z:
                    yy = outputs_s(s, x, uu, wv, P, mode, guess)
                    return np.concatenate([dx, np.asarray(driver.state_derivative(s, z, yy), dtype=float)])
                return dx

            jac = None
            if method in ("LSODA", "BDF", "Radau") and n_z == 0 and u_of is not None:
                def jac(s, y, mode=mode):
                    uu = np.asarray(u_of(s))
                    J = module._jacobian(s, y, uu, wv, P, mode, guess)
                    if not np.isfinite(J).all():
                        # e.g. 0 * (negative)**0.8 in a branch that contributes nothing: the analytic
                        # form is not evaluable there, forward differences are
                        J = numeric_jacobian(lambda xx: module._rhs(s, xx, uu, wv, P, mode, guess), y)
                    return J

            events = []
            cache = {"key": None, "value": None}

            def crossings(s, y):
                key = (s, y.tobytes())
                if cache["key"] != key:
                    yl = y.tolist()
                    x, z = yl[:n_x], y[n_x:]
                    cache["value"] = crossings_s(s, x, inputs_at(s, x, z, wv, mode), wv, P, guess)
                    cache["key"] = key
                return cache["value"]

            for k in range(n_events):
                def ev(s, y, k=k):
                    return float(crossings(s, y)[k])
                ev.terminal = True
                events.append(ev)
            kw = {"max_step": max_step} if max_step is not None else {}
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                sol = solve_ivp(f, (seg_t, b), state, method=method, rtol=rtol, atol=atol_v, jac=jac,
                                events=events or None, dense_output=True, **kw)
            if sol.status < 0:
                raise SimulationError(f"the solver failed at t = {sol.t[-1]:.6g} s: {sol.message}")
            stats["steps"] += max(len(sol.t) - 1, 0)
            stats["rhs_evaluations"] += int(sol.nfev)
            stats["jacobian_evaluations"] += int(sol.njev)
            stats["segments"] += 1
            end = sol.t[-1]
            inside = (t >= seg_t) & (t <= end) if not times else (t > times[-1][-1]) & (t <= end)
            if not times:
                inside = (t >= seg_t) & (t <= end)
            grid = t[inside]
            if grid.size:
                with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                    times.append(grid)
                    values.append(sol.sol(grid))
            state = sol.y[:, -1].copy()
            if not np.all(np.isfinite(state)):
                # where it happened: the first solver step with a non-finite state
                bad = np.nonzero(~np.all(np.isfinite(sol.y[:n_x]), axis=0))[0]
                k = int(bad[0]) if bad.size else len(sol.t) - 1
                since = f" (finite until t = {sol.t[k - 1]:.6g} s)" if k > 0 else ""
                raise SimulationError(f"the state became NaN or infinite at t = {sol.t[k]:.6g} s{since} "
                                      f"({_bad_states(module, sol.y[:n_x, k])}): the model is not "
                                      "defined there (a tighter rtol keeps the solver in its domain)")
            if sol.status == 1:            # an event: step just past it and continue with the new modes
                stats["events"] += 1
                recent_events.append(end)
                if stats["events"] > max_events:
                    raise SimulationError(f"more than {max_events} events: stopping at t = {end:.6g} s")
                recent_events = [e for e in recent_events if end - e < 1e-6 * max(1.0, abs(end))]
                if len(recent_events) > 50:
                    fired = [k for k in range(n_events) if len(sol.t_events[k])]
                    what = module.EVENTS[fired[0]] if fired else "a switching condition"
                    raise SimulationError(f"chattering at t = {end:.6g} s: the condition {what!r} switches "
                                          "back and forth; smooth the model there or use noEvent()")
                delta = 1e-9 * max(1.0, abs(end))
                # step just past the surface with the dynamics that hold there (not the old branch's,
                # which would leave an error of delta times the jump of the derivative)
                probe = state + delta * np.asarray(f(end, state, mode), dtype=float)
                u_after = inputs_at(end + delta, probe[:n_x].tolist(), probe[n_x:], wv, None)
                after = module._modes(end + delta, probe[:n_x], np.asarray(u_after), wv, P, guess)
                state = state + delta * np.asarray(f(end, state, after), dtype=float)
                seg_t = end + delta
            else:
                seg_t = b
            if progress is not None:
                progress(seg_t)
    tt = np.concatenate(times)
    traj = np.concatenate(values, axis=1)
    # the solver may have produced a grid point twice at a boundary: keep the first
    _, first = np.unique(tt, return_index=True)
    tt, traj = tt[first], traj[:, first]
    if tt.shape != t.shape or not np.allclose(tt, t):
        traj = np.stack([np.interp(t, tt, row) for row in traj])
    x = traj[:n_x]
    z = traj[n_x:]
    W = tuple(sig.on(t) for sig in signals)
    if u_of is not None:
        U = np.array(ua, dtype=float)          # (n_u, len(t)), as checked above
    else:
        y_grid = module._outputs(t, x, np.asarray(module.INPUT_START, dtype=float)[:, None], W, P, None,
                                 guess)[:n_y]
        if driver is not None:
            U = np.asarray(driver.control(t, z, y_grid), dtype=float).reshape(n_u, len(t))
        else:
            U = np.stack([np.asarray(u(s, x[:, k], y_grid[:, k]), dtype=float).reshape(n_u)
                          for k, s in enumerate(t)], axis=1)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        Y = module._outputs(t, x, U, W, P, None, guess)
    stats["wall_time"] = _time.perf_counter() - started
    result = Result(t=t, x=x, u=U, y=Y, states=module.STATES, inputs=module.INPUTS,
                    outputs=module.OUTPUTS + module.EXTRA_OUTPUTS,
                    w={n: W[k] for k, n in enumerate(module.KNOWN)}, stats=stats, mode="forward",
                    model=module.MODEL)
    result.algebraic = LazyVariables(module.ALGEBRAIC, lambda: module._algebraic(t, x, U, W, P, None, guess))
    return result


class LazyVariables(Mapping):
    """Name → trajectory of the algebraic variables, computed on first access (most runs never
    look at them: a sweep wants the fuel, not the crankshaft torque)."""

    def __init__(self, names, compute):
        self._names = tuple(names)
        self._compute = compute
        self._values = None

    def _load(self):
        if self._values is None:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                arr = self._compute()
            self._values = {} if arr is None else {n: np.asarray(arr[k]) for k, n in enumerate(self._names)}
        return self._values

    def __getitem__(self, name):
        return self._load()[name]

    def __contains__(self, name):
        return name in self._names

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


def _bad_states(module, x) -> str:
    bad = [n for n, v in zip(module.STATES, x) if not np.isfinite(v)]
    return "non-finite: " + ", ".join(bad) if bad else "the states were finite just before"


def _as_dict(module, p):
    return dict(p or {})


def _stack_results(runs: list[Result]) -> Result:
    first = runs[0]
    res = Result(t=first.t, x=np.stack([r.x for r in runs], axis=1), u=np.stack([r.u for r in runs], axis=1),
                 y=np.stack([r.y for r in runs], axis=1), states=first.states, inputs=first.inputs,
                 outputs=first.outputs, w=first.w, mode=first.mode, model=first.model,
                 stats={"runs": len(runs), "steps": sum(r.stats.get("steps", 0) for r in runs),
                        "rhs_evaluations": sum(r.stats.get("rhs_evaluations", 0) for r in runs),
                        "wall_time": sum(r.stats.get("wall_time", 0.0) for r in runs)})
    return res


# ============================================================================ inverse simulation

def _lead_broadcast(a: np.ndarray, lead: int, shape: tuple) -> np.ndarray:
    """Broadcast ``a`` of shape (lead dims..., trailing...) to (lead dims...) + ``shape``."""
    tail = a.shape[lead:]
    a = a.reshape(a.shape[:lead] + (1,) * (len(shape) - len(tail)) + tail)
    return np.broadcast_to(a, a.shape[:lead] + tuple(shape))


def solve_decoupling(beta: np.ndarray, rhs: np.ndarray, t=None) -> np.ndarray:
    """u = β⁻¹ (y⁽ʳ⁾ − α) at every point: β (q, q, ...), rhs (q, ...); singular β is an error."""
    beta = np.asarray(beta, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    q = rhs.shape[0]
    if beta.shape[2:] != rhs.shape[1:]:
        shape = np.broadcast_shapes(beta.shape[2:], rhs.shape[1:])
        beta = _lead_broadcast(beta, 2, shape)
        rhs = _lead_broadcast(rhs, 1, shape)
    det = beta[0, 0] if q == 1 else np.linalg.det(np.moveaxis(beta, (0, 1), (-2, -1)))
    if np.ndim(t) == 1 and det.ndim >= 1 and det.shape[-1] == np.shape(t)[0] and det.shape[-1] > 1:
        # beta changing sign between two time points vanishes in between: (3.9) has no solution there
        flipped = det[..., 1:] * det[..., :-1] < 0
        if flipped.any():
            flips = np.nonzero(np.any(flipped, axis=tuple(range(det.ndim - 1))))[0]
            times = ", ".join(f"{0.5 * (t[k] + t[k + 1]):.6g}" for k in flips[:3])
            more = f" and {flips.size - 3} more" if flips.size > 3 else ""
            raise SimulationError(f"the decoupling matrix beta changes sign (so it is singular) near t = {times} s"
                                  f"{more}: the relative degree is not defined there and eq. (3.9) has no solution")
    if q == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            u = rhs / beta[0]
    else:
        b = np.moveaxis(beta, (0, 1), (-2, -1))
        r = np.moveaxis(rhs, 0, -1)[..., None]
        try:
            u = np.moveaxis(np.linalg.solve(b, r)[..., 0], -1, 0)
        except np.linalg.LinAlgError:
            u = np.full(rhs.shape, np.nan)
            det = np.linalg.det(b)
            ok = np.abs(det) > 0
            u_ok = np.linalg.solve(b[ok], r[ok])[..., 0]
            u = np.moveaxis(u, 0, -1)
            u[ok] = u_ok
            u = np.moveaxis(u, -1, 0)
    return u


def solve_small(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B for many small systems at once: A (n, n, ...), B (n, k, ...), matrix axes
    first and the points last (how the generated code lays them out). Gaussian elimination with
    partial pivoting written over the points: for the few unknowns of ψ⁻¹ and (3.9) on a whole
    grid, several times faster than ``np.linalg.solve``'s per-matrix LAPACK calls. A singular
    system gives inf/NaN at its points (the caller reports them)."""
    n, k = A.shape[0], B.shape[1]
    shape = np.broadcast_shapes(A.shape[2:], B.shape[2:])
    M = np.array(np.broadcast_to(A, (n, n) + shape), dtype=float).reshape(n, n, -1)
    R = np.array(np.broadcast_to(B, (n, k) + shape), dtype=float).reshape(n, k, -1)
    with np.errstate(all="ignore"):
        if n == 1:
            return (R / M[0, 0]).reshape((1, k) + shape)
        for j in range(n - 1):
            # partial pivoting by comparisons over the points (an argmax across the small axis
            # and fancy-indexed swaps cost more than the elimination itself)
            best = np.abs(M[j, j])
            piv = np.full(best.shape, j)
            for i in range(j + 1, n):
                cand = np.abs(M[i, j])
                better = cand > best
                piv = np.where(better, i, piv)
                best = np.where(better, cand, best)
            for i in range(j + 1, n):
                sel = piv == i
                if sel.any():
                    for T in (M, R):
                        Ti = np.where(sel, T[j], T[i])
                        T[j] = np.where(sel, T[i], T[j])
                        T[i] = Ti
            inv = 1.0 / M[j, j]
            for i in range(j + 1, n):
                f = M[i, j] * inv
                M[i, j + 1:] -= f * M[j, j + 1:]
                R[i] -= f * R[j]
        X = np.empty_like(R)
        for i in range(n - 1, -1, -1):
            acc = R[i].copy()
            for j in range(i + 1, n):
                acc -= M[i, j] * X[j]
            X[i] = acc / M[i, i]
    return X.reshape((n, k) + shape)


def _matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for matrices (r, m, ...) and (m, c, ...) over the trailing point axes."""
    return np.einsum("ij...,jk...->ik...", A, B)


def zero_dynamics_jacobian(Jpsi, Phi_x, Phi_u, F_x, F_u, rho: int) -> np.ndarray:
    """∂s/∂η = F_x dx/dη + F_u du/dη with Jψ dx/dη = [0; I] and Φ_u du/dη = −Φ_x dx/dη (implicit
    differentiation of ψ⁻¹ and of (3.9)); arrays (rows, cols, ...), result (d, d, ...)."""
    mats = [np.asarray(m, dtype=float) for m in (Jpsi, Phi_x, Phi_u, F_x, F_u)]
    shape = np.broadcast_shapes(*(m.shape[2:] for m in mats))
    Jpsi, Phi_x, Phi_u, F_x, F_u = [_lead_broadcast(m, 2, shape) for m in mats]
    n = Jpsi.shape[0]
    d = n - rho
    E = np.zeros((n, d) + (1,) * len(shape))
    E[rho:, :, ...] = np.eye(d).reshape((d, d) + (1,) * len(shape))
    with np.errstate(all="ignore"):
        dx = solve_small(Jpsi, E)
        du = -solve_small(Phi_u, _matmul(Phi_x, dx))
        return _matmul(F_x, dx) + _matmul(F_u, du)


def _outputs_tuple(module, Y) -> tuple:
    if not isinstance(Y, Mapping):
        raise TypeError("Y must be a dict: output name -> array (r+1, len(t)) of y, y', ..., y^(r)")
    unknown = [k for k in Y if k not in module.OUTPUTS]
    if unknown:
        raise KeyError(f"{unknown[0]!r} is not a prescribed output of {module.MODEL}; "
                       f"prescribed outputs: {module.OUTPUTS}")
    out = []
    for name, r in zip(module.OUTPUTS, module.RELATIVE_DEGREE):
        if name not in Y:
            raise KeyError(f"Y has no trajectory for the prescribed output {name!r}")
        arr = np.asarray(Y[name], dtype=float)
        if arr.ndim == 1:
            arr = arr[None]
        if arr.shape[0] < r + 1:
            raise ValueError(f"output {name!r} has relative degree {r}: Y[{name!r}] needs {r + 1} rows "
                             f"(y and its derivatives up to order {r}), got {arr.shape[0]}")
        out.append(arr[:r + 1])
    return tuple(out)


def prepare_inverse_call(module, Y, eta, w, p, t):
    Yt = _outputs_tuple(module, Y)
    trailing = Yt[0].ndim - 1
    P = align_batch(module.parameters(p), trailing)
    if eta is None:
        eta = np.asarray(module.ETA_OPERATING_POINT, dtype=float).reshape((len(module.ETA),) + (1,) * trailing)
    else:
        eta = np.asarray(eta, dtype=float)
    wt = known_values(module, w)
    return Yt, eta, wt, P, (0.0 if t is None else np.asarray(t, dtype=float))


def _first_bad_times(t: np.ndarray, arr: np.ndarray, k: int = 3) -> str:
    bad = ~np.isfinite(arr)
    while bad.ndim > 1:
        bad = bad.any(axis=0)
    idx = np.nonzero(bad)[0]
    shown = ", ".join(f"{t[i]:.6g}" for i in idx[:k])
    more = f" and {len(idx) - k} more points" if len(idx) > k else ""
    return f"t = {shown} s{more}"


def _quasi_static_start(module, t, Yt, W, P, e0, n_batch, guess):
    """η(t0) on the slow manifold, s(η, Y(t0)) = 0, when Newton finds it (else the given guess):
    a stable, stiff zero dynamics then starts without an artificial transient."""
    from .zerodynamics import newton_converged
    Y0 = tuple(arr[..., :1] for arr in Yt)
    W0 = tuple(v[..., :1] if np.ndim(v) else v for v in W)
    eta = e0.copy() if n_batch is not None else e0[:, 0].copy()
    eta = eta[..., None]
    previous = None
    for _ in range(30):
        with np.errstate(all="ignore"):
            x = module._states(t[:1], Y0, eta, W0, P, guess)
            u = module._inputs(t[:1], Y0, x, W0, P, guess)
            s = np.asarray(module._zero_dynamics(t[:1], Y0, x, u, W0, P), dtype=float)
            J = np.asarray(module._zd_jacobian(t[:1], Y0, x, u, W0, P), dtype=float)
        if not (np.all(np.isfinite(s)) and np.all(np.isfinite(J))):
            return e0
        Jm = np.moveaxis(J, (0, 1), (-2, -1))
        try:
            step = -np.moveaxis(np.linalg.solve(Jm, np.moveaxis(s, 0, -1)[..., None])[..., 0], -1, 0)
        except np.linalg.LinAlgError:
            return e0
        eta = eta + step
        size = float(np.max(np.abs(step) / (1.0 + np.abs(eta))))
        if newton_converged(size, previous, 1e-12):
            out = eta[..., 0]
            return out if n_batch is not None else out[:, None]
        previous = size
    return e0


def _one_set(P: tuple) -> tuple:
    """A batch of one parameter set (a sweep's chunk of one: arrays of one value) as scalars."""
    return tuple(float(v.reshape(-1)[0]) if isinstance(v, np.ndarray) else v for v in P)


def simulate_inverse(module, t, Y, p=None, eta0=None, w=None, method=None, tol=1e-9, iterations=None,
                     max_iterations=50, keep_iterates=False) -> Result:
    """Inverse dynamic simulation over the grid ``t`` (the generated-code contract; thesis section 3.3)."""
    from . import zerodynamics as zd

    started = _time.perf_counter()
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not (t[1:] > t[:-1]).all():
        raise ValueError("t must be a strictly increasing 1-D array of at least two times")
    Yt = _outputs_tuple(module, Y)
    for name, arr in zip(module.OUTPUTS, Yt):
        if arr.shape[-1] != len(t):
            raise ValueError(f"Y[{name!r}] has {arr.shape[-1]} samples for {len(t)} time points")
    P0 = module.parameters(p)
    n_batch = batch_size(P0)
    P = align_batch(P0, 2) if n_batch is not None else P0
    W = tuple(np.broadcast_to(v, t.shape) if np.ndim(v) else v for v in known_values(module, w))
    d = len(module.ETA)
    stats: dict = {"wall_time": 0.0}
    eta = None
    guess: dict = {}                 # the Newton warm starts of this run

    def evaluate(eta_arr):
        x = module._states(t, Yt, eta_arr, W, P, guess)
        u = module._inputs(t, Yt, x, W, P, guess)
        return x, u

    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if d == 0:
            compiled = None
            if (n_batch is None or n_batch == 1) and method != "numpy":
                from . import fastode
                P1 = P0 if n_batch is None else _one_set(P0)
                compiled = fastode.algebraic_inverse(module, t, Yt, W, P1, force=method == "compiled")
            if compiled is not None:
                x, alpha, beta = compiled
                y_r = np.stack([arr[-1] for arr in Yt])
                u = solve_decoupling(beta, y_r - alpha, t)
                if n_batch == 1:              # the batch axis back: (rows, 1, n_times)
                    x, u = x[:, None], u[:, None]
                stats.update(method="algebraic (no zero dynamics): one compiled loop (numba)", steps=1)
            else:
                x, u = evaluate(())
                stats.update(method="algebraic (no zero dynamics): one vectorised pass", steps=1)
        else:
            B = n_batch or 1
            if eta0 is None:
                e0 = np.asarray(module.ETA_OPERATING_POINT, dtype=float)[:, None] * np.ones((1, B))
            else:
                e0 = np.asarray(eta0, dtype=float).reshape(d, -1) * np.ones((1, B))

            def shaped(eta_arr):          # (d, B, N) -> the shape the module functions take
                return eta_arr if n_batch is not None else eta_arr[:, 0, :]

            def unshaped(a):
                a = np.asarray(a, dtype=float)
                return a if n_batch is not None else a[..., None, :]

            def s_fn(eta_arr):
                e = shaped(eta_arr)
                x, u = evaluate(e)
                return unshaped(module._zero_dynamics(t, Yt, x, u, W, P))

            cls = module.ZD_CLASS
            quasi_static = eta0 is None and cls == "stable" and not module.ZD_LINEAR
            causal = not (module.ZD_LINEAR or cls == "unstable" or method == "picard")
            # where a discrete known input (the gear) changes, s(eta, Y) jumps: BDF2 restarts there
            restarts = set()
            for name, v in zip(module.KNOWN, W):
                if name in module.DISCRETE and np.ndim(v) == 1:
                    restarts.update((np.nonzero(np.diff(v) != 0)[0] + 1).tolist())
            compiled = None
            if causal and method in (None, "bdf2", "compiled") and (n_batch is None or n_batch == 1):
                from . import fastode
                P1 = P0 if n_batch is None else _one_set(P0)
                compiled = fastode.zero_dynamics_inverse(
                    module, t, Yt, W, P1, e0[:, 0], quasi_static, zd._bdf2_coefficients(t, sorted(restarts)),
                    tol, max_iterations, force=method == "compiled")
            if compiled is not None:
                eta, x, u, info = compiled
                if n_batch == 1:              # the batch axis back: (rows, 1, n_times)
                    eta, x, u = eta[:, None], x[:, None], u[:, None]
                stats.update(info)
            else:
                if quasi_static:
                    e0 = _quasi_static_start(module, t, Yt, W, P, e0, n_batch, guess)
                if not causal:
                    eta_op = np.asarray(module.ETA_OPERATING_POINT, dtype=float)
                    eta_arr, info = zd.picard(s_fn, t, eta_op, np.asarray(module.ZD_MATRIX, dtype=float),
                                              eta0=None if eta0 is None else e0, iterations=iterations, tol=tol,
                                              max_iter=max_iterations, linear=bool(module.ZD_LINEAR),
                                              keep_iterates=keep_iterates)
                elif method in (None, "bdf2", "numpy", "compiled"):
                    def s_and_jac(eta_arr):
                        e = shaped(eta_arr)
                        x, u = evaluate(e)
                        s = module._zero_dynamics(t, Yt, x, u, W, P)
                        J = module._zd_jacobian(t, Yt, x, u, W, P)
                        J = np.asarray(J, dtype=float)
                        if J.ndim == 2:               # constant in time (e.g. eta' = 1): give it the time axis
                            J = J[:, :, None, None] if n_batch is not None else J[:, :, None]
                        return unshaped(s), (J if n_batch is not None else J[:, :, None, :])
                    eta_arr, info = zd.causal_bdf2(s_and_jac, t, e0, tol=tol, max_iter=max_iterations,
                                                   restarts=sorted(restarts))
                else:
                    def s_at(tau, y, b):
                        Yi = tuple(np.array([np.interp(tau, t, row) for row in arr.reshape(arr.shape[0], -1, len(t))[:, b if n_batch else 0]]) for arr in Yt)
                        Wi = tuple(np.interp(tau, t, v) if np.ndim(v) else v for v in W)
                        Pi = tuple(v.reshape(-1)[b] if isinstance(v, np.ndarray) else v for v in P)
                        xi = module._states(tau, Yi, y, Wi, Pi, guess)
                        ui = module._inputs(tau, Yi, xi, Wi, Pi, guess)
                        return module._zero_dynamics(tau, Yi, xi, ui, Wi, Pi)
                    eta_arr, info = zd.causal_ivp(s_at, t, e0, method=method)
                stats.update(info)
                eta = shaped(eta_arr)
                x, u = evaluate(eta)
        if not np.all(np.isfinite(x)):
            raise SimulationError("the inverse coordinate change psi^-1 is singular or undefined at "
                                  + _first_bad_times(t, x) + " (the prescribed outputs cannot be produced there)")
        if not np.all(np.isfinite(u)):
            where = getattr(module, "SINGULAR_WHERE", ())
            cause = (f"; beta vanishes where {'; '.join(where)}: the prescribed outputs need the states "
                     "there, where the inputs have no effect (the vehicle cannot follow the cycle)") if where else ""
            raise SimulationError("the decoupling matrix beta is singular at " + _first_bad_times(t, u)
                                  + " (the input cannot be computed from eq. (3.9) there)" + cause)
        y = None
        if "compiled" in stats.get("method", ""):       # (one parameter set)
            from . import fastode
            force = method == "compiled"
            if n_batch is None:
                y = fastode.inverse_outputs(module, t, x, u, W, P0, force=force)
            else:
                y = fastode.inverse_outputs(module, t, x[:, 0], u[:, 0], W, _one_set(P0), force=force)
                y = None if y is None else y[:, None]
        elif method == "compiled":
            from . import fastode
            stats["method"] += f" (not compiled: {fastode.inverse_unavailable_reason(module)})"
        if y is None:
            y = module._outputs(t, x, u, W, P, None, guess)
    stats["wall_time"] = _time.perf_counter() - started
    stats.setdefault("steps", len(t))
    result = Result(t=t, x=np.asarray(x), u=np.asarray(u), y=np.asarray(y), states=module.STATES,
                    inputs=module.INPUTS, outputs=module.OUTPUTS + module.EXTRA_OUTPUTS,
                    eta=None if eta is None else np.asarray(eta), eta_names=module.ETA,
                    w={n: np.broadcast_to(W[k], t.shape) for k, n in enumerate(module.KNOWN)},
                    stats=stats, mode="inverse", model=module.MODEL)
    result.algebraic = LazyVariables(module.ALGEBRAIC, lambda: module._algebraic(t, x, u, W, P, None, guess))
    return result
