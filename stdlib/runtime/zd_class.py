"""The zero dynamics' linearisation for one inverse run: at the trim of Y(t0) and along Y(t).

The module's ``ZD_CLASS``, ``ZD_MATRIX`` and ``ETA_OPERATING_POINT`` are those of the compile's
operating point, the trim with the prescribed outputs at their start values. A run prescribes a
trajectory whose Y(t0) need not be those start values, and the class (with it the solver) must not
depend on where the modeller happened to put them. So a run linearises at the trim of Y(t0): η with
s(η, Y(t0)) = 0 with Y's derivatives zero (Newton from the compile's η), A = ∂s/∂η there; the
compile's point stays where that trim does not exist, is not finite, or is degenerate (an
eigenvalue on the imaginary axis where the compile's point has none: standstill, say).

Then A is checked along the prescribed trajectory (``ALONG_POINTS`` points, η on the slow
manifold s(η, Y(t_k)) = 0 where Newton finds it, else the run's operating η): an eigenvalue in the
right half-plane where the class at the start is stable makes the run's class ``unstable`` (the
non-causal method). The range of the eigenvalues' real parts seen is reported.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .newton import PointwiseGuess

#: the points of the prescribed trajectory where the class of the zero dynamics is checked
ALONG_POINTS = 64
#: how far from the imaginary axis (relative to the eigenvalues' size, at least 1) an eigenvalue
#: must be to count as stable or unstable (the compiler's classification uses the same)
CLASS_TOL = 1e-9
#: Newton iterations for the trims and the slow manifold, and their relative tolerance
TRIM_ITERATIONS = 30
TRIM_TOL = 1e-12
#: a Newton matrix with a larger condition number is taken as singular at that point
MAX_CONDITION = 1e12


class RunLinearisation(NamedTuple):
    """The zero dynamics' linearisation of one run: at ``eta_op`` (d,), A = ∂s/∂η there (d, d),
    its ``eigenvalues``, the class there, what the point is (``source``), and the range of the
    eigenvalues' real parts along the trajectory (None where not checked)."""

    eta_op: np.ndarray
    A: np.ndarray
    eigenvalues: np.ndarray
    at_start: str
    source: str
    along: tuple[float, float] | None = None

    @property
    def run_class(self) -> str:
        """The class the run's solver follows: unstable where the start is stable but an
        eigenvalue is in the right half-plane somewhere along the trajectory."""
        if self.at_start == "stable" and self.along is not None and self.along[1] > self.along_tol:
            return "unstable"
        return self.at_start

    @property
    def along_tol(self) -> float:
        return CLASS_TOL * max(1.0, float(np.max(np.abs(self.eigenvalues), initial=0.0)))

    def describe(self) -> str:
        """One line for the run's summary."""
        eig = ", ".join(f"{e.real:.4g}" if abs(e.imag) < 1e-12 else f"{e:.4g}" for e in self.eigenvalues)
        text = f"{self.at_start} at the operating point ({self.source}), eigenvalues {eig}"
        if self.along is not None:
            text += f"; real parts along the trajectory {self.along[0]:.4g} .. {self.along[1]:.4g}"
            if self.run_class != self.at_start:
                text += ": unstable somewhere along it, so non-causal (Picard)"
        return text


def classify(eig: np.ndarray) -> str:
    """stable / unstable / marginal from the eigenvalues (as the compiler classifies them)."""
    if len(eig) == 0:
        return "none"
    tol = CLASS_TOL * max(1.0, float(np.max(np.abs(eig))))
    if np.any(eig.real > tol):
        return "unstable"
    if np.any(np.abs(eig.real) <= tol):
        return "marginal"
    return "stable"


def compiled_point(module) -> RunLinearisation:
    """The compile's operating point, as the module states it."""
    A = np.asarray(module.ZD_MATRIX, dtype=float)
    return RunLinearisation(np.asarray(module.ETA_OPERATING_POINT, dtype=float), A,
                            np.asarray(module.ZD_EIGENVALUES, dtype=complex), module.ZD_CLASS,
                            f"the compile's: {module.OPERATING_POINT_SOURCE}")


def for_run(problem) -> RunLinearisation:
    """The linearisation of the run ``problem`` (an :class:`.inverse_problem.InverseProblem`):
    at the trim of Y(t0), checked along the trajectory (see the module docstring). A batch of
    parameter sets, linear zero dynamics and zero dynamics that do not depend on η keep the
    compile's point (one point for all the sets; A is the same everywhere)."""
    module = problem.module
    compiled = compiled_point(module)
    if problem.n_batch is not None or module.ZD_LINEAR or not np.any(compiled.A):
        return compiled
    lin = _at_start(problem, compiled)
    return lin._replace(along=_along(problem, lin.eta_op))


