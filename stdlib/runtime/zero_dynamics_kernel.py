"""numba kernel of :mod:`mdlsim.stdlib.fastode` for stable zero dynamics (imported only when asked for).

``causal_bdf2`` integrates η′ = s(η, Y_d) (eq. 3.10) causally on the grid with the variable-step
BDF2 formula of :func:`mdlsim.stdlib.zerodynamics.causal_bdf2` (the same coefficients, the same implicit
Euler restarts where a gear changes), but step by step: at each grid point a small Newton solves
a0 η_n + a1 η_{n-1} + a2 η_{n-2} = c s(η_n), starting from the linear extrapolation of the last two
points. Its Jacobian a0 I − c ∂s/∂η takes ∂s/∂η by forward differences and keeps it from step to
step while the iteration contracts well (a simplified Newton, as implicit Runge-Kutta codes do);
it stops on the test of :func:`mdlsim.stdlib.zerodynamics.newton_converged`. The solution of the
discrete equations is the one the NumPy solver finds (all steps at once), to the tolerance.

The model comes in as a numba first-class function value, the generated module's ``_zd_point_n``
(x, u and s at one point, see ``mdlsim.compiler.codegen.inverse``), so this kernel is compiled once for
every model and cached next to this file.
"""
from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np
from numba import njit
from numba import types as T
from numba.core.errors import NumbaExperimentalFeatureWarning

warnings.filterwarnings("ignore", category=NumbaExperimentalFeatureWarning, module=__name__)

F8 = T.float64
A1 = T.float64[::1]
A2 = T.float64[:, ::1]

#: ``_zd_point_n(t, Yk, wk, P, eta, tear, x, u, s) -> status``
SIG_POINT = T.int64(F8, A1, A1, A1, A1, A1, A1, A1, A1)

# status codes (``info`` holds the time, and for E_POINT the point function's own code)
OK, E_POINT, E_NONFINITE, E_NEWTON, E_SINGULAR = 0, 1, 2, 3, 4
#: the reasons of the points where a step has no solution (HELD; the codes of the feasibility module)
H_PSI, H_BETA, H_NO_STEP = 1.0, 2.0, 4.0
# indices into the statistics array
ST_ITERATIONS, ST_EVALUATIONS, ST_JACOBIANS = range(3)

#: the relative step of the forward differences of ∂s/∂η (at least this absolute one)
DIFFERENCE_STEP = 1e-7
#: the Newton iteration on the slow manifold at t0: most iterations and its tolerance
MANIFOLD_ITERATIONS = 30
MANIFOLD_TOL = 1e-12
#: a contraction rate below which the estimate rho / (1 - rho) · size of the remaining error holds
RHO_CONVERGENT = 0.5
#: an old Jacobian is replaced when a Newton step shrinks by less than this factor
SLOW_CONTRACTION = 0.1


class ZeroDynamicsRun(NamedTuple):
    """The arrays of one run of :func:`causal_bdf2`: the grid ``t``; the outputs with their
    derivatives ``YT`` and the known inputs ``WT``, one row per grid point; the parameters ``P``;
    η(t0) ``eta0`` (the guess where the run starts on the slow manifold); the torn variables'
    start values ``tear``; the BDF2 coefficients ``a0``..``c`` of each step; and what the kernel
    fills: η, x and u on the grid (rows of ``ETA``, ``X``, ``U``), the counters ``stats`` (ST_*),
    ``info`` [time, the point function's code] of an error, ``HELD`` the reason (H_*) at each point
    where a step had no solution and η was held (0 elsewhere)."""

    t: np.ndarray
    YT: np.ndarray
    WT: np.ndarray
    P: np.ndarray
    eta0: np.ndarray
    tear: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    a2: np.ndarray
    c: np.ndarray
    ETA: np.ndarray
    X: np.ndarray
    U: np.ndarray
    stats: np.ndarray
    info: np.ndarray
    HELD: np.ndarray


