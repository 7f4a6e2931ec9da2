"""Solvers for the zero dynamics η′ = s(η, Y_d) of an inverse model (thesis section 3.1.2).

- ``causal_bdf2``: stable zero dynamics, integrated causally on the given grid with BDF2 (L-stable,
  so a stiff eigenvalue such as the flexible driveline's −k_ds/c_ds does not force small steps).
  All time steps are solved at once: Newton on the whole trajectory, whose Jacobian is
  block-banded, solved by ``scipy.linalg.solve_banded``; every evaluation of s is one vectorised
  call over the grid.
- ``causal_ivp``: the same with a scipy ODE solver on interpolated Y_d (for comparison).
- ``picard``: unstable or mixed zero dynamics, the Picard iteration (3.13)–(3.14): split by the
  eigenvectors of the linearisation A = ∂s/∂η, the stable modes integrated forward and the
  unstable ones backward in time (non-causal), each exactly for a piecewise-linear forcing.
  Linear zero dynamics need a single pass (exact).
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from ..common import ZeroDynamicsError

#: below this |x|, φ1 and φ2 by their Taylor series
PHI_SERIES_BELOW = 1e-4
#: a real part below this fraction of the largest |λ| is on the imaginary axis
MARGINAL = 1e-12
#: a Picard change above this is divergence
PICARD_DIVERGED = 1e6
#: an operating value of eta of at most this size counts as 0 in the Picard iteration's relative change
ZERO_OPERATING_VALUE = 1e-12


# ============================================================================ causal (stable)

def newton_converged(size: float, previous: float | None, tol: float) -> bool:
    """A Newton iteration has converged when its last step ``size`` is below ``tol``, or when the
    contraction of the last two steps bounds the remaining error below it: rho/(1 - rho) * step,
    rho = size / previous (Hairer & Wanner, Solving ODEs II, IV.8)."""
    rho = size / previous if previous else 1.0
    return size < tol or (rho < 0.5 and rho / (1.0 - rho) * size < tol)


def bdf2_coefficients(t: np.ndarray, restarts=()):
    """Variable-step BDF2 (implicit Euler on the first step): a0 η_n + a1 η_{n-1} + a2 η_{n-2} = c s(η_n).

    ``restarts``: indices n where s jumps (a gear change): BDF2's history is not smooth across a
    jump, so the step into n is an implicit Euler step and BDF2 resumes after it.
    """
    h = np.diff(t)
    n = len(t)
    a0 = np.ones(n)
    a1 = np.zeros(n)
    a2 = np.zeros(n)
    c = np.zeros(n)
    a1[1] = -1.0
    c[1] = h[0]
    if n > 2:
        hn = h[1:]
        hp = h[:-1]
        om = hn / hp
        a0[2:] = 1.0
        a1[2:] = -(1 + om) ** 2 / (1 + 2 * om)
        a2[2:] = om ** 2 / (1 + 2 * om)
        c[2:] = hn * (1 + om) / (1 + 2 * om)
    for k in restarts:
        for m in (k, k + 1):                 # the step into the jump and the first one after it
            if 1 <= m < n:
                a0[m], a1[m], a2[m], c[m] = 1.0, -1.0, 0.0, h[m - 1]
    return a0, a1, a2, c


#: a BDF2 step after a stretch of held points: this many steps solved one by one, then the rest
#: of the grid all at once again
RESUME_AFTER = 3
#: most restarts of the all-at-once solve after a stretch (beyond: the rest one step at a time)
MAX_SEGMENTS = 200


class CausalSolution(NamedTuple):
    """What :func:`causal_bdf2` gives: η (d, B, N); ``held`` (B, N) True at the points where the
    BDF2 step has no solution (η held at its value of the point before); ``attempt`` (d, B, N)
    the last Newton iterate there (η elsewhere: the values that show why the step fails); stats."""

    eta: np.ndarray
    held: np.ndarray
    attempt: np.ndarray
    info: dict


class _Run(NamedTuple):
    """The state of one :func:`causal_bdf2` run: the model ``s_and_jac(eta, window)``, the grid,
    the coefficients (changed in place: an implicit Euler step after each held point), η, the
    held mask and the attempts, the Newton tolerance and iteration limit, the stats."""

    s_and_jac: Callable
    t: np.ndarray
    coefficients: tuple
    eta: np.ndarray
    held: np.ndarray
    attempt: np.ndarray
    tol: float
    max_iter: int
    info: dict


def causal_bdf2(s_and_jac: Callable, t: np.ndarray, eta0: np.ndarray, tol: float = 1e-10,
                max_iter: int = 40, restarts=()) -> CausalSolution:
    """η on the grid, η(t0) = ``eta0`` (d, B), by BDF2 (restarting with an implicit Euler step at
    the indices ``restarts``). ``s_and_jac(eta (d, B, n), window) -> (s (d, B, n), ds/dη
    (d, d, B, n))`` on the grid points ``window`` (a slice), non-finite where the model is not
    defined. All steps are solved at once where that converges; the discrete equations are causal
    (step n depends on the steps before only), so the prefix before the first point where the
    iteration breaks down is solved as if alone, and from there the steps are solved one by one:
    a step without a solution holds η (the defined continuation, see :mod:`.feasibility`) and the
    next one restarts with implicit Euler; after RESUME_AFTER solved steps the rest goes at once."""
    d, B = eta0.shape
    N = len(t)
    eta = np.repeat(np.asarray(eta0, dtype=float)[:, :, None], N, axis=2)
    run = _Run(s_and_jac, t, tuple(np.array(c) for c in bdf2_coefficients(t, restarts)), eta,
               np.zeros((B, N), dtype=bool), eta.copy(), tol, max_iter,
               {"iterations": 0, "changes": [], "method": "BDF2 on the grid (all steps at once)", "segments": 0})
    a = 0
    while a < N - 1:
        segments = run.info["segments"] = run.info["segments"] + 1
        f = _all_at_once(run, a) if segments <= MAX_SEGMENTS else a + 1
        a = N if f >= N else _one_by_one(run, f, RESUME_AFTER if segments < MAX_SEGMENTS else N)
    if N > 1 and run.held[:, 1:].all():
        raise ZeroDynamicsError("the causal solution of the zero dynamics does not converge at any step "
                                f"({max_iter} Newton iteration{'s' if max_iter != 1 else ''} per step)")
    if run.held.any():
        run.info["method"] += f", {int(run.held.sum())} points held where a step has no solution"
    return CausalSolution(run.eta, run.held, run.attempt, run.info)


def _all_at_once(run: _Run, a: int) -> int:
    """Newton on the steps a + 1 .. N − 1 at once (η up to a known); returns the end f of the
    prefix it solved (N: all): the steps before the first point where the iterate is undefined,
    the Newton matrix singular or the iteration does not converge."""
    from scipy.linalg import solve_banded      # (imported when needed: scipy.linalg is slow to import)

    eta, d = run.eta, run.eta.shape[0]
    end = len(run.t)
    previous, history, steps = None, [], None
    for _ in range(run.max_iter):
        if end <= a + 1:
            return end
        window = slice(a, end)
        S, J = run.s_and_jac(eta[:, :, window], window)
        G = _window_residual(run, a, end, S)
        bad = _first_bad(G, J[..., 1:], run.coefficients, a)
        if bad is not None:
            end, previous = bad, None
            continue
        delta = np.empty_like(G)
        for b in range(G.shape[1]):
            ab = _banded_newton_matrix(J[:, :, b], tuple(c[a:end] for c in run.coefficients))
            sol = solve_banded((2 * d, d - 1), ab, -G[:, b, :].T.reshape(-1))
            delta[:, b, :] = sol.reshape(-1, d).T
        steps = np.max(np.abs(delta) / (1.0 + np.abs(eta[:, :, a + 1:end])), axis=(0, 1))
        size = float(np.max(steps)) if delta.size else 0.0
        eta[:, :, a + 1:end] += delta
        run.info["iterations"] += 1
        run.info["changes"].append(size)
        history.append(size)
        if newton_converged(size, previous, run.tol):
            return end
        if len(history) > 8 and history[-1] > history[-2] > history[-3]:
            break
        previous = size
    return a + 1 if steps is None else a + 1 + int(np.argmax(steps >= run.tol))


def _window_residual(run: _Run, a: int, end: int, S: np.ndarray) -> np.ndarray:
    """a0 η_n + a1 η_{n-1} + a2 η_{n-2} − c s(η_n) for n = a + 1 .. end − 1 ((d, B, end − a − 1))."""
    a0, a1, a2, c = (v[a:end] for v in run.coefficients)
    eta = run.eta[:, :, a:end]
    G = a0 * eta - c * np.broadcast_to(S, eta.shape)
    G[:, :, 1:] += a1[1:] * eta[:, :, :-1]
    G[:, :, 2:] += a2[2:] * eta[:, :, :-2]
    if a >= 1:
        G[:, :, 1] += a2[1] * run.eta[:, :, a - 1]
    return G[:, :, 1:]


def _first_bad(G: np.ndarray, J: np.ndarray, coefficients: tuple, a: int) -> int | None:
    """The first grid index (> a) where the residual or ∂s/∂η is not finite or the diagonal block
    a0 I − c ∂s/∂η of the Newton matrix is singular; None where there is none."""
    a0, c = coefficients[0], coefficients[3]
    n = G.shape[-1]
    J = np.broadcast_to(J, J.shape[:2] + G.shape[1:])
    block = a0[a + 1:a + 1 + n] * np.eye(J.shape[0])[:, :, None, None] - c[a + 1:a + 1 + n] * J[..., :]
    with np.errstate(all="ignore"):
        det = np.linalg.det(np.moveaxis(block, (0, 1), (-2, -1))) if np.all(np.isfinite(block)) else None
    bad = ~np.all(np.isfinite(G), axis=(0, 1)) | ~np.all(np.isfinite(J), axis=(0, 1, 2))
    if det is not None:
        bad |= np.any(det == 0, axis=0)
    idx = np.nonzero(bad)[0]
    return None if idx.size == 0 else a + 1 + int(idx[0])


def _one_by_one(run: _Run, f: int, resume_after: int) -> int:
    """The steps from f one at a time (Newton on each): a step without a solution holds η;
    returns the index to go on from all at once, after ``resume_after`` solved steps in a row."""
    N = len(run.t)
    solved = 0
    for k in range(f, N):
        ok = _step(run, k)
        held = ~ok
        if held.any():
            prior = run.eta[:, :, k - 1]
            run.eta[:, :, k] = np.where(held, prior, run.eta[:, :, k])
            run.held[:, k] = held
            _restart_after(run.coefficients, run.t, k)
            solved = 0
        else:
            solved += 1
            if solved >= resume_after:
                return k
    return N


def _restart_after(coefficients: tuple, t: np.ndarray, k: int) -> None:
    """The step into k + 1 as an implicit Euler step (η_k was held: the history is not smooth)."""
    if k + 1 < len(t):
        a0, a1, a2, c = coefficients
        a0[k + 1], a1[k + 1], a2[k + 1], c[k + 1] = 1.0, -1.0, 0.0, t[k + 1] - t[k]


def _step(run: _Run, k: int) -> np.ndarray:
    """Newton on the BDF2 step into k (from the extrapolation of the two points before), η_k into
    run.eta where it converges, the last iterate into run.attempt; True per set where it did."""
    a0, a1, a2, c = (v[k] for v in run.coefficients)
    eta, t = run.eta, run.t
    e = eta[:, :, k - 1].copy()
    if a2 != 0.0 and k >= 2:
        e += (t[k] - t[k - 1]) / (t[k - 1] - t[k - 2]) * (eta[:, :, k - 1] - eta[:, :, k - 2])
    rhs = a1 * eta[:, :, k - 1] + (a2 * eta[:, :, k - 2] if k >= 2 else 0.0)
    d, B = e.shape
    done = np.zeros(B, dtype=bool)
    previous = np.zeros(B)
    for _ in range(run.max_iter):
        S, J = run.s_and_jac(e[:, :, None], slice(k, k + 1))
        S = np.broadcast_to(S, (d, B, 1))[:, :, 0]
        J = np.broadcast_to(J, (d, d, B, 1))[..., 0]
        G = a0 * e + rhs - c * S
        M = a0 * np.eye(d)[:, :, None] - c * J
        with np.errstate(all="ignore"):
            delta = _solve_blocks(M, -G)
        run.info["iterations"] += 1
        live = ~done & np.all(np.isfinite(delta), axis=0)
        e = np.where(live, e + delta, e)
        size = np.max(np.abs(delta) / (1.0 + np.abs(e)), axis=0)
        for b in np.nonzero(live)[0]:
            if newton_converged(float(size[b]), float(previous[b]) or None, run.tol):
                done[b] = True
        previous = np.where(live, size, previous)
        if done.all() or not (live | done).any():
            break
    run.attempt[:, :, k] = e
    run.eta[:, :, k] = np.where(done, e, run.eta[:, :, k])
    return done & _defined(run, e, k)


def _defined(run: _Run, e: np.ndarray, k: int) -> np.ndarray:
    """Per set: s is finite at the solution e of step k (the states and inputs exist there)."""
    S, _ = run.s_and_jac(e[:, :, None], slice(k, k + 1))
    return np.all(np.isfinite(np.broadcast_to(S, e.shape + (1,))), axis=(0, 2))


def _solve_blocks(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M x = b for each set (M (d, d, B), b (d, B)); NaN where M is singular or not finite."""
    out = np.full(b.shape, np.nan)
    for j in range(b.shape[1]):
        try:
            out[:, j] = np.linalg.solve(M[:, :, j], b[:, j])
        except (np.linalg.LinAlgError, ValueError):
            pass
    return out


