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
# indices into the statistics array
ST_ITERATIONS, ST_EVALUATIONS, ST_JACOBIANS = range(3)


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
    return size < tol or (rho < 0.5 and rho / (1.0 - rho) * size < tol)


@njit(inline="always")
def _finite(a):
    for v in a:
        if not math.isfinite(v):
            return False
    return True


@njit(inline="always")
def _difference_jacobian(point, tk, Yk, wk, P, e, s, tear, x2, u2, s2, e2, J):
    """∂s/∂η at ``e`` by forward differences (s at e given); False when s is undefined nearby."""
    d = e.shape[0]
    for j in range(d):
        for i in range(d):
            e2[i] = e[i]
        h = 1e-7 * max(1.0, abs(e[j]))
        e2[j] = e[j] + h
        if point(tk, Yk, wk, P, e2, tear, x2, u2, s2) != 0 or not _finite(s2):
            return False
        for i in range(d):
            J[i, j] = (s2[i] - s[i]) / h
    return True


def kernel_signature():
    return T.int64(T.FunctionType(SIG_POINT), A1, A2, A2, A1, A1, A1, A1, A1, A1, A1, A1, A2, A2, A2, A1, A1)


@njit(kernel_signature(), cache=True, nogil=True)
def causal_bdf2(point, t, YT, WT, P, eta0, tear, a0, a1, a2, c, opts, ETA, X, U, stats, info):
    """η, x and u on the grid ``t`` (rows of ``ETA``, ``X``, ``U``) from η(t0) = ``eta0``; returns
    a status code (``info``: [time, the point function's code]).

    ``YT``/``WT``: the outputs with their derivatives and the known inputs, one row per grid
    point; ``a0..c``: the BDF2 coefficients of each step; ``opts``: [tolerance, most Newton
    iterations per step, 1 to start on the slow manifold s(η, Y(t0)) = 0 (from eta0 as guess)]."""
    tol = opts[0]
    max_iter = int(opts[1])
    N = t.shape[0]
    d = eta0.shape[0]
    e = eta0.copy()
    e2 = np.empty(d)
    delta = np.empty(d)
    G = np.empty(d)
    s = np.empty(d)
    s2 = np.empty(d)
    x2 = np.empty(X.shape[1])
    u2 = np.empty(U.shape[1])
    J = np.zeros((d, d))
    M = np.empty((d, d))
    x = np.empty(X.shape[1])
    u = np.empty(U.shape[1])
    if opts[2] > 0.0:
        # the slow manifold at t0: Newton on s(η, Y(t0)) = 0; the guess stays where it fails
        previous = 0.0
        for it in range(30):
            st = point(t[0], YT[0], WT[0], P, e, tear, x, u, s)
            stats[ST_EVALUATIONS] += 1
            if st != 0 or not _finite(s):
                break
            if not _difference_jacobian(point, t[0], YT[0], WT[0], P, e, s, tear, x2, u2, s2, e2, J):
                break
            stats[ST_EVALUATIONS] += d
            for i in range(d):
                G[i] = -s[i]
            if not _solve(J, G, delta):
                break
            size = 0.0
            for i in range(d):
                e[i] += delta[i]
                size = max(size, abs(delta[i]) / (1.0 + abs(e[i])))
            if not math.isfinite(size):
                break
            if _converged(size, previous, 1e-12):
                break
            previous = size
        if not _finite(e):
            e[:] = eta0
    st = point(t[0], YT[0], WT[0], P, e, tear, x, u, s)
    stats[ST_EVALUATIONS] += 1
    if st != 0:
        info[0], info[1] = t[0], st
        return E_POINT
    ETA[0] = e
    X[0] = x
    U[0] = u
    fresh = False                       # J is ∂s/∂η at this step's first iterate
    have_jacobian = False
    for k in range(1, N):
        restart = k < 2 or a2[k] == 0.0
        if restart:
            for i in range(d):
                e[i] = ETA[k - 1, i]
        else:
            r = (t[k] - t[k - 1]) / (t[k - 1] - t[k - 2])
            for i in range(d):
                e[i] = ETA[k - 1, i] + r * (ETA[k - 1, i] - ETA[k - 2, i])
        if restart:
            have_jacobian = False       # s jumps here (a gear change): a new Jacobian
        fresh = False
        previous = 0.0
        done = False
        for it in range(max_iter):
            st = point(t[k], YT[k], WT[k], P, e, tear, x, u, s)
            stats[ST_EVALUATIONS] += 1
            stats[ST_ITERATIONS] += 1
            if st != 0:
                info[0], info[1] = t[k], st
                return E_POINT
            for i in range(d):
                G[i] = a0[k] * e[i] + a1[k] * ETA[k - 1, i] - c[k] * s[i]
                if k >= 2:
                    G[i] += a2[k] * ETA[k - 2, i]
            if not _finite(G):
                info[0] = t[k]
                return E_NONFINITE
            if not have_jacobian:
                if not _difference_jacobian(point, t[k], YT[k], WT[k], P, e, s, tear, x2, u2, s2, e2, J):
                    info[0] = t[k]
                    return E_NONFINITE
                stats[ST_EVALUATIONS] += d
                stats[ST_JACOBIANS] += 1
                have_jacobian = True
                fresh = True
            for i in range(d):
                for j in range(d):
                    M[i, j] = -c[k] * J[i, j]
                M[i, i] += a0[k]
                G[i] = -G[i]
            if not _solve(M, G, delta):
                info[0] = t[k]
                return E_SINGULAR
            size = 0.0
            for i in range(d):
                e[i] += delta[i]
                size = max(size, abs(delta[i]) / (1.0 + abs(e[i])))
            if not math.isfinite(size):
                info[0] = t[k]
                return E_NONFINITE
            if _converged(size, previous, tol):
                done = True
                break
            if previous > 0.0 and size > 0.1 * previous and not fresh:
                have_jacobian = False   # slow contraction with an old Jacobian: a new one
            previous = size
        if not done:
            info[0] = t[k]
            return E_NEWTON
        st = point(t[k], YT[k], WT[k], P, e, tear, x, u, s)
        stats[ST_EVALUATIONS] += 1
        if st != 0:
            info[0], info[1] = t[k], st
            return E_POINT
        ETA[k] = e
        X[k] = x
        U[k] = u
    return OK