class ZeroDynamicsOptions(NamedTuple):
    """The Newton tolerance, the most Newton iterations per step, and whether the run starts on the
    slow manifold s(η, Y(t0)) = 0 (from eta0 as the guess)."""

    tol: float
    max_iter: int
    slow_manifold: bool


@njit(inline="always")
def _solve(M, b, out):
    """``M out = b`` for a small matrix by Gaussian elimination with partial pivoting (M and b
    are overwritten); False when M is singular."""
    d = b.shape[0]
    for j in range(d):
        p = j
        for i in range(j + 1, d):
            if abs(M[i, j]) > abs(M[p, j]):
                p = i
        if not M[p, j] != 0.0:
            return False
        if p != j:
            for c in range(d):
                M[j, c], M[p, c] = M[p, c], M[j, c]
            b[j], b[p] = b[p], b[j]
        for i in range(j + 1, d):
            f = M[i, j] / M[j, j]
            for c in range(j, d):
                M[i, c] -= f * M[j, c]
            b[i] -= f * b[j]
    for j in range(d - 1, -1, -1):
        acc = b[j]
        for c in range(j + 1, d):
            acc -= M[j, c] * out[c]
        out[j] = acc / M[j, j]
    return True


@njit(inline="always")
def _converged(size, previous, tol):
    """:func:`mdlsim.stdlib.zerodynamics.newton_converged`."""
    rho = size / previous if previous > 0.0 else 1.0
    return size < tol or (rho < RHO_CONVERGENT and rho / (1.0 - rho) * size < tol)


@njit(inline="always")
def _finite(a):
    for v in a:
        if not math.isfinite(v):
            return False
    return True


@njit(inline="always")
def _difference_jacobian(point, at, e, s, scratch, J):
    """∂s/∂η at ``e`` by forward differences into J (s at e given; ``at`` = (t, Y, w, P, tear) the
    point function's other arguments, ``scratch`` = (e2, s2, x2, u2)); False when s is undefined
    nearby."""
    tk, Yk, wk, P, tear = at
    e2, s2, x2, u2 = scratch
    d = e.shape[0]
    for j in range(d):
        for i in range(d):
            e2[i] = e[i]
        h = DIFFERENCE_STEP * max(1.0, abs(e[j]))
        e2[j] = e[j] + h
        if point(tk, Yk, wk, P, e2, tear, x2, u2, s2) != 0 or not _finite(s2):
            return False
        for i in range(d):
            J[i, j] = (s2[i] - s[i]) / h
    return True


@njit(inline="always")
def _update(e, delta):
    """The iterate moved by the Newton step; the step's size relative to the iterate (max norm)."""
    size = 0.0
    for i in range(e.shape[0]):
        e[i] += delta[i]
        size = max(size, abs(delta[i]) / (1.0 + abs(e[i])))
    return size


@njit
def _slow_manifold(point, at, eta0, work, stats):
    """η(t0) on the slow manifold: Newton on s(η, Y(t0)) = 0 from the iterate ``e`` of ``work``
    (in place); the guess ``eta0`` stays where it fails. ``at`` = (t, Y, w, P, tear): the point
    function's other arguments."""
    tk, Yk, wk, P, tear = at
    e, s, x, u, G, delta, J, M, scratch = work
    d = e.shape[0]
    previous = 0.0
    for it in range(MANIFOLD_ITERATIONS):
        st = point(tk, Yk, wk, P, e, tear, x, u, s)
        stats[ST_EVALUATIONS] += 1
        if st != 0 or not _finite(s):
            break
        if not _difference_jacobian(point, at, e, s, scratch, J):
            break
        stats[ST_EVALUATIONS] += d
        for i in range(d):
            G[i] = -s[i]
        if not _solve(J, G, delta):
            break
        size = _update(e, delta)
        if not math.isfinite(size):
            break
        if _converged(size, previous, MANIFOLD_TOL):
            break
        previous = size
    if not _finite(e):
        e[:] = eta0