def _banded_newton_matrix(J: np.ndarray, coefficients: tuple) -> np.ndarray:
    """The Newton matrix of the BDF2 residual over all steps of one parameter set in
    ``solve_banded``'s layout (2d lower and d − 1 upper diagonals): the diagonal blocks
    a0 I − c ∂s/∂η (``J``: (d, d, N)), the couplings a1 I to η_{n-1} and a2 I to η_{n-2}."""
    a0, a1, a2, c = coefficients
    d, N = J.shape[0], J.shape[-1]
    lower, upper = 2 * d, d - 1
    ab = np.zeros((lower + upper + 1, (N - 1) * d))
    for i in range(d):
        for j in range(d):
            val = -c[1:] * J[i, j, 1:]
            if i == j:
                val = val + a0[1:]
            rows = np.arange(N - 1) * d + i
            cols = np.arange(N - 1) * d + j
            ab[upper + rows - cols, cols] = val
    for i in range(d):
        rows = np.arange(1, N - 1) * d + i
        ab[upper + d, rows - d] = a1[2:]
        rows2 = np.arange(2, N - 1) * d + i
        if rows2.size:
            ab[upper + 2 * d, rows2 - 2 * d] = a2[3:]
    return ab


def causal_ivp(s_at: Callable, t: np.ndarray, eta0: np.ndarray, method: str = "Radau", rtol: float = 1e-8,
               atol: float = 1e-10) -> tuple[np.ndarray, dict]:
    """η by a scipy ODE solver; ``s_at(tau, eta (d,)) -> (d,)`` interpolates Y_d at time tau."""
    from scipy.integrate import solve_ivp

    d = eta0.shape[0]
    out = np.empty((d, eta0.shape[1], len(t)))
    stats = {"steps": 0, "rhs_evaluations": 0, "method": f"scipy {method}"}
    for b in range(eta0.shape[1]):
        sol = solve_ivp(lambda tau, y: s_at(tau, y, b), (t[0], t[-1]), eta0[:, b], method=method, t_eval=t,
                        rtol=rtol, atol=atol)
        if sol.status < 0:
            raise ZeroDynamicsError(f"the ODE solver failed on the zero dynamics at t = {sol.t[-1]:.6g} s: "
                                    f"{sol.message}")
        out[:, b, :] = sol.y
        stats["steps"] += len(sol.t)
        stats["rhs_evaluations"] += sol.nfev
    return out, stats


