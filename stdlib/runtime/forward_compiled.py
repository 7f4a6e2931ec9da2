"""The compiled forward integrator: the generated model's numba flavour integrated by the numba
kernel of :mod:`.forward_kernel`.

The same semantics as the scipy integrator of :mod:`.forward_scipy`: tabulated inputs linear
between grid samples, held known inputs constant between their changes, a PID driver in the loop
(its states integrated with the plant's), the event conditions frozen while integrating and each
switch located and stepped over exactly, the same default tolerances; the whole loop runs in
machine code. Methods: ``"compiled"`` (= ``"compiled:auto"``): DOPRI5, the explicit
Dormand-Prince 5(4) pair, switching to RODAS4, an L-stable Rosenbrock method of order 4 with the
model's analytic Jacobian, wherever the step size is held down by stability, and back;
``"compiled:rodas4"`` and ``"compiled:dopri5"`` force one method.

The kernel is compiled once for all models (the model's functions are passed as numba function
values); numba caches the kernel next to its file and the model's functions next to the generated
module's file (a module imported from text without a file is compiled in every process).
"""
from __future__ import annotations

import math
import time as _time
import weakref

import numpy as np

from ..common import SimulationError
from .forward_problem import ForwardProblem, bad_states, crawl_message, forward_result
from .jit import COMPILE_LOCK, NO_NUMBA, announced, disk_cache, numba_available
from .result import Result

KERNELS = {"rodas4": 0, "dopri5": 1, "auto": 2}
METHOD_NAMES = {0: "compiled RODAS4 (numba)", 1: "compiled DOPRI5 (numba)",
                2: "compiled DOPRI5/RODAS4 with stiffness switching (numba)"}
_NUMBA_FUNCTIONS = ("_rhs_n", "_outputs_n", "_jacobian_n", "_crossings_n", "_modes_n")
#: the columns of the kernel's PID table: kp, ki, kd, tf, lo, hi, output row, input row, state offset
PID_COLUMNS = 9
#: an input's scale for the differences of ∂f/∂u at least
U_SCALE_FLOOR = 1e-12

_COMPILED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_KERNEL: dict = {}


def kernel_of(method: str) -> str:
    """The kernel's method for ``"compiled[:name]"`` (an unknown name is a ValueError)."""
    name = method.partition(":")[2] or "auto"
    if name not in KERNELS:
        raise ValueError(f"unknown compiled method {method!r} (known: compiled, "
                         + ", ".join(f"compiled:{k}" for k in KERNELS) + ")")
    return name


def unavailable_reason(problem: ForwardProblem) -> str | None:
    """Why the compiled integrator cannot run ``problem`` (None when it can)."""
    module = problem.module
    if getattr(module, "HYBRID", False):
        return (f"{getattr(module, 'MODEL', 'the model')} has when-clauses ({module.WHEN_BRANCHES[0][1]}), whose "
                "event iteration only the scipy integrator does")
    if getattr(module, "DELAYS", ()):
        return (f"{getattr(module, 'MODEL', 'the model')} has delay() ({module.DELAYS[0]}), whose history "
                "only the scipy integrator keeps")
    if not getattr(module, "STATES", ()):
        return (f"{getattr(module, 'MODEL', 'the model')} has no states: nothing to integrate (the compiled "
                "integrator needs at least one)")
    if not numba_available():
        return NO_NUMBA
    if not getattr(module, "NUMBA_READY", False):
        return (f"{getattr(module, 'MODEL', 'the module')} has no compiled flavour (NUMBA_READY is false: "
                "a block is solved by Newton, a table or a function compiled from its algorithm is called, "
                "or the module predates it)")
    missing = [n for n in _NUMBA_FUNCTIONS if not callable(getattr(module, n, None))]
    if missing:
        return f"the module lacks {', '.join(missing)}"
    if problem.driver is not None and getattr(problem.driver, "pid_loops", None) is None:
        return f"the driver {type(problem.driver).__name__} is not a PID driver the kernel knows"
    if problem.u_func is not None:
        return "the input is an arbitrary callable u(t, x, y), which compiled code cannot call"
    if getattr(module, "TRACKED", 0):
        return ("a noEvent(...) condition depends on time itself, which the compiled integrator's step control "
                "does not follow (a step could jump over a pair of its switches)")
    timed = [c for c, on in zip(getattr(module, "EVENTS", ()), getattr(module, "EVENT_TIME", ())) if on]
    if timed:
        return (f"the switching condition {timed[0]!r} depends on time itself, which the compiled "
                "integrator's step control does not follow (a step could jump over a pair of crossings)")
    return None


def kernel():
    """The compiled integrator (imported, i.e. compiled or loaded from numba's cache, once)."""
    if "integrate" not in _KERNEL:
        started = _time.perf_counter()
        with announced("the compiled forward integrator"):
            from . import forward_kernel as k
        _KERNEL["module"] = k
        _KERNEL["integrate"] = k.integrate
        _KERNEL["compile_time"] = _time.perf_counter() - started
        _KERNEL["reported"] = False
    return _KERNEL["integrate"]


