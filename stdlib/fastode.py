"""Compiled forward simulation: the generated model's numba flavour integrated by a numba kernel.

``simulate_forward(module, t, u, ..., method="compiled")`` comes here (``runtime`` dispatches on
the method's name). The same semantics as the scipy path in :mod:`mdlsim.stdlib.runtime`: tabulated
inputs linear between grid samples, held known inputs constant between their changes, the PID
driver of :mod:`mdlsim.stdlib.drivers` in the loop (its states integrated with the plant's), the event
conditions frozen while integrating and each switch located and stepped over exactly, the same
default tolerances. What changes is that the whole loop runs in machine code.

Methods: ``"compiled"`` (= ``"compiled:auto"``): DOPRI5, the explicit Dormand-Prince 5(4) pair,
switching to RODAS4, an L-stable Rosenbrock method of order 4 with the model's analytic Jacobian,
wherever the step size is held down by stability, and back; ``"compiled:rodas4"`` and
``"compiled:dopri5"`` force one method. The switching pays on both shipped powertrains: the
intake manifold makes the basic one stiff at steady speeds (RODAS4 takes a few steps where DOPRI5
takes thousands), the drive shaft makes the flexible one a lightly damped oscillator that both
must resolve (DOPRI5, of higher order and cheaper per step, needs fewer and cheaper steps);
``bench/bench_forward.py`` has the figures. The integrator is in :mod:`mdlsim.stdlib._fastode_kernel`.

numba is optional (``pip install mdlsim[fast]``): without it, or for a module without a
compiled flavour (``NUMBA_READY`` false) or an input given as an arbitrary callable
``u(t, x, y)``, the run falls back to the scipy path and ``result.stats["method"]`` says why.

Compilation: the kernel is compiled once for all models (the model's functions are passed as
numba function values), and both the kernel and the model's functions are cached on disk by
numba (``cache=True``): the kernel next to ``_fastode_kernel.py``, the model's functions next to
the generated module's file in the mdlsim cache. A module made by ``import_text`` without a file
cannot be cached by numba and is compiled in every process (a few seconds).

Algebraic inverse models (no zero dynamics, ψ⁻¹ in closed form, u affine, e.g. the basic
powertrain) have a compiled flavour too: ``_inverse_n`` computes ψ⁻¹ and α, β of (3.9) point by
point in one loop (:func:`algebraic_inverse`); ``simulate_inverse`` takes it for one parameter
set where :func:`use_compiled_inverse` switched it on (sweeps of many sets and ``CycleObjective``
do; a single run does not pay numba's import and compile), and ``method="numpy"`` keeps the
NumPy passes. Models with stable zero dynamics and an affine input (the flexible powertrain)
have one as well, under the same switch: ``_zd_point_n`` gives x, u and s at one grid point
(ψ⁻¹'s torn blocks by Newton) and the kernel of :mod:`mdlsim.stdlib._zd_kernel` runs BDF2 step by step
(:func:`zero_dynamics_inverse`); unstable zero dynamics stay on the Picard iteration.
"""
from __future__ import annotations

import math
import os
import threading
import time as _time
import weakref

import numpy as np

from . import runtime as _rt
from .result import Result

KERNELS = {"rodas4": 0, "dopri5": 1, "auto": 2}
METHOD_NAMES = {0: "compiled RODAS4 (numba)", 1: "compiled DOPRI5 (numba)",
                2: "compiled DOPRI5/RODAS4 with stiffness switching (numba)"}
_NUMBA_FUNCTIONS = ("_rhs_n", "_outputs_n", "_jacobian_n", "_crossings_n", "_modes_n")

_COMPILED: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()
_KERNEL: dict = {}
#: one compile at a time: threads of a sweep share a module and its compiled functions
_COMPILE_LOCK = threading.RLock()


def kernel_of(method: str) -> str:
    name = method.partition(":")[2] or "auto"
    if name not in KERNELS:
        raise ValueError(f"unknown compiled method {method!r} (known: compiled, "
                         + ", ".join(f"compiled:{k}" for k in KERNELS) + ")")
    return name