# ============================================================================ non-causal (unstable)

def _phi(x: np.ndarray):
    """φ1(x) = (eˣ − 1)/x and φ2(x) = (eˣ − 1 − x)/x², accurate near 0."""
    x = np.asarray(x, dtype=complex)
    small = np.abs(x) < PHI_SERIES_BELOW
    e = np.exp(x)
    with np.errstate(all="ignore"):
        p1 = np.where(small, 1 + x / 2 + x * x / 6, (e - 1) / x)
        p2 = np.where(small, 0.5 + x / 6 + x * x / 24, (e - 1 - x) / (x * x))
    return p1, p2


def propagate_mode(lam: complex, b: np.ndarray, t: np.ndarray, z_start: complex | np.ndarray,
                   forward: bool) -> np.ndarray:
    """Exact solution of z′ = λ z + b(t), b piecewise linear on ``t``; from t[0] (forward) or t[-1].

    ``b`` has shape (B, N); returns (B, N).
    """
    if not forward:
        # reversed time τ = t_N − t: dz/dτ = −λ z − b
        return propagate_mode(-lam, -b[:, ::-1], (t[-1] - t)[::-1], z_start, True)[:, ::-1]
    h = np.diff(t)
    B, N = b.shape
    z0 = np.broadcast_to(np.asarray(z_start, dtype=complex), (B,))
    uniform = np.allclose(h, h[0], rtol=1e-9, atol=0)
    if uniform:
        x = lam * h[0]
        p1, p2 = _phi(x)
        a = np.exp(x)
        c1 = h[0] * p2
        c0 = h[0] * (p1 - p2)
        out = np.empty((B, N), dtype=complex)
        from scipy.signal import lfilter, lfiltic   # (imported here: scipy.signal takes 1 s to import)
        for k in range(B):
            zi = lfiltic([c1, c0], [1.0, -a], y=[z0[k]], x=[b[k, 0]])
            out[k, 0] = z0[k]
            out[k, 1:] = lfilter([c1, c0], [1.0, -a], b[k, 1:].astype(complex), zi=zi)[0]
        return out
    x = lam * h
    p1, p2 = _phi(x)
    a = np.exp(x)
    c1 = h * p2
    c0 = h * (p1 - p2)
    out = np.empty((B, N), dtype=complex)
    out[:, 0] = z0
    z = z0.astype(complex)
    for n in range(N - 1):
        z = a[n] * z + c0[n] * b[:, n] + c1[n] * b[:, n + 1]
        out[:, n + 1] = z
    return out