def compile_module(module):
    """The module's numba functions as compiled dispatchers ``(rhs, outputs, jacobian, crossings,
    modes)`` and the seconds it took now (0 when compiled before in this process)."""
    entry = _COMPILED.get(module)
    if entry is not None:
        return entry, 0.0
    with COMPILE_LOCK:
        entry = _COMPILED.get(module)
        if entry is not None:
            return entry, 0.0
        kernel()
        started = _time.perf_counter()
        from numba import njit
        k = _KERNEL["module"]
        sigs = (k.SIG_RHS, k.SIG_RHS, k.SIG_JAC, k.SIG_CROSS, k.SIG_MODES)
        funcs = []
        with announced(f"the functions of {getattr(module, 'MODEL', 'the model')}"):
            for name, sig in zip(_NUMBA_FUNCTIONS, sigs):
                py = getattr(module, name)
                funcs.append(njit(sig, cache=disk_cache(py))(py))
        entry = tuple(funcs)
        _COMPILED[module] = entry
        return entry, _time.perf_counter() - started


def simulate(problem: ForwardProblem, functions: tuple, compile_time: float, started: float) -> Result:
    """Integrate ``problem`` with the compiled kernel and the module's compiled ``functions``
    (:func:`compile_module`). ``progress(t)`` is called once, at the end.

    ``stats``: method, steps (accepted), rejected_steps, rhs_evaluations (of the model's x′, with
    the driver's), jacobian_evaluations, lu_decompositions, events, segments, event_evaluations
    (of the conditions while locating switches), integration_time (the kernel), wall_time (the
    whole call but the compile), compile_time (numba: the model's functions and, once per
    process, the kernel, each compiled or loaded from numba's cache)."""
    if not _KERNEL.get("reported", True):
        compile_time += _KERNEL["compile_time"]       # (the kernel's, once per process)
        _KERNEL["reported"] = True
    kname = kernel_of(problem.options.method)
    arrays = _kernel_arrays(problem)
    X = np.zeros((arrays["state"].size, len(problem.t)))
    st = np.zeros(_KERNEL["module"].N_STATS, dtype=np.int64)
    info = np.zeros(6)          # (time, condition, step, crawl advance, crawl window start t and steps)
    info[4] = problem.t[0]
    t_run = _time.perf_counter()
    status = _integrate(problem, functions, arrays, _options_row(problem, kname), (X, st, info))
    t_run = _time.perf_counter() - t_run
    _raise_for(problem.module, int(status), info, problem.options.max_events, float(problem.t[-1] - problem.t[0]))
    if not np.all(np.isfinite(X)):
        bad = np.nonzero(~np.all(np.isfinite(X), axis=0))[0][0]
        raise SimulationError(f"the state became NaN or infinite at t = {problem.t[bad]:.6g} s "
                              f"({bad_states(problem.module, X[:problem.n_x, bad])})")
    stats = _stats(st, kname, t_run)
    result = forward_result(problem, X[:problem.n_x], X[problem.n_x:], stats, started)
    stats["compile_time"] = compile_time
    if problem.options.progress is not None:
        problem.options.progress(float(problem.t[-1]))
    return result


def _kernel_arrays(problem: ForwardProblem) -> dict:
    """The problem as the kernel's contiguous float arrays: inputs, PID table, segments, known
    inputs per segment, parameters, start state, tolerances and scales."""
    module, t = problem.module, problem.t
    n_x, n_u = problem.n_x, len(module.INPUTS)
    u_start = np.ascontiguousarray(np.asarray(module.INPUT_START, dtype=float).reshape(n_u))
    if problem.driver is not None:
        pid, ref_t, ref_v, ref_off = _pid_tables(problem.driver.pid_loops)
        U = np.zeros((n_u, 1))
    else:
        U = np.ascontiguousarray(problem.U, dtype=float)
        pid, ref_t, ref_v = np.zeros((0, PID_COLUMNS)), np.zeros(1), np.zeros(1)
        ref_off = np.zeros(1, dtype=np.int64)
    cuts, signals = problem.cuts, problem.signals
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    Wseg = np.ascontiguousarray(np.stack([np.array([sig(m) for sig in signals], dtype=float) for m in mids])
                                .reshape(len(mids), len(signals)))
    state = np.ascontiguousarray(np.concatenate([problem.x_init, problem.z_init]))
    atol = np.broadcast_to(np.asarray(problem.atol, dtype=float), (state.size,)).copy()
    x_scale = np.asarray(getattr(module, "NOMINAL", np.ones(n_x)), dtype=float).reshape(n_x).copy()
    return {"t": np.ascontiguousarray(t, dtype=float), "U": U, "cuts": cuts, "Wseg": Wseg,
            "P": np.ascontiguousarray(np.asarray(problem.P, dtype=float).reshape(-1)), "state": state,
            "pid": pid, "ref_t": ref_t, "ref_v": ref_v, "ref_off": ref_off, "u_start": u_start,
            "u_scale": _input_scales(module, u_start), "x_scale": x_scale, "atol": np.ascontiguousarray(atol)}


