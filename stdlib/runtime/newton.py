"""Newton's method for the torn blocks of generated code, vectorised over the points, and forward
differences for right-hand sides without an analytic Jacobian."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..common import SimulationError
from .linalg import solve_small
from .newton_fallback import solve_from_start

#: relative step of the forward differences of :func:`numeric_jacobian`
DIFFERENCE_STEP = 1e-7
#: halvings of a Newton step that makes the residual worse, at most
MAX_HALVINGS = 6
#: a residual may grow by this fraction (rounding) before the step counts as worse
GROWTH_SLACK = 1e-12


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


class PointwiseGuess(dict):
    """The warm starts of an inverse run, whose torn blocks may fail at some points of the grid:
    :func:`newton` gives NaN there (ψ⁻¹ or (3.9) has no solution at those points, which the run
    reports as infeasible) instead of an error, also at a call's one time point (a step of the zero
    dynamics), and records the points in ``failed`` (label -> mask)."""

    def __init__(self):
        super().__init__()
        self.failed: dict = {}


@dataclass(frozen=True)
class _Solve:
    """One call of :func:`newton`: the block's function, the warm starts, the time and the label
    for messages, the tolerance and the iteration limit."""
    fn: Callable
    guess: dict | None
    t: object
    label: str
    tol: float
    maxiter: int


class NewtonFailure(SimulationError):
    """Newton's iteration stopped (a singular matrix, or no convergence) with its message; never
    leaves :func:`newton` (the command line reports SimulationError by name)."""


def newton(fn: Callable, start, guess: dict | None, t, label: str, tol: float = 1e-10, maxiter: int = 50):
    """Vectorised damped Newton: ``fn(*tears) -> (residuals, jacobian)``; returns the tears.

    ``start``: the block's start values (the unknowns' start attributes). ``guess``: the warm
    starts of one simulation call (``label`` -> the last solution of that block), or None: the
    last solution is the guess when the next call has the same shape (the previous time point,
    or the previous iterate of a trajectory), and it is stored back into ``guess``. Converged
    when every step is below ``tol`` relative to the unknown's size. A solve from the start
    values (no warm start) that is singular or does not converge is tried again from the start
    values by :func:`.newton_fallback.solve_from_start` (scipy's MINPACK solvers), with a
    warning; otherwise, or when that fails too, a ``SimulationError`` names the block, the time
    and the residual (or the singular matrix).
    """
    solve = _Solve(fn, guess, t, label, tol, maxiter)
    z, res, jac, shape, warm = _first_iterate(fn, start, guess, label)
    try:
        return _iterate(solve, z, res, jac, shape)
    except NewtonFailure as failure:
        cause = str(failure)
        if warm or isinstance(guess, PointwiseGuess):
            raise SimulationError(cause) from None
    found = solve_from_start(fn, start, shape, cause)
    z, res, jac, shape, _ = _first_iterate(fn, found, None, label)
    try:
        return _iterate(solve, z, res, jac, shape)
    except NewtonFailure as polish:
        raise SimulationError(f"{cause}; scipy.optimize.root from the start values finds a point that "
                              f"Newton's method does not confirm ({polish})") from None


def _iterate(solve: _Solve, z: list, res, jac, shape: tuple):
    """Newton's iteration from ``z`` (its residuals and Jacobian ``res``, ``jac``)."""
    fn, guess, t, label, tol = solve.fn, solve.guess, solve.t, solve.label, solve.tol
    pointwise = isinstance(guess, PointwiseGuess)
    sizes = np.full(shape, np.inf)
    for _ in range(solve.maxiter):
        # res, jac: at z (the evaluation at the accepted trial point of the previous iteration)
        res = np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res])
        step = _step(res, jac, shape, label, t, pointwise)
        z, res, jac, factor = _damped(fn, z, step, res, shape, tol)
        sizes = np.max([np.broadcast_to(np.abs(factor * si) / (1.0 + np.abs(zi)), shape) for si, zi in zip(step, z)],
                       axis=0) if z else np.zeros(shape)
        with np.errstate(invalid="ignore"):
            counted = np.where(np.isfinite(sizes), sizes, 0.0) if pointwise else sizes
            size = float(np.max(counted)) if sizes.size else 0.0
        if not np.isfinite(size):
            break
        if size < tol and (not pointwise or np.all(np.isfinite(sizes))):
            if guess is not None:
                guess[label] = tuple(z)
            return z
        if pointwise and size < tol:
            break
    if pointwise and (np.any(sizes < tol) or np.size(t) == 1):
        # NaN where it did not converge; at one time point (a step of the zero dynamics) also where
        # it converges for no parameter set: the step is held there. A call over several points
        # that converges at none is an error (a run where the block converges nowhere)
        return _without_failed(guess, label, z, ~(sizes < tol))
    res, _ = fn(*z)
    worst = max(float(np.nanmax(np.abs(np.asarray(r, dtype=float)))) if np.size(r) else 0.0 for r in res)
    raise NewtonFailure(f"the Newton solve of {label} does not converge at t = {_times(t)} "
                        f"(residual {worst:.3g} after {solve.maxiter} iterations)")


