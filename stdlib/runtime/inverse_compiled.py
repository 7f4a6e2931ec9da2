"""The compiled (numba) flavours of inverse models, where the generated module has them.

Algebraic inverse models (no zero dynamics, ψ⁻¹ in closed form, u affine) have ``_inverse_n``: ψ⁻¹
and α, β of (3.9) point by point in one loop (:func:`algebraic_inverse`). Models with stable zero
dynamics have ``_zd_point_n``: x, u and s at one grid point (ψ⁻¹'s torn blocks by Newton, and u
by Newton from the previous point's where it enters non-affinely), which the kernel of
:mod:`.zero_dynamics_kernel` steps through by BDF2 (:func:`zero_dynamics_inverse`); unstable zero
dynamics stay on the Picard iteration. Both have ``_outputs_grid_n``, the forward model's outputs
on the grid (:func:`inverse_outputs`).

A module runs them where :func:`use_compiled_inverse` switched them on, or a call asks for them
(``simulate(..., method="compiled")``). A drive-cycle run (``run_cycle``, ``mdlc simulate``) of an
algebraic model asks for its loop (:func:`single_run_options`): numba compiles it once and keeps
it on disk, a fresh process loads it. Each function returns None where its flavour does not apply
(no numba, a batch of parameter sets, numba cannot compile it), and the caller takes the NumPy
passes.
"""
from __future__ import annotations

import weakref

import numpy as np

from ..common import SimulationError, ZeroDynamicsError
from .inverse_problem import InverseProblem
from .jit import NO_NUMBA, jit_call, numba_available

_INVERSE: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def use_compiled_inverse(module, on: bool = True) -> None:
    """Let ``module`` (an algebraic inverse model, or one with stable zero dynamics) run its
    compiled flavour (``on``) or its NumPy passes. Off by default: one run does not pay numba's
    import and compile, which only many runs repay (sweeps of many sets run it per call)."""
    if getattr(module, "NUMBA_INVERSE", False) or getattr(module, "NUMBA_ZERO_DYNAMICS", False):
        _record(module)["on"] = bool(on)


def single_run_options(module, options: dict) -> dict:
    """The simulate options of a single run (``run_cycle``, ``mdlc simulate``): an algebraic
    inverse model (``NUMBA_INVERSE``) runs its compiled loop where the call names no method, the
    NumPy passes where numba is missing or cannot compile it (its stats' method says why); a model
    with zero dynamics keeps its default solver (the NumPy passes, the class checked along the
    run), as does a call that names a method (``method="numpy"``: the NumPy passes)."""
    if options.get("method") is None and getattr(module, "NUMBA_INVERSE", False):
        return {**options, "method": "compiled"}
    return options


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


def _applicable(problem: InverseProblem, flag: str, batch: bool = False):
    """The module's record where its compiled flavour ``flag`` (NUMBA_INVERSE, ...) is to run for
    this call: one parameter set (or, with ``batch``, a batch of them, run set by set), Y and the
    known inputs without a batch axis; else None."""
    module = problem.module
    if not getattr(module, flag, False) or (problem.one_set is None and not batch):
        return None
    entry = _inverse_entry(module, problem.options.force)
    if entry is None:
        return None
    if any(a.ndim != 2 for a in problem.Yt) or any(np.ndim(v) > 1 for v in problem.W):
        return None
    return entry


def parameter_sets(problem: InverseProblem) -> np.ndarray:
    """The call's parameter sets as rows of scalars (n_sets, len(P)): its one set, or each set of
    a batch."""
    if problem.one_set is not None:
        return np.asarray(problem.one_set, dtype=float)[None]
    sets = np.empty((problem.n_batch, len(problem.P0)))
    for k, v in enumerate(problem.P0):
        sets[:, k] = v
    return sets


def _per_set(entry: dict, key: str, py, sets: np.ndarray, call) -> bool:
    """``call(fn, j, p)`` for every parameter set ``p = sets[j]`` with the compiled ``py`` (compiled
    at the first, see :func:`.jit.jit_call`); False where numba cannot compile it."""
    ran, _ = jit_call(entry, key, py, lambda fn: call(fn, 0, sets[0]))
    if not ran:
        return False
    fn = entry[key]
    for j in range(1, sets.shape[0]):
        call(fn, j, sets[j])
    return True