def _input_scales(module, u_start: np.ndarray) -> np.ndarray:
    """Each input's scale for the differences of ∂f/∂u: its start value and finite limits."""
    u_scale = np.ones(len(module.INPUTS))
    for k, name in enumerate(module.INPUTS):
        lim = dict(getattr(module, "INPUT_LIMITS", {}) or {}).get(name, (None, None))
        mags = [abs(u_start[k])] + [abs(float(v)) for v in lim if v is not None and math.isfinite(float(v))]
        u_scale[k] = max(max(mags), U_SCALE_FLOOR)
    return u_scale


def _options_row(problem: ForwardProblem, kname: str) -> np.ndarray:
    options = problem.options
    return np.array([KERNELS[kname], math.inf if options.max_step is None else float(options.max_step),
                     float(options.max_events), float(options.max_steps),
                     0.0 if options.first_step is None else float(options.first_step), float(options.event_tol),
                     1.0 if options.snap_to_samples else 0.0, float(options.check_dense)])


def _integrate(problem: ForwardProblem, functions: tuple, a: dict, opts, outputs: tuple) -> int:
    """One call of the kernel; ``outputs``: the states on the grid, the counters, the error info."""
    rhs, outs, jac, cross, modes = functions
    kernel_problem = (a["t"], a["U"], a["cuts"], a["Wseg"], a["P"], a["state"], int(problem.n_x), a["pid"], a["ref_t"],
                      a["ref_v"], a["ref_off"], a["u_start"], a["u_scale"], a["x_scale"], float(problem.options.rtol),
                      a["atol"], opts)
    return kernel()(rhs, outs, jac, cross, modes, kernel_problem, outputs)


def _stats(st: np.ndarray, kname: str, t_run: float) -> dict:
    """The run's statistics from the kernel's counters."""
    k = _KERNEL["module"]
    stats = {"method": METHOD_NAMES[KERNELS[kname]], "steps": int(st[k.ST_STEPS]),
             "rejected_steps": int(st[k.ST_REJECTED]), "rhs_evaluations": int(st[k.ST_RHS]),
             "jacobian_evaluations": int(st[k.ST_JAC]), "lu_decompositions": int(st[k.ST_LU]),
             "events": int(st[k.ST_EVENTS]), "segments": int(st[k.ST_SEGMENTS]),
             "event_evaluations": int(st[k.ST_ROOT]), "integration_time": t_run}
    if KERNELS[kname] == 2:
        stats["method_switches"] = int(st[k.ST_SWITCHES])
        stats["implicit_steps"] = int(st[k.ST_IMPLICIT])
    if st[k.ST_EXACT_GRID]:
        stats["steps_with_grid_by_extra_steps"] = int(st[k.ST_EXACT_GRID])
    if st[k.ST_JAC_FALLBACK]:
        stats["jacobian_differences"] = int(st[k.ST_JAC_FALLBACK])
    return stats


def _pid_tables(loops) -> tuple:
    """The PID loops (:class:`mdlsim.stdlib.common.PIDLoop`) as the kernel's arrays: one row per
    loop [kp, ki, kd, tf, lo, hi, output row, input row, state offset], and the references
    (piecewise linear) concatenated, loop j's at ref_off[j]:ref_off[j + 1]."""
    rows, ts, vs, off = [], [], [], [0]
    for loop in loops:
        rows.append([loop.kp, loop.ki, loop.kd, loop.tf, loop.u_min, loop.u_max, loop.output, loop.input,
                     loop.state])
        ts.append(np.asarray(loop.reference_t, dtype=float))
        vs.append(np.asarray(loop.reference_v, dtype=float))
        off.append(off[-1] + len(loop.reference_t))
    return (np.ascontiguousarray(np.array(rows, dtype=float).reshape(len(rows), PID_COLUMNS)),
            np.ascontiguousarray(np.concatenate(ts)), np.ascontiguousarray(np.concatenate(vs)),
            np.array(off, dtype=np.int64))


def _raise_for(module, status: int, info, max_events: int, span: float) -> None:
    """The kernel's error ``status`` (``info``: the time, the condition) as a SimulationError
    (``span``: the run's)."""
    k = _KERNEL["module"]
    if status == k.OK:
        return
    when = f"t = {info[0]:.6g} s"
    if status == k.E_CHATTER:
        what = module.EVENTS[int(info[1])] if len(module.EVENTS) > int(info[1]) else "a switching condition"
        raise SimulationError(f"chattering at {when}: the condition {what!r} switches back and forth; "
                                  "smooth the model there or use noEvent()")
    if status == k.E_EVENTS:
        raise SimulationError(f"more than {max_events} events: stopping at {when}")
    if status == k.E_NONFINITE:
        raise SimulationError(f"the state became NaN or infinite at {when}")
    if status == k.E_MAXSTEPS:
        raise SimulationError(f"the compiled solver took too many steps: stopping at {when}")
    if status == k.E_CRAWL:
        raise SimulationError(crawl_message(info[0], info[2], info[3], span))
    raise SimulationError(f"the compiled solver failed at {when}: the step size fell below the "
                              "resolution of t (the model is undefined there, or discontinuous)")