def _without_failed(guess: PointwiseGuess, label: str, z: list, failed: np.ndarray) -> list:
    """The solution with NaN at the points where the Newton solve did not converge, which are
    recorded in ``guess.failed[label]``."""
    earlier = guess.failed.get(label)
    # the masks of one block are merged where they are over the same points; a call over another
    # window of the grid (the zero dynamics' segments) replaces it (only the labels are reported)
    same = earlier is not None and np.shape(earlier) == np.shape(failed)
    guess.failed[label] = failed | earlier if same else failed
    return [np.where(failed, np.nan, zi) for zi in z]


def _first_iterate(fn: Callable, start, guess: dict | None, label: str):
    """``(z, residuals, jacobian, shape, warm)`` at the first iterate: the shape of the problem
    from the residual at the start values; the last solution is the better guess when it has that
    shape (the previous time point or trajectory iterate: ``warm`` is then True)."""
    start = [np.asarray(g, dtype=float) for g in start]
    res, jac = fn(*start)
    shape = np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res])[0].shape
    last = guess.get(label) if guess is not None else None
    if last is not None and all(np.shape(v) == shape for v in last):
        z = [np.array(v, dtype=float) for v in last]
        res, jac = fn(*z)
        return z, res, jac, shape, True
    z = [np.broadcast_to(v, shape).astype(float) for v in start]
    return z, res, jac, shape, False


def _step(res: list, jac, shape: tuple, label: str, t, pointwise: bool) -> list:
    """The Newton step −J⁻¹ r at every point (a singular J with finite entries is an error; for one
    unknown, a zero derivative where the residual is not zero, unless ``pointwise``)."""
    n = len(res)
    if n == 1:
        d = np.asarray(jac[0][0], dtype=float)
        with np.errstate(all="ignore"):
            step = -res[0] / d
        if not pointwise and not np.all(np.isfinite(step)) and np.any((d == 0) & np.isfinite(res[0]) & (res[0] != 0)):
            raise NewtonFailure(f"the Newton solve of {label} is singular at t = {_times(t)}")
        return [np.broadcast_to(step, shape)]
    J = np.empty((n, n) + shape)
    for i in range(n):
        for j in range(n):
            J[i, j] = jac[i][j]
    R = np.stack(res)
    sol = solve_small(J, -R[:, None])[:, 0]
    if not np.all(np.isfinite(sol)) and np.all(np.isfinite(J)) and np.all(np.isfinite(R)):
        raise NewtonFailure(f"the Newton solve of {label} is singular at t = {_times(t)}")
    return [sol[k] for k in range(n)]


def _residual_size(res) -> np.ndarray:
    return np.max(np.abs(np.stack(np.broadcast_arrays(*[np.asarray(r, dtype=float) for r in res]))), axis=0)


def _damped(fn: Callable, z: list, step: list, res: list, shape: tuple, tol: float):
    """``(trial, residuals, jacobian, factor)``: the step halved, point by point, where it makes
    the residual worse or undefined (at most MAX_HALVINGS times)."""
    before = _residual_size(res)
    factor = np.ones(shape)
    for _ in range(MAX_HALVINGS):
        trial = [zi + factor * si for zi, si in zip(z, step)]
        with np.errstate(all="ignore"):
            res, jac = fn(*trial)
            after = _residual_size(res)
        bad = ~np.isfinite(after) | (after > before * (1 + GROWTH_SLACK)) & (after > tol)
        if not np.any(bad):
            break
        factor = np.where(bad, 0.5 * factor, factor)
    return trial, res, jac, factor


def _times(t) -> str:
    """``t`` for a message: one time, or the span of a grid."""
    arr = np.atleast_1d(np.asarray(t, dtype=float))
    if arr.size == 1:
        return f"{arr[0]:.6g} s"
    return f"{arr.min():.6g}..{arr.max():.6g} s"