class PicardSettings(NamedTuple):
    """How :func:`picard` iterates: from η(t0) = ``eta0`` ((d,) or (d, B); None: the bounded
    solution), a fixed number of ``iterations`` (None: until the change is below ``tol``, at most
    ``max_iter``), ``linear`` zero dynamics in one exact pass, the iterates kept in the stats."""

    eta0: np.ndarray | None = None
    iterations: int | None = None
    tol: float = 1e-9
    max_iter: int = 50
    linear: bool = False
    keep_iterates: bool = False


class _Modes(NamedTuple):
    """The linearisation A = ∂s/∂η = T diag(λ) T⁻¹ of the zero dynamics at the operating point."""

    eta_op: np.ndarray
    A: np.ndarray
    lam: np.ndarray
    T: np.ndarray
    Tinv: np.ndarray

    @property
    def stable(self) -> np.ndarray:
        return np.real(self.lam) < 0


def picard(s_fn: Callable, t: np.ndarray, eta_op: np.ndarray, A: np.ndarray,
           settings: PicardSettings = PicardSettings()) -> tuple[np.ndarray, dict]:
    """The Picard iteration (3.13)–(3.14) around the operating point ``eta_op`` (shape (d,)).

    ``s_fn(eta (d, B, N)) -> s (d, B, N)``; A = ∂s/∂η at the operating point (d, d).
    """
    d = len(eta_op)
    lam, T = np.linalg.eig(A)
    modes = _Modes(eta_op, A, lam, T, np.linalg.inv(T))
    if np.any(np.abs(np.real(lam)) < MARGINAL * max(1.0, np.max(np.abs(lam)))):
        raise ZeroDynamicsError("the linearised zero dynamics has an eigenvalue on the imaginary axis: "
                                "neither causal nor non-causal integration is bounded (marginal zero dynamics)")
    norm_alpha = float(np.sum(1.0 / np.abs(np.real(lam))))
    sample = s_fn(np.broadcast_to(eta_op[:, None, None], (d, 1, len(t))))
    B = sample.shape[1]
    eta = np.broadcast_to(eta_op[:, None, None], (d, B, len(t))).astype(float).copy()
    z_init = np.zeros((d, B), dtype=complex)
    if settings.eta0 is not None:
        start = np.asarray(settings.eta0, dtype=float).reshape(d, -1) - eta_op[:, None]
        z_init = (modes.Tinv @ start).astype(complex)
        z_init = np.broadcast_to(z_init, (d, B))
    # the change relative to |eta_op|, absolute where eta_op is 0 or next to it (a trim at y = 1e-43)
    scale = np.where(np.abs(eta_op) > ZERO_OPERATING_VALUE, np.abs(eta_op), 1.0)[:, None, None]
    changes: list[float] = []
    iterates = [eta.copy()] if settings.keep_iterates else []
    n_iter = settings.iterations if settings.iterations is not None else (1 if settings.linear else settings.max_iter)
    for m in range(1, n_iter + 1):
        new = _picard_pass(s_fn(eta), eta, modes, z_init, t, m)
        change = float(np.max(np.abs(new - eta) / scale))
        changes.append(change)
        eta = new
        if settings.keep_iterates:
            iterates.append(eta.copy())
        if settings.iterations is None and not settings.linear:
            if change < settings.tol:
                break
            _check_convergence(changes, m == n_iter, norm_alpha, eta, eta_op)
    info = {"iterations": len(changes), "changes": changes, "eigenvalues": lam, "norm_alpha": norm_alpha,
            "method": "exact (linear zero dynamics)" if settings.linear else "Picard iteration (3.14)",
            "max_deviation": np.max(np.abs(eta - eta_op[:, None, None]), axis=(1, 2))}
    if settings.keep_iterates:
        info["iterates"] = iterates
    return eta, info


