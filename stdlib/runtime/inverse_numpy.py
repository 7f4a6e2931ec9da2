"""The NumPy passes of inverse models: the zero dynamics (3.10) solved on the whole grid at once.

Each function evaluates the generated module's ``_states`` (ψ⁻¹), ``_inputs`` (3.9),
``_zero_dynamics`` and ``_zd_jacobian`` vectorised over the grid (and over a batch of parameter
sets) and hands them to a solver of :mod:`.zerodynamics`. η has the shape (d, B, N) there: B
parameter sets (1 without a batch), N grid points.
"""
from __future__ import annotations

import numpy as np

from . import zerodynamics as zd
from .inverse_problem import InverseProblem, states_and_inputs
from .newton import DIFFERENCE_STEP, PointwiseGuess, newton, numeric_jacobian

#: Newton iterations for the start on the slow manifold, at most, and their tolerance
QUASI_STATIC_ITERATIONS = 30
QUASI_STATIC_TOL = 1e-12


def shaped(problem: InverseProblem, eta_arr: np.ndarray) -> np.ndarray:
    """η (d, B, N) in the shape the module's functions take: (d, N) without a batch."""
    return eta_arr if problem.n_batch is not None else eta_arr[:, 0, :]


def _unshaped(problem: InverseProblem, a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a if problem.n_batch is not None else a[..., None, :]


def quasi_static_start(problem: InverseProblem, e0: np.ndarray) -> np.ndarray:
    """η(t0) on the slow manifold, s(η, Y(t0)) = 0, when Newton finds it (else the given guess
    ``e0`` (d, B)): a stable, stiff zero dynamics then starts without an artificial transient."""
    module, t, P, guess = problem.module, problem.t, problem.P, problem.guess
    Y0 = tuple(arr[..., :1] for arr in problem.Yt)
    W0 = tuple(v[..., :1] if np.ndim(v) else v for v in problem.W)
    batch = problem.n_batch is not None
    eta = (e0.copy() if batch else e0[:, 0].copy())[..., None]
    previous = None
    for _ in range(QUASI_STATIC_ITERATIONS):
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
        if zd.newton_converged(size, previous, QUASI_STATIC_TOL):
            out = eta[..., 0]
            return out if batch else out[:, None]
        previous = size
    return e0


def initial_eta(problem: InverseProblem, e0: np.ndarray) -> np.ndarray:
    """η(t0) (d, B) where the model's initial conditions fix it: the module's ``_initial_residuals``
    (the initial equations and fixed start values the prescribed outputs leave in force, listed in
    ``ETA_INITIAL``) are zero at t0, with x = ψ⁻¹(Y(t0), η) and u from (3.9); Newton from ``e0``."""
    module, t, P, guess = problem.module, problem.t, problem.P, problem.guess
    Y0 = tuple(arr[..., :1] for arr in problem.Yt)
    W0 = tuple(v[..., :1] if np.ndim(v) else v for v in problem.W)
    batch = problem.n_batch is not None
    d = len(module.ETA)

    def residuals(eta):
        x = module._states(t[:1], Y0, eta, W0, P, guess)
        u = module._inputs(t[:1], Y0, x, W0, P, guess)
        return np.asarray(module._initial_residuals(t[:1], x, u, W0, P, None, guess), dtype=float)

    def fn(*etas):
        eta = np.stack(etas)
        with np.errstate(all="ignore"):
            r, J = residuals(eta), numeric_jacobian(residuals, eta)
        return [r[i] for i in range(d)], [[J[i, j] for j in range(d)] for i in range(d)]

    start = (e0 if batch else e0[:, :1])[..., None]
    eta = np.stack(newton(fn, [start[i] for i in range(d)], None, t[0], "the initial conditions of eta"))
    return eta[..., 0] if batch else eta[:, :, 0]


def picard(problem: InverseProblem, eta0: np.ndarray | None, lin) -> tuple[np.ndarray, dict]:
    """η (d, B, N) by the Picard iteration (3.13)-(3.14) around the run's operating point ``lin``
    (a :class:`.zd_class.RunLinearisation`) from ``eta0`` (d, B), None: the bounded solution."""
    module, options = problem.module, problem.options

    def s_fn(eta_arr):
        x, u = states_and_inputs(problem, shaped(problem, eta_arr))
        return _unshaped(problem, module._zero_dynamics(problem.t, problem.Yt, x, u, problem.W, problem.P))

    settings = zd.PicardSettings(eta0=eta0, iterations=options.iterations, tol=options.tol,
                                 max_iter=options.max_iterations, linear=bool(module.ZD_LINEAR),
                                 keep_iterates=options.keep_iterates)
    return zd.picard(s_fn, problem.t, lin.eta_op, lin.A, settings)


def causal_bdf2(problem: InverseProblem, e0: np.ndarray, restarts: list) -> zd.CausalSolution:
    """η (d, B, N) of stable zero dynamics by BDF2 on the grid, all steps at once where that
    converges (restarting with an implicit Euler step at the indices ``restarts``), the points
    where a step has no solution held (:func:`.zerodynamics.causal_bdf2`)."""
    own = problem._replace(guess=PointwiseGuess())    # (the one-point solves keep their own warm starts)

    def s_and_jac(eta_arr, window):
        sub = _window(problem if window.stop - window.start > 1 else own, window)
        return _s_and_jacobian(sub, eta_arr)

    return zd.causal_bdf2(s_and_jac, problem.t, e0, tol=problem.options.tol,
                          max_iter=problem.options.max_iterations, restarts=restarts)


def _window(problem: InverseProblem, window: slice) -> InverseProblem:
    """The problem on the grid points ``window`` (the whole problem where it is the whole grid)."""
    if window.start == 0 and window.stop >= problem.t.size:
        return problem
    return problem._replace(t=problem.t[window], Yt=tuple(arr[..., window] for arr in problem.Yt),
                            W=tuple(v[..., window] if np.ndim(v) else v for v in problem.W))


def _s_and_jacobian(problem: InverseProblem, eta_arr: np.ndarray) -> tuple:
    """s (d, B, n) and ds/dη (d, d, B, n) at η (d, B, n); non-finite where the model is not
    defined there. ds/dη by forward differences of s at the points where its expression is not
    finite but s is (a power such as |ω|^1.8 at ω = 0: the derivative of the expression is 0·∞)."""
    module, t, Yt, W, P, n_batch = problem.module, problem.t, problem.Yt, problem.W, problem.P, problem.n_batch
    x, u = states_and_inputs(problem, shaped(problem, eta_arr))
    S = _unshaped(problem, module._zero_dynamics(t, Yt, x, u, W, P))
    J = np.asarray(module._zd_jacobian(t, Yt, x, u, W, P), dtype=float)
    if J.ndim == 2:               # constant in time (e.g. eta' = 1): give it the time axis
        J = J[:, :, None, None] if n_batch is not None else J[:, :, None]
    J = J if n_batch is not None else J[:, :, None, :]
    d = eta_arr.shape[0]
    J = np.broadcast_to(J, (d, d) + eta_arr.shape[1:])
    gap = ~np.all(np.isfinite(J), axis=(0, 1)) & np.all(np.isfinite(np.broadcast_to(S, eta_arr.shape)), axis=0)
    if gap.any():
        J = np.array(J)
        for j in range(d):
            h = DIFFERENCE_STEP * np.maximum(1.0, np.abs(eta_arr[j]))
            moved = eta_arr.copy()
            moved[j] += h
            xj, uj = states_and_inputs(problem, shaped(problem, moved))
            Sj = _unshaped(problem, module._zero_dynamics(t, Yt, xj, uj, W, P))
            J[:, j] = np.where(gap, (Sj - S) / h, J[:, j])
    return S, J


def causal_ivp(problem: InverseProblem, e0: np.ndarray) -> tuple[np.ndarray, dict]:
    """η (d, B, N) by a scipy ODE solver (``options.method``) on Y_d interpolated in time."""
    module, t, n_batch = problem.module, problem.t, problem.n_batch

    def s_at(tau, y, b):
        Yi = tuple(np.array([np.interp(tau, t, row)
                             for row in arr.reshape(arr.shape[0], -1, len(t))[:, b if n_batch else 0]])
                   for arr in problem.Yt)
        Wi = tuple(np.interp(tau, t, v) if np.ndim(v) else v for v in problem.W)
        Pi = tuple(v.reshape(-1)[b] if isinstance(v, np.ndarray) else v for v in problem.P)
        xi = module._states(tau, Yi, y, Wi, Pi, problem.guess)
        ui = module._inputs(tau, Yi, xi, Wi, Pi, problem.guess)
        return module._zero_dynamics(tau, Yi, xi, ui, Wi, Pi)

    return zd.causal_ivp(s_at, t, e0, method=problem.options.method)