def _at_start(problem, compiled: RunLinearisation) -> RunLinearisation:
    """The trim of Y(t0) (its derivatives zero), or the compile's point (see the module docstring)."""
    zero_derivatives = tuple(np.concatenate([arr[:1, :1], np.zeros_like(arr[1:, :1])]) for arr in problem.Yt)
    points = _Points(problem.module, problem.t[:1], zero_derivatives,
                     tuple(v[..., :1] if np.ndim(v) else v for v in problem.W), problem.P)
    eta, ok = points.slow_manifold(compiled.eta_op[:, None])
    if not ok[0]:
        return compiled
    A = points.jacobian(eta)[..., 0]
    eig = np.linalg.eigvals(A)
    at_start = classify(eig)
    if at_start == "marginal" and compiled.at_start != "marginal":
        return compiled
    values = ", ".join(f"{name}={float(arr[0, 0]):g}" for name, arr in zip(problem.module.OUTPUTS, problem.Yt))
    return RunLinearisation(eta[:, 0], A, eig, at_start,
                            f"trim at Y(t0): {values}, every derivative zero")


def _along(problem, eta_op: np.ndarray) -> tuple[float, float] | None:
    """The range of the real parts of ∂s/∂η's eigenvalues at ``ALONG_POINTS`` points of the
    trajectory (η on the slow manifold there, else ``eta_op``); None where none is finite."""
    t = problem.t
    k = np.unique(np.linspace(0, t.size - 1, ALONG_POINTS).astype(int))
    points = _Points(problem.module, t[k], tuple(arr[..., k] for arr in problem.Yt),
                     tuple(v[..., k] if np.ndim(v) else v for v in problem.W), problem.P)
    start = eta_op[:, None] * np.ones(k.size)
    eta, ok = points.slow_manifold(start)
    J = points.jacobian(np.where(ok, eta, start))
    J = J[..., np.all(np.isfinite(J), axis=(0, 1))]
    if J.shape[-1] == 0:
        return None
    eig = np.linalg.eigvals(np.moveaxis(J, (0, 1), (-2, -1)))
    return float(eig.real.min()), float(eig.real.max())


class _Points:
    """The zero dynamics at some points (times ``t``, outputs ``Y``, known inputs ``W``), with
    their own Newton warm starts (a run's stay as they are)."""

    def __init__(self, module, t, Y, W, P):
        self.module, self.t, self.Y, self.W, self.P = module, t, Y, W, P
        self.guess = PointwiseGuess()

    def s_and_jacobian(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """s (d, n) and ∂s/∂η (d, d, n) at η (d, n)."""
        m, (d, n) = self.module, eta.shape
        with np.errstate(all="ignore"):
            x = m._states(self.t, self.Y, eta, self.W, self.P, self.guess)
            u = m._inputs(self.t, self.Y, x, self.W, self.P, self.guess)
            s = np.broadcast_to(np.asarray(m._zero_dynamics(self.t, self.Y, x, u, self.W, self.P), dtype=float),
                                (d, n))
            J = np.asarray(m._zd_jacobian(self.t, self.Y, x, u, self.W, self.P), dtype=float)
        if J.ndim == 2:
            J = J[:, :, None]
        return s, np.broadcast_to(J, (d, d, n))

    def jacobian(self, eta: np.ndarray) -> np.ndarray:
        return self.s_and_jacobian(eta)[1]

    def slow_manifold(self, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """η (d, n) with s(η) = 0 at each point by Newton from ``eta``, and where it converged."""
        eta = np.array(eta, dtype=float)
        ok = np.zeros(eta.shape[1], dtype=bool)
        for _ in range(TRIM_ITERATIONS):
            s, J = self.s_and_jacobian(eta)
            step, usable = _newton_steps(s, J)
            eta = np.where(usable, eta + step, eta)
            ok = usable & (np.max(np.abs(step) / (1.0 + np.abs(eta)), axis=0) < TRIM_TOL)
            if np.all(ok | ~usable):
                break
        s, J = self.s_and_jacobian(eta)
        return eta, ok & np.all(np.isfinite(s), axis=0) & np.all(np.isfinite(J), axis=(0, 1))


def _newton_steps(s: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """-J⁻¹ s at each point (d, n), and the points where it is defined (finite, J regular)."""
    Jm = np.moveaxis(J, (0, 1), (-2, -1))
    finite = np.all(np.isfinite(s), axis=0) & np.all(np.isfinite(Jm), axis=(-2, -1))
    d = J.shape[0]
    safe = np.where(finite[:, None, None], Jm, np.eye(d))
    regular = finite & (np.linalg.cond(safe) < MAX_CONDITION)
    safe = np.where(regular[:, None, None], safe, np.eye(d))
    rhs = np.where(regular, s, 0.0).T[..., None]
    step = -np.linalg.solve(safe, rhs)[..., 0].T
    return step, regular