def _batched(arr: np.ndarray, problem: InverseProblem) -> np.ndarray:
    """Rows per set (n_sets, rows, N) as the caller lays them out: (rows, N) for one set without
    a batch axis, else (rows, n_sets, N) (a view)."""
    return arr[0] if problem.n_batch is None else np.moveaxis(arr, 0, 1)


def _known_rows(W, n: int) -> np.ndarray:
    """The known inputs (scalars or arrays over the grid) as rows of one array (len(W), n)."""
    w = np.empty((len(W), n))
    for k, v in enumerate(W):
        w[k] = v
    return w


def inverse_unavailable_reason(module) -> str:
    """Why ``method="compiled"`` ran the NumPy passes instead."""
    if not numba_available():
        return NO_NUMBA
    if getattr(module, "ETA", ()) and (module.ZD_CLASS != "stable" or module.ZD_LINEAR):
        return ("the zero dynamics are unstable or linear: the Picard iteration (3.13)-(3.14) runs on the "
                "NumPy passes")
    if not (getattr(module, "NUMBA_INVERSE", False) or getattr(module, "NUMBA_ZERO_DYNAMICS", False)):
        return ("the model has no compiled inverse flavour (no zero dynamics, and a numeric psi^-1 or a "
                "non-affine input)")
    return ("the compiled flavour does not apply to this call (a batch of parameter sets, or numba could not "
            "compile it)")


def algebraic_inverse(problem: InverseProblem):
    """``(x, alpha, beta)`` of an algebraic inverse model on the grid from the compiled loop
    ``_inverse_n`` (the same expressions as ``_states`` and ``_inputs``, point by point; a batch
    of parameter sets set by set, with the batch axis after the rows as the NumPy passes lay it
    out), or None where it is not switched on (:func:`use_compiled_inverse`, or asked for by the
    call) or does not apply (no numba, Y with a batch axis)."""
    entry = _applicable(problem, "NUMBA_INVERSE", batch=True)
    if entry is None:
        return None
    module, t = problem.module, problem.t
    n = t.shape[0]
    Y = np.ascontiguousarray(np.concatenate(problem.Yt, axis=0), dtype=float)
    w = _known_rows(problem.W, n)
    sets = parameter_sets(problem)
    q = len(module.INPUTS)
    x = np.empty((sets.shape[0], len(module.STATES), n))
    ab = np.empty((sets.shape[0], q + q * q, n))
    if not _per_set(entry, "fn", module._inverse_n, sets, lambda fn, j, p: fn(t, Y, w, p, x[j], ab[j])):
        return None
    x, ab = _batched(x, problem), _batched(ab, problem)
    return x, ab[:q], ab[q:].reshape((q, q) + ab.shape[1:])


def _zd_kernel():
    """The BDF2 kernel module (imported, i.e. compiled or loaded from numba's cache, once)."""
    from . import zero_dynamics_kernel
    return zero_dynamics_kernel