def numba_available() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def unavailable_reason(module, u) -> str | None:
    """Why the compiled path cannot run this (None when it can)."""
    if not numba_available():
        return "numba is not installed (pip install mdlsim[fast])"
    if not getattr(module, "NUMBA_READY", False):
        return (f"{getattr(module, 'MODEL', 'the module')} has no compiled flavour (NUMBA_READY is false: "
                "a block is solved by Newton, or the module predates it)")
    missing = [n for n in _NUMBA_FUNCTIONS if not callable(getattr(module, n, None))]
    if missing:
        return f"the module lacks {', '.join(missing)}"
    if hasattr(u, "bind"):
        from .drivers import DiagonalPID, PIDDriver
        if not isinstance(u, (PIDDriver, DiagonalPID)):
            return f"the driver {type(u).__name__} is not a PID driver the kernel knows"
        return None
    if callable(u):
        return "the input is an arbitrary callable u(t, x, y), which compiled code cannot call"
    return None


# ============================================================================ compilation

def kernel():
    """The compiled integrator (imported, i.e. compiled or loaded from numba's cache, once)."""
    if "integrate" not in _KERNEL:
        started = _time.perf_counter()
        from . import _fastode_kernel as k
        _KERNEL["module"] = k
        _KERNEL["integrate"] = k.integrate
        _KERNEL["compile_time"] = _time.perf_counter() - started
        _KERNEL["reported"] = False
    return _KERNEL["integrate"]


def _disk_cache(py) -> bool:
    """Whether numba can cache ``py`` on disk: it caches a function by its source file, and a
    module exec'd without a file has none."""
    return os.path.isfile(getattr(getattr(py, "__code__", None), "co_filename", ""))


def compile_module(module):
    """The module's numba functions as compiled dispatchers ``(rhs, outputs, jacobian, crossings,
    modes)`` and the seconds it took now (0 when compiled before in this process)."""
    entry = _COMPILED.get(module)
    if entry is not None:
        return entry, 0.0
    with _COMPILE_LOCK:
        entry = _COMPILED.get(module)
        if entry is not None:
            return entry, 0.0
        kernel()
        started = _time.perf_counter()
        from numba import njit
        k = _KERNEL["module"]
        sigs = (k.SIG_RHS, k.SIG_RHS, k.SIG_JAC, k.SIG_CROSS, k.SIG_MODES)
        funcs = []
        for name, sig in zip(_NUMBA_FUNCTIONS, sigs):
            py = getattr(module, name)
            funcs.append(njit(sig, cache=_disk_cache(py))(py))
        entry = tuple(funcs)
        _COMPILED[module] = entry
        return entry, _time.perf_counter() - started


# ============================================================================ the run