def _picard_pass(S, eta, modes: _Modes, z_init, t, m: int) -> np.ndarray:
    """One iteration (3.14): the nonlinearity s − A(η − η_op) at the last iterate as a forcing,
    each mode of A integrated exactly, the stable ones forward from ``z_init``, the unstable ones
    backward from their bounded end value."""
    eta_op, A = modes.eta_op, modes.A
    d, B, N = eta.shape
    S = np.broadcast_to(S, (d, B, N))
    dev = eta - eta_op[:, None, None]
    rest = S - np.einsum("ij,jbn->ibn", A, dev)           # the nonlinearity, as a forcing
    if not np.all(np.isfinite(rest)):
        bad = np.argwhere(~np.isfinite(rest))[0]
        raise ZeroDynamicsError(
            f"the Picard iteration produced non-finite values at t = {t[bad[2]]:.6g} s in iteration {m}: "
            "the trajectory left the region where the model is defined"
            + _deviation_text(dev, eta_op))
    forcing = np.einsum("ij,jbn->ibn", modes.Tinv, rest.astype(complex))
    z = np.empty((d, B, N), dtype=complex)
    stable = modes.stable
    for k in range(d):
        if stable[k]:
            z[k] = propagate_mode(modes.lam[k], forcing[k], t, z_init[k], forward=True)
        else:
            z_end = -forcing[k][:, -1] / modes.lam[k]     # the bounded (quasi-static) end value
            z[k] = propagate_mode(modes.lam[k], forcing[k], t, z_end, forward=False)
    return eta_op[:, None, None] + np.real(np.einsum("ij,jbn->ibn", modes.T, z))


