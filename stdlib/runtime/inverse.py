"""Inverse dynamic simulation (thesis section 3.3): the choice of solver for one run.

Without zero dynamics, x = ψ⁻¹(Y) and u from (3.9) in one pass over the grid. With zero dynamics
η′ = s(η, Y_d) (3.10): stable ones causally by BDF2 (from η0 where it is given or where the
model's initial equations fix it, else from the slow manifold at t0), unstable or linear ones by
the Picard iteration (3.13)-(3.14), or a scipy solver named by ``method``. Each runs compiled
(numba) where the module has the flavour and it is switched on or asked for
(:mod:`.inverse_compiled`), else on the NumPy passes (:mod:`.inverse_numpy`).
"""
from __future__ import annotations

import time as _time

import numpy as np

from ..common import SimulationError, ZeroDynamicsError
from . import (external_objects, feasibility, inverse_compiled, inverse_delays, inverse_hybrid, inverse_numpy, zd_class,
               zerodynamics)
from .inverse_problem import InverseOptions, InverseProblem, check_finite, first_bad_times, inverse_result
from .inverse_problem import prepare_inverse
from .inverse_problem import states_and_inputs
from .forward_problem import undefined_with
from .linalg import solve_decoupling
from .newton import PointwiseGuess
from .result import Result

#: the solver methods of the zero dynamics that may run compiled (None: the default, BDF2)
COMPILED_BDF2_METHODS = (None, "bdf2", "compiled")
#: the solver methods of the zero dynamics that run BDF2 on the NumPy passes
NUMPY_BDF2_METHODS = (None, "bdf2", "numpy", "compiled")
#: why a run asked to be compiled took the NumPy passes after the compiled loop
NOT_FINITE = ("the compiled loop gives values that are not finite; the NumPy passes locate what is undefined "
              "there")


def simulate_inverse(module, t, Y, p=None, eta0=None, w=None, **options) -> Result:
    """Inverse dynamic simulation of a generated inverse module over the grid ``t`` for the
    prescribed outputs ``Y`` (dict name -> (r + 1, len(t))), from η(t0) = ``eta0``; the options
    are those of :class:`InverseOptions`."""
    with external_objects.scope() as made:
        return external_objects.released(_simulate(module, t, Y, p, eta0, w, options), made)


def _simulate(module, t, Y, p, eta0, w, options: dict) -> Result:
    started = _time.perf_counter()
    stats: dict = {"wall_time": 0.0}
    w = inverse_delays.with_delays(module, t, Y, p, w)     # delays of known signals: their values first
    if getattr(module, "HYBRID", False):       # when-clauses on known signals: their variables first
        w = inverse_hybrid.with_discrete(module, t, Y, p, w)
    try:
        problem = prepare_inverse(module, t, Y, p, w, InverseOptions.of(options))
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            held = None
            if module.ETA:
                eta, x, u, held = _with_zero_dynamics(problem, eta0, stats)
            else:
                eta, (x, u) = None, _algebraic(problem, stats)
            feasible = feasibility.assess(module, x, u, held)
            if held is not None and held.any() and problem.options.strict:
                where = first_bad_times(problem.t, np.where(held != 0, np.nan, 0.0))
                raise ZeroDynamicsError(f"the zero dynamics have no solution at {where}: "
                                        + feasibility.REASONS[int(held[held != 0].flat[0])])
            unsolved = feasible.unsolved
            n_unsolved = int(np.count_nonzero(unsolved))
            if problem.options.strict or (n_unsolved and np.any(np.all(unsolved, axis=-1))):
                check_finite(problem, x, u)    # (a run without a solution anywhere has nothing to hold)
            if n_unsolved:
                eta, x, u = _continued(feasible, eta, x, u)
            y = _outputs(problem, x, u, stats)
    except ArithmeticError as err:       # plain floats: 1/r with r = 0 raises, as arrays would not
        raise SimulationError(undefined_with(module, p, err)) from None
    stats["wall_time"] = _time.perf_counter() - started
    stats.setdefault("steps", len(problem.t))
    stats["infeasible_points"] = n_unsolved
    if n_unsolved and problem.n_batch is None:
        stats["infeasible"] = feasibility.describe(module, problem.t, feasible,
                                                   (problem.t, x, u, problem.W, problem.P),
                                                   tuple(getattr(problem.guess, "failed", ())))
    return inverse_result(problem, (eta, x, u, y), stats, feasible)


def _continued(feasible: feasibility.Feasibility, eta, x, u) -> tuple:
    """The run through the points where ψ⁻¹ has no solution (η, x and u held there) or (3.9) has
    none (u held; x is what produces the outputs there): the run goes on (called where there are
    such points)."""
    no_states = feasible.reason == feasibility.PSI_UNSOLVABLE
    return (feasibility.hold(eta, no_states), feasibility.hold(x, no_states),
            feasibility.hold(u, feasible.unsolved))


def _algebraic(problem: InverseProblem, stats: dict) -> tuple:
    """x and u without zero dynamics: the compiled loop, or one vectorised pass. Where the loop
    gives a value that is not finite (x, alpha or beta), the NumPy passes run instead: they locate
    what is undefined (a parameter the model divides by, as an error naming it) or give the
    points without a solution, as a run without numba would."""
    compiled = None
    if problem.options.method != "numpy":
        compiled = inverse_compiled.algebraic_inverse(problem)
        if compiled is not None and not all(np.isfinite(a.sum()) for a in compiled):
            compiled = None          # (a sum overflowing to inf as well: then the NumPy passes run, the same rows)
            stats["not_compiled"] = NOT_FINITE
    if compiled is None:
        stats.update(method="algebraic (no zero dynamics): one vectorised pass", steps=1)
        return states_and_inputs(problem, ())
    x, alpha, beta = compiled
    y_r = np.stack([arr[-1] for arr in problem.Yt])
    u = solve_decoupling(beta, (y_r if problem.n_batch is None else y_r[:, None]) - alpha, problem.t)
    stats.update(method="algebraic (no zero dynamics): one compiled loop (numba)", steps=1)
    return x, u