def simulate(module, t, u, p=None, x0=None, w=None, method="compiled", rtol=1e-6, atol=None,
             max_step=None, max_events=100000, progress=None, first_step=None, event_tol=1e-12,
             max_steps=10_000_000, snap_to_samples=True, check_dense=20.0) -> Result:
    """``simulate_forward`` with the compiled integrator (falls back to the scipy path, with the
    reason in ``stats["method"]``, where the compiled path cannot run). ``method``: ``"compiled"``
    (DOPRI5 switching to RODAS4 where stiff), ``"compiled:rodas4"``, ``"compiled:dopri5"``.
    ``first_step``, ``event_tol`` (switching times, relative to max(1, |t|)), ``max_steps`` and
    ``snap_to_samples`` (end steps on the grid samples, where tabulated inputs kink) and
    ``check_dense`` (h·ρ above which a RODAS4 step's interpolant is checked, and grid points inside
    the step computed by RODAS4 steps when it fails; ``math.inf``: never) tune the kernel.
    ``progress(t)`` is called once, at the end (the loop runs in compiled code).

    ``stats``: method, steps (accepted), rejected_steps, rhs_evaluations (of the model's x′, with
    the driver's), jacobian_evaluations, lu_decompositions, events, segments, event_evaluations
    (of the conditions while locating switches), integration_time (the kernel), wall_time (the
    whole call but compile_time), compile_time (numba: the model's functions and, once per
    process, the kernel, each compiled or loaded from numba's cache)."""
    kname = kernel_of(method)
    reason = unavailable_reason(module, u)
    if reason is None:
        try:
            fns, compile_time = compile_module(module)
        except Exception as exc:             # a numba typing error: say so and run the scipy path
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            reason = f"numba could not compile the model ({first})"
    if reason is not None:
        res = _rt.simulate_forward(module, t, u, p=p, x0=x0, w=w, method="LSODA", rtol=rtol, atol=atol,
                                   max_step=max_step, max_events=max_events, progress=progress)
        res.stats["method"] = f"LSODA (the compiled path is not used: {reason})"
        return res
    if not _KERNEL.get("reported", True):
        compile_time += _KERNEL["compile_time"]       # (the kernel's, once per process)
        _KERNEL["reported"] = True
    started = _time.perf_counter()
    t = np.ascontiguousarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be a strictly increasing 1-D array of at least two times")
    n_x, n_u, n_y = len(module.STATES), len(module.INPUTS), len(module.OUTPUTS)
    P = np.ascontiguousarray(np.asarray(module.parameters(p), dtype=float).reshape(-1))
    x_init = np.asarray(module.initial_state(p) if x0 is None else x0, dtype=float).reshape(n_x)
    signals = _rt._known_signals(module, t, w)
    u_start = np.ascontiguousarray(np.asarray(module.INPUT_START, dtype=float).reshape(n_u))

    driver = None
    if hasattr(u, "bind"):
        driver = u.bind(module)
        n_z = int(driver.n_states)
        z_init = np.asarray(driver.initial_state(), dtype=float).reshape(n_z)
        pid, ref_t, ref_v, ref_off = _pid_tables(driver)
        ua = None
        U = np.zeros((n_u, 1))
    else:
        n_z, z_init = 0, np.empty(0)
        ua = np.zeros((0, len(t))) if n_u == 0 and (u is None or np.size(u) == 0) else np.asarray(u, dtype=float)
        if ua.ndim == 1 and n_u == 1:
            ua = ua[None, :]
        if ua.ndim == 0 or (ua.ndim == 1 and ua.shape[0] == n_u):
            ua = np.broadcast_to(np.reshape(ua, (n_u, 1)), (n_u, len(t)))
        if ua.shape != (n_u, len(t)):
            raise ValueError(f"u must have shape ({n_u}, {len(t)}) for the inputs {module.INPUTS}, got {ua.shape}")
        U = np.ascontiguousarray(ua, dtype=float)
        pid, ref_t, ref_v = np.zeros((0, 9)), np.zeros(1), np.zeros(1)
        ref_off = np.zeros(1, dtype=np.int64)

    # segments: changes of held known inputs and the driver's reference kinks (as the scipy path)
    cuts = [t[0], t[-1]]
    for sig in signals:
        cuts.extend(sig.breakpoints())
    if driver is not None:
        cuts.extend(np.asarray(driver.breakpoints(), dtype=float))
    cuts = np.unique(np.clip(np.asarray(cuts, dtype=float), t[0], t[-1]))
    mids = 0.5 * (cuts[:-1] + cuts[1:])
    Wseg = np.ascontiguousarray(np.stack([np.array([sig(m) for sig in signals], dtype=float) for m in mids])
                                .reshape(len(mids), len(signals)))

    state = np.ascontiguousarray(np.concatenate([x_init, z_init]))
    n_s = state.size
    if atol is None:
        nominal = np.concatenate([np.asarray(getattr(module, "NOMINAL", np.ones(n_x)), dtype=float), np.ones(n_z)])
        atol_v = rtol * np.maximum(np.maximum(np.abs(state), nominal), 1e-12) * 1e-2
    else:
        atol_v = np.broadcast_to(np.asarray(atol, dtype=float), (n_s,)).copy()
    x_scale = np.asarray(getattr(module, "NOMINAL", np.ones(n_x)), dtype=float).reshape(n_x).copy()
    u_scale = np.ones(n_u)
    for k, name in enumerate(module.INPUTS):
        lim = dict(getattr(module, "INPUT_LIMITS", {}) or {}).get(name, (None, None))
        mags = [abs(u_start[k])] + [abs(float(v)) for v in lim if v is not None and math.isfinite(float(v))]
        u_scale[k] = max(max(mags), 1e-12)
    opts = np.array([KERNELS[kname], math.inf if max_step is None else float(max_step), float(max_events),
                     float(max_steps), 0.0 if first_step is None else float(first_step), float(event_tol),
                     1.0 if snap_to_samples else 0.0, float(check_dense)])
    X = np.zeros((n_s, len(t)))
    st = np.zeros(_KERNEL["module"].N_STATS, dtype=np.int64)
    info = np.zeros(4)
    rhs, outs, jac, cross, modes = fns
    integrate = kernel()
    t_run = _time.perf_counter()
    status = integrate(rhs, outs, jac, cross, modes, t, U, cuts, Wseg, P, state, n_x, pid, ref_t, ref_v, ref_off,
                       u_start, u_scale, x_scale, float(rtol), np.ascontiguousarray(atol_v), opts, X, st, info)
    t_run = _time.perf_counter() - t_run
    _raise_for(module, int(status), info, max_events)
    if not np.all(np.isfinite(X)):
        bad = np.nonzero(~np.all(np.isfinite(X), axis=0))[0][0]
        raise _rt.SimulationError(f"the state became NaN or infinite at t = {t[bad]:.6g} s "
                                  f"({_rt._bad_states(module, X[:n_x, bad])})")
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
    x = X[:n_x]
    z = X[n_x:]
    W = tuple(sig.on(t) for sig in signals)
    Pt = module.parameters(p)
    if driver is None:
        Uo = np.array(ua, dtype=float)
    else:
        y_grid = module._outputs(t, x, np.asarray(module.INPUT_START, dtype=float)[:, None], W, Pt)[:n_y]
        Uo = np.asarray(driver.control(t, z, y_grid), dtype=float).reshape(n_u, len(t))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        Y = module._outputs(t, x, Uo, W, Pt)
    stats["wall_time"] = _time.perf_counter() - started
    stats["compile_time"] = compile_time
    result = Result(t=t, x=x, u=Uo, y=Y, states=module.STATES, inputs=module.INPUTS,
                    outputs=module.OUTPUTS + module.EXTRA_OUTPUTS,
                    w={n: W[j] for j, n in enumerate(module.KNOWN)}, stats=stats, mode="forward",
                    model=module.MODEL)
    result.algebraic = _rt.LazyVariables(module.ALGEBRAIC, lambda: module._algebraic(t, x, Uo, W, Pt))
    if progress is not None:
        progress(float(t[-1]))
    return result