@njit(inline="always")
def _guess(t, ETA, a2, k, e):
    """The first iterate of step k: the linear extrapolation of the last two points, or the last
    point where BDF2 restarts (the first steps, a gear change: a2 = 0); whether it restarts."""
    restart = k < 2 or a2[k] == 0.0
    if restart:
        for i in range(e.shape[0]):
            e[i] = ETA[k - 1, i]
    else:
        r = (t[k] - t[k - 1]) / (t[k - 1] - t[k - 2])
        for i in range(e.shape[0]):
            e[i] = ETA[k - 1, i] + r * (ETA[k - 1, i] - ETA[k - 2, i])
    return restart


@njit(inline="always")
def _residual(coefficients, ETA, k, e, s, G):
    """G = a0 η_k + a1 η_{k-1} + a2 η_{k-2} − c s(η_k) at the iterate ``e`` (``coefficients`` =
    (a0, a1, a2, c) of step k)."""
    a0, a1, a2, c = coefficients
    for i in range(e.shape[0]):
        G[i] = a0 * e[i] + a1 * ETA[k - 1, i] - c * s[i]
        if k >= 2:
            G[i] += a2 * ETA[k - 2, i]


@njit(inline="always")
def _newton_system(a0, c, J, M, G):
    """The Newton matrix a0 I − c ∂s/∂η into M and the right-hand side −G."""
    for i in range(G.shape[0]):
        for j in range(G.shape[0]):
            M[i, j] = -c * J[i, j]
        M[i, i] += a0
        G[i] = -G[i]


@njit(inline="always")
def _keep_jacobian(have_jacobian, size, previous, fresh):
    """Whether ∂s/∂η stays for the next iteration: not after a slow contraction (the step shrank
    by less than SLOW_CONTRACTION) with an old Jacobian."""
    if previous > 0.0 and size > SLOW_CONTRACTION * previous and not fresh:
        return False
    return have_jacobian


@njit(inline="always")
def _fail(info, tk, status, code):
    """``status``, with the time ``tk`` and the point function's ``code`` into ``info``."""
    info[0] = tk
    if status == E_POINT:
        info[1] = code
    return status


@njit(inline="always")
def _at_solution(point, at, work, stats, info):
    """x, u and s at a step's solution (``work`` = (e, x, u, s), ``at`` = (t, Y, w, P, tear));
    ``(status, the point function's code)``: OK, or why they are not defined there."""
    tk, Yk, wk, P, tear = at
    e, x, u, s = work
    st = point(tk, Yk, wk, P, e, tear, x, u, s)
    stats[ST_EVALUATIONS] += 1
    if st != 0:
        return _fail(info, tk, E_POINT, st), st
    if not _finite(s):
        return _fail(info, tk, E_NONFINITE, 0), st
    return OK, st


@njit(inline="always")
def _held_reason(failed, st, x, u):
    """The feasibility code of a step without a solution (mdlsim's feasibility module): ψ⁻¹ has
    none at its last iterate (a torn block fails, x not finite), β is singular there (u not
    finite), or the iteration does not converge."""
    if failed == E_POINT and st > 0 or not _finite(x):
        return H_PSI
    if failed == E_POINT and st < 0 or not _finite(u):
        return H_BETA
    return H_NO_STEP


@njit(inline="always")
def _hold(point, run, k, work, reason):
    """Step k without a solution: η held at its value of k − 1 (x at it, u as at k − 1), the
    reason into HELD, and the step into k + 1 an implicit Euler step (the history is not smooth)."""
    t, YT, WT, P, tear, ETA, X, U = run.t, run.YT, run.WT, run.P, run.tear, run.ETA, run.X, run.U
    e, x, u, s = work
    e[:] = ETA[k - 1]
    run.HELD[k] = reason
    ETA[k] = e
    if point(t[k], YT[k], WT[k], P, e, tear, x, u, s) == 0 and _finite(x):
        X[k] = x
    else:
        X[k] = X[k - 1]
    U[k] = U[k - 1]
    if k + 1 < t.shape[0]:
        run.a0[k + 1], run.a1[k + 1], run.a2[k + 1], run.c[k + 1] = 1.0, -1.0, 0.0, t[k + 1] - t[k]