def _with_zero_dynamics(problem: InverseProblem, eta0, stats: dict) -> tuple:
    """η, x and u with zero dynamics (see the module docstring for the choice of solver)."""
    module, method = problem.module, problem.options.method
    B = problem.n_batch or 1
    d = len(module.ETA)
    if eta0 is None:
        e0 = np.asarray(module.ETA_OPERATING_POINT, dtype=float)[:, None] * np.ones((1, B))
        if getattr(module, "ETA_INITIAL", ()):          # the model's initial conditions fix eta(t0)
            e0 = inverse_numpy.initial_eta(problem, e0)
            eta0 = e0
    else:
        e0 = np.asarray(eta0, dtype=float).reshape(d, -1) * np.ones((1, B))
    lin = zd_class.compiled_point(module)
    if method in (None, "picard"):        # the run's own operating point (see zd_class)
        lin = zd_class.for_run(problem)
        stats["zero_dynamics"], stats["zd_eigenvalues"] = lin.describe(), lin.eigenvalues
        if lin.along is not None:
            stats["zd_eigenvalues_along"] = lin.along
    cls = lin.run_class if method is None else module.ZD_CLASS
    quasi_static = eta0 is None and cls == "stable" and not module.ZD_LINEAR
    # linear zero dynamics by Picard (exact in their modes), but causally where eta' does not
    # depend on eta (the integral of an output: a motor's angle, thesis example 3.4) or an
    # eigenvalue is on the imaginary axis: no non-causal solution is bounded there
    integral = not np.any(np.asarray(module.ZD_MATRIX, dtype=float))
    noncausal = (module.ZD_LINEAR and not integral and cls != "marginal") or cls == "unstable" or method == "picard"
    causal = method == "causal" or not noncausal
    if method == "causal":
        method = "bdf2"
    restarts = _restarts(problem)
    if causal and method in COMPILED_BDF2_METHODS and problem.one_set is not None:
        compiled = inverse_compiled.zero_dynamics_inverse(problem, e0[:, 0], quasi_static,
                                                          zerodynamics.bdf2_coefficients(problem.t, restarts))
        if compiled is not None:
            eta, x, u, held, info = compiled
            if problem.n_batch == 1:      # the batch axis back: (rows, 1, n_times)
                eta, x, u = eta[:, None], x[:, None], u[:, None]
                held = None if held is None else held[None]
            stats.update(info)
            return eta, x, u, held
    if quasi_static:
        e0 = inverse_numpy.quasi_static_start(problem, e0)
    if not causal:
        eta_arr, info = inverse_numpy.picard(problem, None if eta0 is None else e0, lin)
    elif method in NUMPY_BDF2_METHODS:
        solution = inverse_numpy.causal_bdf2(problem, e0, restarts)
        stats.update(solution.info)
        eta = inverse_numpy.shaped(problem, solution.eta)
        x, u = states_and_inputs(problem, eta)
        return eta, x, u, _held_reasons(problem, solution)
    else:
        eta_arr, info = inverse_numpy.causal_ivp(problem, e0)
    stats.update(info)
    eta = inverse_numpy.shaped(problem, eta_arr)
    x, u = states_and_inputs(problem, eta)
    return eta, x, u, None


def _held_reasons(problem: InverseProblem, solution) -> np.ndarray | None:
    """The reason codes of the points where the BDF2 step had no solution (η held there), from
    the states and inputs at the step's last Newton iterate; None where no point was held."""
    held = solution.held if problem.n_batch is not None else solution.held[0]
    if not held.any():
        return None
    tried = inverse_numpy.shaped(problem, solution.attempt)
    x, u = states_and_inputs(problem._replace(guess=PointwiseGuess()), tried)
    return feasibility.held_reasons(held, x, u)


def _restarts(problem: InverseProblem) -> list:
    """The grid indices where a discrete known input (the gear) changes: s(η, Y) jumps there,
    and BDF2 restarts with an implicit Euler step."""
    restarts = set()
    for name, v in zip(problem.module.KNOWN, problem.W):
        if name in problem.module.DISCRETE and np.ndim(v) == 1:
            restarts.update((np.nonzero(np.diff(v) != 0)[0] + 1).tolist())
    return sorted(restarts)


def _outputs(problem: InverseProblem, x, u, stats: dict):
    """The forward model's outputs on the grid: from the compiled loop where the run was
    compiled, else the NumPy pass (and the reason where ``method="compiled"`` did not apply)."""
    y = None
    reason = stats.pop("not_compiled", None)
    if "compiled" in stats.get("method", ""):       # (one parameter set, or a batch set by set)
        y = inverse_compiled.inverse_outputs(problem, x, u)
    elif problem.options.force:
        stats["method"] += f" (not compiled: {reason or inverse_compiled.inverse_unavailable_reason(problem.module)})"
    if y is None:
        y = problem.module._outputs(problem.t, x, u, problem.W, problem.P, None, problem.guess)
    return y
