"""Small linear systems at every point of a grid: the decoupling solve (3.9), batched elimination,
and the Jacobian of the zero dynamics by implicit differentiation.

Arrays keep the matrix axes first and the points last, as the generated code lays them out.
"""
from __future__ import annotations

import numpy as np

from .arrays import lead_broadcast, matmul

def solve_decoupling(beta: np.ndarray, rhs: np.ndarray, t=None) -> np.ndarray:
    """u = β⁻¹ (y⁽ʳ⁾ − α) at every point, eq. (3.9): β (q, q, ...), rhs (q, ...). Where β is
    singular u is NaN; β changing sign between two grid points of ``t`` vanishes in between, and
    u is NaN at both points too (the inverse is infeasible there, see :mod:`.feasibility`)."""
    beta = np.asarray(beta, dtype=float)
    rhs = np.asarray(rhs, dtype=float)
    q = rhs.shape[0]
    if beta.shape[2:] != rhs.shape[1:]:
        shape = np.broadcast_shapes(beta.shape[2:], rhs.shape[1:])
        beta = lead_broadcast(beta, 2, shape)
        rhs = lead_broadcast(rhs, 1, shape)
    det = beta[0, 0] if q == 1 else np.linalg.det(np.moveaxis(beta, (0, 1), (-2, -1)))
    if q == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            u = rhs / beta[0]
    else:
        u = _solve_points(beta, rhs)
    flipped = _sign_changes(det, t)
    if flipped is not None:
        u = np.where(flipped, np.nan, u)
    return u


def _sign_changes(det: np.ndarray, t):
    """The points on either side of a sign change of det β along the grid ``t`` (None: none)."""
    if not (np.ndim(t) == 1 and det.ndim >= 1 and det.shape[-1] == np.shape(t)[0] and det.shape[-1] > 1):
        return None
    flipped = det[..., 1:] * det[..., :-1] < 0
    if not flipped.any():
        return None
    near = np.zeros(det.shape, dtype=bool)
    near[..., 1:] |= flipped
    near[..., :-1] |= flipped
    return near


def _solve_points(beta: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """β u = rhs by LAPACK at every point; NaN at the points where β is singular."""
    b = np.moveaxis(beta, (0, 1), (-2, -1))
    r = np.moveaxis(rhs, 0, -1)[..., None]
    try:
        return np.moveaxis(np.linalg.solve(b, r)[..., 0], -1, 0)
    except np.linalg.LinAlgError:
        u = np.full(rhs.shape, np.nan)
        ok = np.abs(np.linalg.det(b)) > 0
        u_ok = np.linalg.solve(b[ok], r[ok])[..., 0]
        u = np.moveaxis(u, 0, -1)
        u[ok] = u_ok
        return np.moveaxis(u, -1, 0)


def solve_small(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B for many small systems at once: A (n, n, ...), B (n, k, ...). Gaussian
    elimination with partial pivoting written over the points (for the few unknowns of ψ⁻¹ and
    (3.9) on a whole grid, cheaper than ``np.linalg.solve``'s call per matrix). A singular system
    gives inf/NaN at its points (the caller reports them)."""
    n, k = A.shape[0], B.shape[1]
    shape = np.broadcast_shapes(A.shape[2:], B.shape[2:])
    M = np.array(np.broadcast_to(A, (n, n) + shape), dtype=float).reshape(n, n, -1)
    R = np.array(np.broadcast_to(B, (n, k) + shape), dtype=float).reshape(n, k, -1)
    with np.errstate(all="ignore"):
        if n == 1:
            return (R / M[0, 0]).reshape((1, k) + shape)
        for j in range(n - 1):
            _pivot(M, R, j)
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


def _pivot(M: np.ndarray, R: np.ndarray, j: int) -> None:
    """Swap, point by point, the row of the largest |M[i, j]| (i ≥ j) into row j of M and R: by
    comparisons over the points (an argmax across the small axis and fancy-indexed swaps cost
    more than the elimination itself)."""
    n = M.shape[0]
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


def zero_dynamics_jacobian(Jpsi, Phi_x, Phi_u, F_x, F_u, rho: int) -> np.ndarray:
    """∂s/∂η = F_x dx/dη + F_u du/dη with Jψ dx/dη = [0; I] and Φ_u du/dη = −Φ_x dx/dη (implicit
    differentiation of ψ⁻¹ and of (3.9)); arrays (rows, cols, ...), result (d, d, ...)."""
    mats = [np.asarray(m, dtype=float) for m in (Jpsi, Phi_x, Phi_u, F_x, F_u)]
    shape = np.broadcast_shapes(*(m.shape[2:] for m in mats))
    Jpsi, Phi_x, Phi_u, F_x, F_u = [lead_broadcast(m, 2, shape) for m in mats]
    n = Jpsi.shape[0]
    d = n - rho
    E = np.zeros((n, d) + (1,) * len(shape))
    E[rho:, :, ...] = np.eye(d).reshape((d, d) + (1,) * len(shape))
    with np.errstate(all="ignore"):
        dx = solve_small(Jpsi, E)
        du = -solve_small(Phi_u, matmul(Phi_x, dx))
        return matmul(F_x, dx) + matmul(F_u, du)