def _pid_tables(driver):
    """The PID rows of a BoundPID as arrays: [kp, ki, kd, tf, lo, hi, output row, input row,
    state offset], and the references (piecewise linear) concatenated. (Reads BoundPID's rows:
    the kernel re-implements its control and state_derivative, eq. (4.1) with conditional
    integration; tests/fastode compare the two.)"""
    rows, ts, vs, off = [], [], [], [0]
    for pid, yi, ui, lo, hi, tk, vk, z_off in driver._rows:
        rows.append([pid.kp, pid.ki, pid.kd, pid.tf, lo, hi, yi, ui, z_off])
        ts.append(np.asarray(tk, dtype=float))
        vs.append(np.asarray(vk, dtype=float))
        off.append(off[-1] + len(tk))
    return (np.ascontiguousarray(np.array(rows, dtype=float).reshape(len(rows), 9)),
            np.ascontiguousarray(np.concatenate(ts)), np.ascontiguousarray(np.concatenate(vs)),
            np.array(off, dtype=np.int64))


def _raise_for(module, status: int, info, max_events: int) -> None:
    k = _KERNEL["module"]
    if status == k.OK:
        return
    when = f"t = {info[0]:.6g} s"
    if status == k.E_CHATTER:
        what = module.EVENTS[int(info[1])] if len(module.EVENTS) > int(info[1]) else "a switching condition"
        raise _rt.SimulationError(f"chattering at {when}: the condition {what!r} switches back and forth; "
                                  "smooth the model there or use noEvent()")
    if status == k.E_EVENTS:
        raise _rt.SimulationError(f"more than {max_events} events: stopping at {when}")
    if status == k.E_NONFINITE:
        raise _rt.SimulationError(f"the state became NaN or infinite at {when}")
    if status == k.E_MAXSTEPS:
        raise _rt.SimulationError(f"the compiled solver took too many steps: stopping at {when}")
    raise _rt.SimulationError(f"the compiled solver failed at {when}: the step size fell below the "
                              "resolution of t (the model is undefined there, or discontinuous)")


# ============================================================================ algebraic inverse

_INVERSE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def use_compiled_inverse(module, on: bool = True) -> None:
    """Let ``module`` (an algebraic inverse model, or one with stable zero dynamics) run its
    compiled flavour (``on``) or its NumPy passes. Off by default: one run does not pay numba's
    import and compile (a few seconds the first time on a machine, then about half a second per
    process from numba's disk cache), which only thousands of runs repay; sweeps of many sets and
    ``CycleObjective`` switch it on."""
    if getattr(module, "NUMBA_INVERSE", False) or getattr(module, "NUMBA_ZERO_DYNAMICS", False):
        _record(module)["on"] = bool(on)


def _record(module) -> dict:
    """The module's compiled-flavour record: switched on, and its compiled functions (``fn``: the
    algebraic loop or the zero-dynamics point function, ``outputs``: the outputs loop; None until
    compiled, False where numba cannot compile them)."""
    return _INVERSE.setdefault(module, {"on": False, "fn": None, "outputs": None})