def kernel_signature():
    """The explicit signature of :func:`causal_bdf2` (the point function as a FunctionType)."""
    run = T.NamedTuple([A1, A2, A2, A1, A1, A1, A1, A1, A1, A1, A2, A2, A2, A1, A1, A1], ZeroDynamicsRun)
    options = T.NamedTuple([F8, T.int64, T.boolean], ZeroDynamicsOptions)
    return T.int64(T.FunctionType(SIG_POINT), run, options)


@njit(kernel_signature(), cache=True, nogil=True)
def causal_bdf2(point, run, options):
    """η, x and u on the grid ``run.t`` (rows of ``run.ETA``, ``run.X``, ``run.U``) from η(t0) =
    ``run.eta0`` (or from the slow manifold, see :class:`ZeroDynamicsOptions`); returns a status
    code (``run.info``: [time, the point function's code]). Each step is a simplified Newton
    iteration from the extrapolated guess, ∂s/∂η kept from step to step while it contracts well;
    a step without a solution holds η (``run.HELD``) and the next one is an implicit Euler step.
    (The loop passes plain arrays to its helpers, not records: that measured faster.)"""
    t, YT, WT, P, eta0, tear, a0, a1, a2, c, ETA, X, U, stats, info, _ = run
    d = eta0.shape[0]
    e, delta, G, s = eta0.copy(), np.empty(d), np.empty(d), np.empty(d)
    x, u, J, M = np.empty(X.shape[1]), np.empty(U.shape[1]), np.zeros((d, d)), np.empty((d, d))
    scratch = (np.empty(d), np.empty(d), np.empty(X.shape[1]), np.empty(U.shape[1]))
    if options.slow_manifold:
        _slow_manifold(point, (t[0], YT[0], WT[0], P, tear), eta0, (e, s, x, u, G, delta, J, M, scratch), stats)
    have_jacobian = False
    for k in range(t.shape[0]):
        if k > 0 and _guess(t, ETA, a2, k, e):
            have_jacobian = False       # s jumps here (a gear change): a new Jacobian
        fresh = False                   # J is ∂s/∂η at this step's first iterate
        previous = 0.0
        failed = OK if k == 0 else E_NEWTON
        for it in range(options.max_iter if k > 0 else 0):
            st = point(t[k], YT[k], WT[k], P, e, tear, x, u, s)
            stats[ST_EVALUATIONS] += 1
            stats[ST_ITERATIONS] += 1
            if st != 0:
                failed = _fail(info, t[k], E_POINT, st)
                break
            _residual((a0[k], a1[k], a2[k], c[k]), ETA, k, e, s, G)
            if not _finite(G):
                failed = _fail(info, t[k], E_NONFINITE, 0)
                break
            if not have_jacobian:
                if not _difference_jacobian(point, (t[k], YT[k], WT[k], P, tear), e, s, scratch, J):
                    failed = _fail(info, t[k], E_NONFINITE, 0)
                    break
                stats[ST_EVALUATIONS] += d
                stats[ST_JACOBIANS] += 1
                have_jacobian = fresh = True
            _newton_system(a0[k], c[k], J, M, G)
            if not _solve(M, G, delta):
                failed = _fail(info, t[k], E_SINGULAR, 0)
                break
            size = _update(e, delta)
            if not math.isfinite(size):
                failed = _fail(info, t[k], E_NONFINITE, 0)
                break
            if _converged(size, previous, options.tol):
                failed = OK
                break
            have_jacobian = _keep_jacobian(have_jacobian, size, previous, fresh)
            previous = size
        if failed == OK:
            failed, st = _at_solution(point, (t[k], YT[k], WT[k], P, tear), (e, x, u, s), stats, info)
        if failed != OK:
            if k == 0:
                return failed
            _hold(point, run, k, (e, x, u, s), _held_reason(failed, st, x, u))
            have_jacobian = False
            continue
        ETA[k] = e
        X[k] = x
        U[k] = u
    return OK