def zero_dynamics_inverse(problem: InverseProblem, eta0: np.ndarray, quasi_static: bool, coefficients):
    """``(eta, x, u, held, stats)`` of a model with stable zero dynamics on the grid: the BDF2 of
    :func:`.zerodynamics.causal_bdf2` (its ``coefficients``) step by step in the compiled kernel of
    :mod:`.zero_dynamics_kernel`, the model at each point from its ``_zd_point_n``, from η(t0) =
    ``eta0`` (on the slow manifold where ``quasi_static``); None where it is not switched on or
    does not apply (as :func:`algebraic_inverse`); ``held``: the feasibility codes of the points
    where a step had no solution and η was held (None: none). Errors are raised as the NumPy
    solver raises them."""
    entry = _applicable(problem, "NUMBA_ZERO_DYNAMICS")
    if entry is None:
        return None
    if not numba_available():       # (the kernel needs it before the point function is compiled)
        entry["fn"] = False
        return None
    k = _zd_kernel()
    module, t, options = problem.module, problem.t, problem.options
    n = t.shape[0]
    YT = np.ascontiguousarray(np.concatenate(problem.Yt, axis=0).T, dtype=float)
    WT = np.ascontiguousarray(_known_rows(problem.W, n).T)
    p = np.asarray(problem.one_set, dtype=float)
    tear = np.array(module._ZD_TEAR_START, dtype=float)
    d, nx, q = len(module.ETA), len(module.STATES), len(module.INPUTS)
    ETA, X, U = np.empty((n, d)), np.empty((n, nx)), np.empty((n, q))
    stats, info, held = np.zeros(3), np.zeros(2), np.zeros(n)
    a0, a1, a2, c = (np.ascontiguousarray(v, dtype=float) for v in coefficients)
    run = k.ZeroDynamicsRun(t=np.ascontiguousarray(t, dtype=float), YT=YT, WT=WT, P=p,
                            eta0=np.ascontiguousarray(eta0, dtype=float), tear=tear, a0=a0, a1=a1, a2=a2, c=c,
                            ETA=ETA, X=X, U=U, stats=stats, info=info, HELD=held)
    opts = k.ZeroDynamicsOptions(tol=float(options.tol), max_iter=int(options.max_iterations),
                                 slow_manifold=bool(quasi_static))
    ran, status = jit_call(entry, "fn", module._zd_point_n, lambda fn: k.causal_bdf2(fn, run, opts),
                           signature=k.SIG_POINT)
    if not ran:
        return None
    _raise_for(module, k, status, info, options.max_iterations)
    if n > 1 and np.all(held[1:] != 0):
        plural = "s" if options.max_iterations != 1 else ""
        raise ZeroDynamicsError("the causal solution of the zero dynamics does not converge at any step "
                                f"({options.max_iterations} Newton iteration{plural} per step)")
    method = "BDF2 step by step, one compiled loop (numba)"
    if held.any():
        method += f", {int(np.count_nonzero(held))} points held where a step has no solution"
    return ETA.T, X.T, U.T, (held.astype(np.int8) if held.any() else None), {
        "iterations": int(stats[k.ST_ITERATIONS]), "evaluations": int(stats[k.ST_EVALUATIONS]),
        "jacobians": int(stats[k.ST_JACOBIANS]), "method": method}


def _raise_for(module, k, status: int, info: np.ndarray, max_iter: int) -> None:
    """The kernel's error ``status`` (``info``: the time, the point function's code) as the
    NumPy solver raises it."""
    if status == k.OK:
        return
    when = f"t = {info[0]:.6g} s"
    if status == k.E_POINT:
        code = int(info[1])
        if code < 0:
            where = getattr(module, "SINGULAR_WHERE", ())
            cause = f": beta vanishes where {'; '.join(where)}" if where else ""
            raise ZeroDynamicsError(f"the zero dynamics are not finite at {when} (the decoupling matrix beta "
                                    f"is singular there{cause}; the input cannot be computed from eq. (3.9))")
        raise SimulationError(f"the Newton solve of {module._ZD_TORN_BLOCKS[code - 1]} does not converge "
                              f"at {when}")
    if status == k.E_NONFINITE:
        raise ZeroDynamicsError(f"the zero dynamics are not finite at {when} (the inverse coordinate change "
                                "or (3.9) breaks down there)")
    if status == k.E_SINGULAR:
        raise ZeroDynamicsError(f"the Newton matrix of the zero dynamics is singular at {when}")
    raise ZeroDynamicsError(f"the causal solution of the zero dynamics does not converge at {when} "
                            f"({max_iter} Newton iteration{'s' if max_iter != 1 else ''} per step)")


def inverse_outputs(problem: InverseProblem, x: np.ndarray, u: np.ndarray):
    """The forward model's outputs h(x, u) on the grid from the compiled loop ``_outputs_grid_n``
    where the module's compiled flavour runs and has one (``NUMBA_OUTPUTS``); None otherwise (the
    caller takes ``_outputs``). ``x``, ``u``: (rows, N), or (rows, n_sets, N) for a batch (each
    set's parameters from the problem)."""
    module, t = problem.module, problem.t
    if not getattr(module, "NUMBA_OUTPUTS", False):
        return None
    entry = _inverse_entry(module, problem.options.force)
    if entry is None:
        return None
    n = t.shape[0]
    sets = parameter_sets(problem)
    if x.ndim == 2:
        x, u = x[:, None], u[:, None]
    X = np.ascontiguousarray(x.swapaxes(0, 1), dtype=float)       # (n_sets, rows, N)
    U = np.ascontiguousarray(u.swapaxes(0, 1), dtype=float)
    w = _known_rows(problem.W, n)
    y = np.empty((sets.shape[0], len(module.OUTPUTS) + len(module.EXTRA_OUTPUTS), n))
    if not _per_set(entry, "outputs", module._outputs_grid_n, sets,
                    lambda fn, j, p: fn(t, X[j], U[j], w, p, y[j])):
        return None
    return _batched(y, problem)