def _inverse_entry(module, force: bool):
    """The module's record when its compiled flavour is to run: switched on, or asked for by the
    call (``force``: ``simulate(..., method="compiled")``), and not failed to compile."""
    entry = _record(module) if force else _INVERSE.get(module)
    if entry is None or not (entry["on"] or force) or entry["fn"] is False:
        return None
    return entry


def _jit_call(entry: dict, key: str, py, call, signature=None) -> tuple[bool, object]:
    """``(True, call(fn))`` with ``fn`` numba's compilation of ``py``, kept in ``entry[key]``; the
    first call is made inside the guard (without a ``signature`` numba compiles there). ``(False,
    None)`` where numba is missing or cannot compile ``py``: ``entry[key]`` becomes False and the
    NumPy passes stay."""
    fn = entry[key]
    if fn is False:
        return False, None
    if fn is not None:
        return True, call(fn)
    with _COMPILE_LOCK:
        if entry[key] is not None:   # compiled by another thread meanwhile
            return _jit_call(entry, key, py, call, signature)
        if not numba_available():
            entry[key] = False
            return False, None
        from numba import njit
        try:
            fn = njit(*(() if signature is None else (signature,)), cache=_disk_cache(py), error_model="numpy")(py)
            out = call(fn)
        except Exception:            # a numba typing error: the NumPy passes stay
            entry[key] = False
            return False, None
        entry[key] = fn
        return True, out


def _known_rows(W, n: int) -> np.ndarray:
    """The known inputs (scalars or arrays over the grid) as rows of one array (len(W), n)."""
    w = np.empty((len(W), n))
    for k, v in enumerate(W):
        w[k] = v
    return w


def inverse_unavailable_reason(module) -> str:
    """Why ``method="compiled"`` ran the NumPy passes instead."""
    if not numba_available():
        return "numba is not installed (pip install mdlsim[fast])"
    if getattr(module, "ETA", ()) and (module.ZD_CLASS != "stable" or module.ZD_LINEAR):
        return "the zero dynamics are unstable or linear: the Picard iteration (3.13)-(3.14) runs on the NumPy passes"
    if not (getattr(module, "NUMBA_INVERSE", False) or getattr(module, "NUMBA_ZERO_DYNAMICS", False)):
        return "the model has no compiled inverse flavour (a numeric psi^-1 without zero dynamics, or a non-affine input)"
    return "the compiled flavour does not apply to this call (a batch of parameter sets, or numba could not compile it)"


def algebraic_inverse(module, t, Yt, W, P, force: bool = False):
    """``(x, alpha, beta)`` of an algebraic inverse model on the grid ``t`` from the compiled
    loop ``_inverse_n`` (the same expressions as ``_states`` and ``_inputs``, point by point), or
    None where it is not switched on (:func:`use_compiled_inverse`, or ``force``) or does not apply
    (no numba, zero dynamics, Y with a batch axis). ``P``: one parameter set (scalars)."""
    if not getattr(module, "NUMBA_INVERSE", False):
        return None
    entry = _inverse_entry(module, force)
    if entry is None:
        return None
    if any(a.ndim != 2 for a in Yt) or any(np.ndim(v) > 1 for v in W):
        return None
    n = t.shape[0]
    Y = np.ascontiguousarray(np.concatenate(Yt, axis=0), dtype=float)
    w = _known_rows(W, n)
    p = np.asarray(P, dtype=float)
    q = len(module.INPUTS)
    x = np.empty((len(module.STATES), n))
    ab = np.empty((q + q * q, n))
    ran, _ = _jit_call(entry, "fn", module._inverse_n, lambda fn: fn(t, Y, w, p, x, ab))
    if not ran:
        return None
    return x, ab[:q], ab[q:].reshape((q, q, n))


# ============================================================================ stable zero dynamics

def _zd_kernel():
    if "zd" not in _KERNEL:
        from . import _zd_kernel
        _KERNEL["zd"] = _zd_kernel
    return _KERNEL["zd"]