def _check_convergence(changes: list, last: bool, norm_alpha: float, eta: np.ndarray, eta_op: np.ndarray) -> None:
    """A diverging, non-finite or exhausted iteration is an error naming the Lipschitz condition."""
    change = changes[-1]
    diverging = len(changes) >= 4 and changes[-1] > changes[-2] > changes[-3] > changes[-4]
    if not np.isfinite(change) or change > PICARD_DIVERGED or diverging or last:
        raise ZeroDynamicsError(
            "the Picard iteration (3.13)-(3.14) does not converge (relative change per iteration: "
            + ", ".join(f"{c:.2g}" for c in changes[-6:]) + "): the Lipschitz condition (3.15)-(3.16) "
            f"on s(eta, Y) - A eta is likely violated (it needs K1 < 1/||phi||_alpha = {1 / norm_alpha:.3g}); "
            "the prescribed outputs drive the zero dynamics too far from the operating point"
            + _deviation_text(eta - eta_op[:, None, None], eta_op))


def _deviation_text(dev: np.ndarray, eta_op: np.ndarray) -> str:
    worst = np.max(np.abs(dev), axis=tuple(range(1, dev.ndim)))
    parts = [f"{w:.3g} ({100 * w / abs(o):.0f} % of the operating value)" if o else f"{w:.3g}"
             for w, o in zip(worst, eta_op)]
    return "; largest deviation of eta from the operating point: " + ", ".join(parts)
