"""The second try of a Newton solve from the start values that is singular or does not converge
there (e.g. a steady-state initialization ``der(x) = 0`` whose Newton step lands on a point with a
singular Jacobian): scipy's MINPACK solvers ('hybr', Powell's hybrid method, then 'lm',
Levenberg-Marquardt) from the same start values, point by point; a root is accepted only where
the residual vanishes, and the caller confirms it by Newton's method."""
from __future__ import annotations

import warnings
from typing import Callable

import numpy as np
from scipy.optimize import root

from ..common import SimulationError

#: the MINPACK methods of scipy.optimize.root tried in turn
METHODS = ("hybr", "lm")
#: a root is accepted where max |residual| <= ACCEPT_RESIDUAL * (1 + max |residual at the start|)
ACCEPT_RESIDUAL = 1e-10
#: the MINPACK tolerance on the relative change of the unknowns
MINPACK_XTOL = 1e-13


class _Point:
    """The block at one point of its grid: the other points held at the start values."""

    def __init__(self, fn: Callable, base: list, index: tuple):
        self.fn, self.base, self.index = fn, base, index

    def _at(self, v) -> tuple:
        z = [np.array(b, dtype=float, copy=True) for b in self.base]
        for zi, vi in zip(z, v):
            zi[self.index] = vi
        with np.errstate(all="ignore"):
            res, jac = self.fn(*z)
        shape = self.base[0].shape
        return res, jac, shape

    def residual(self, v) -> np.ndarray:
        res, _, shape = self._at(v)
        return np.array([np.broadcast_to(np.asarray(r, dtype=float), shape)[self.index] for r in res])

    def jacobian(self, v) -> np.ndarray:
        _, jac, shape = self._at(v)
        return np.array([[np.broadcast_to(np.asarray(e, dtype=float), shape)[self.index] for e in row]
                         for row in jac])


def _solve_point(point: _Point, v0: np.ndarray) -> tuple[np.ndarray | None, str, float]:
    """``(root or None, method, residual)``: the first method whose end point is a root."""
    scale = 1.0 + float(np.max(np.abs(point.residual(v0)), initial=0.0))
    worst = np.inf
    for method in METHODS:
        options = {"xtol": MINPACK_XTOL}
        try:
            found = root(point.residual, v0, jac=point.jacobian, method=method, options=options)
        except (ValueError, ArithmeticError):
            continue
        size = float(np.max(np.abs(point.residual(found.x)), initial=0.0))
        if np.all(np.isfinite(found.x)) and size <= ACCEPT_RESIDUAL * scale:
            return found.x, method, size
        worst = min(worst, size) if np.isfinite(size) else worst
    return None, "", worst


def solve_from_start(fn: Callable, start, shape: tuple, cause: str) -> list:
    """The unknowns (arrays of ``shape``) solving ``fn`` by :data:`METHODS` from ``start`` at every
    point, with a warning that names ``cause`` (Newton's failure) and the method; a
    ``SimulationError`` with ``cause`` where no method finds a root."""
    base = [np.array(np.broadcast_to(np.asarray(s, dtype=float), shape), dtype=float) for s in start]
    z = [b.copy() for b in base]
    used = set()
    for index in np.ndindex(shape):
        v0 = np.array([b[index] for b in base])
        found, method, size = _solve_point(_Point(fn, base, index), v0)
        if found is None:
            raise SimulationError(f"{cause}; scipy.optimize.root ({', then '.join(map(repr, METHODS))}) from the "
                                  f"start values does not find a root either (residual {size:.3g})")
        for zi, vi in zip(z, found):
            zi[index] = vi
        used.add(method)
    where = ": (" + ", ".join(f"{float(zi):.10g}" for zi in z) + ")" if not shape else \
        f" at each of {int(np.prod(shape))} points"
    warnings.warn(f"{cause}; solved instead by scipy.optimize.root ({', '.join(map(repr, sorted(used)))}) "
                  f"from the start values{where}", RuntimeWarning, stacklevel=4)
    return z