def zero_dynamics_inverse(module, t, Yt, W, P, eta0, quasi_static: bool, coefficients, tol: float,
                          max_iter: int, force: bool = False):
    """``(eta, x, u, stats)`` of a model with stable zero dynamics on the grid ``t``: the BDF2 of
    :func:`mdlsim.stdlib.zerodynamics.causal_bdf2` (its ``coefficients``) step by step in the compiled
    kernel of :mod:`mdlsim.stdlib._zd_kernel`, the model at each point from its ``_zd_point_n``; None
    where it is not switched on (:func:`use_compiled_inverse`) or does not apply (no numba, a
    batch of parameter sets; ``force``: run it though not switched on). Errors are raised as the
    NumPy solver raises them."""
    from .zerodynamics import ZeroDynamicsError

    if not getattr(module, "NUMBA_ZERO_DYNAMICS", False):
        return None
    entry = _inverse_entry(module, force)
    if entry is None:
        return None
    if any(a.ndim != 2 for a in Yt) or any(np.ndim(v) > 1 for v in W):
        return None
    if not numba_available():       # (the kernel needs it before the point function is compiled)
        entry["fn"] = False
        return None
    k = _zd_kernel()
    n = t.shape[0]
    YT = np.ascontiguousarray(np.concatenate(Yt, axis=0).T, dtype=float)
    WT = np.ascontiguousarray(_known_rows(W, n).T)
    p = np.asarray(P, dtype=float)
    tear = np.array(module._ZD_TEAR_START, dtype=float)
    d, nx, q = len(module.ETA), len(module.STATES), len(module.INPUTS)
    ETA, X, U = np.empty((n, d)), np.empty((n, nx)), np.empty((n, q))
    stats, info = np.zeros(3), np.zeros(2)
    a0, a1, a2, c = (np.ascontiguousarray(v, dtype=float) for v in coefficients)
    opts = np.array([tol, max_iter, 1.0 if quasi_static else 0.0])
    tg, e0 = np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(eta0, dtype=float)
    ran, status = _jit_call(entry, "fn", module._zd_point_n, lambda fn: k.causal_bdf2(
        fn, tg, YT, WT, p, e0, tear, a0, a1, a2, c, opts, ETA, X, U, stats, info), signature=k.SIG_POINT)
    if not ran:
        return None
    when = f"t = {info[0]:.6g} s"
    if status == k.E_POINT:
        code = int(info[1])
        if code < 0:
            where = getattr(module, "SINGULAR_WHERE", ())
            cause = f": beta vanishes where {'; '.join(where)}" if where else ""
            raise ZeroDynamicsError(f"the zero dynamics are not finite at {when} (the decoupling matrix beta "
                                    f"is singular there{cause}; the input cannot be computed from eq. (3.9))")
        raise _rt.SimulationError(f"the Newton solve of {module._ZD_TORN_BLOCKS[code - 1]} does not converge "
                                  f"at {when}")
    if status == k.E_NONFINITE:
        raise ZeroDynamicsError(f"the zero dynamics are not finite at {when} (the inverse coordinate change "
                                "or (3.9) breaks down there)")
    if status == k.E_SINGULAR:
        raise ZeroDynamicsError(f"the Newton matrix of the zero dynamics is singular at {when}")
    if status == k.E_NEWTON:
        raise ZeroDynamicsError(f"the causal solution of the zero dynamics does not converge at {when} "
                                f"({max_iter} Newton iteration{'s' if max_iter != 1 else ''} per step)")
    return ETA.T, X.T, U.T, {"iterations": int(stats[k.ST_ITERATIONS]),
                             "evaluations": int(stats[k.ST_EVALUATIONS]),
                             "jacobians": int(stats[k.ST_JACOBIANS]),
                             "method": "BDF2 step by step, one compiled loop (numba)"}


# ============================================================================ outputs

def inverse_outputs(module, t, x, u, W, P, force: bool = False):
    """The forward model's outputs h(x, u) on the grid from the compiled loop ``_outputs_grid_n``
    where the module's compiled flavour is switched on (:func:`use_compiled_inverse`) and has one
    (``NUMBA_OUTPUTS``); None otherwise (the caller takes ``_outputs``). ``x``, ``u``: (rows, N),
    ``P``: one parameter set."""
    if not getattr(module, "NUMBA_OUTPUTS", False):
        return None
    entry = _inverse_entry(module, force)
    if entry is None:
        return None
    n = t.shape[0]
    X, U = np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(u, dtype=float)
    w, p = _known_rows(W, n), np.asarray(P, dtype=float)
    y = np.empty((len(module.OUTPUTS) + len(module.EXTRA_OUTPUTS), n))
    ran, _ = _jit_call(entry, "outputs", module._outputs_grid_n, lambda fn: fn(t, X, U, w, p, y))
    if not ran:
        return None
    return y
