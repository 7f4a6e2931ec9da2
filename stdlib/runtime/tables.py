"""The tables of generated expressions: a table's cubic spline (knots, coefficients) evaluated
with scipy's BSpline, a 2-D table's bicubic spline with scipy's RectBivariateSpline; the arguments
held at the end nodes outside them (the language's rule; see :mod:`mdlsim.compiler.tables`)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.interpolate import BSpline, RectBivariateSpline

#: tables of one process, by their data (a generated module passes the same tuples at every call)
TABLE_CACHE_SIZE = 256


@lru_cache(maxsize=TABLE_CACHE_SIZE)
def _spline(degree: int, knots: tuple, coefficients: tuple) -> BSpline:
    return BSpline(np.array(knots), np.array(coefficients), degree, extrapolate=False)


def table_spline(x, nu: int, degree: int, knots: tuple, coefficients: tuple):
    """The ``nu``-th derivative of the table at ``x`` (a number or an array): inside the nodes'
    range the spline's, outside it the value at the nearest end node and derivatives 0."""
    spl = _spline(int(degree), knots, coefficients)
    lo, hi = knots[degree], knots[-degree - 1]
    xa = np.asarray(x, dtype=float)
    value = spl(np.clip(xa, lo, hi), nu)
    if nu > 0:
        value = np.where((xa >= lo) & (xa <= hi), value, 0.0)
    return float(value) if np.ndim(value) == 0 else value


@lru_cache(maxsize=TABLE_CACHE_SIZE)
def _spline2d(nodes1: tuple, nodes2: tuple, values: tuple) -> RectBivariateSpline:
    z = np.array(values).reshape(len(nodes1), len(nodes2))
    return RectBivariateSpline(np.array(nodes1), np.array(nodes2), z, kx=3, ky=3, s=0)


def table_spline2d(x1, x2, nu1: int, nu2: int, nodes1: tuple, nodes2: tuple, values: tuple):
    """The derivative of order (nu1, nu2) of the 2-D table at (x1, x2) (numbers or arrays that
    broadcast): inside the nodes' box the spline's; an argument outside is held at the nearest end
    node, and a derivative along it is 0 there."""
    spl = _spline2d(nodes1, nodes2, values)
    a, b = np.broadcast_arrays(np.asarray(x1, dtype=float), np.asarray(x2, dtype=float))
    lo1, hi1, lo2, hi2 = nodes1[0], nodes1[-1], nodes2[0], nodes2[-1]
    value = spl.ev(np.clip(a, lo1, hi1), np.clip(b, lo2, hi2), dx=nu1, dy=nu2)
    outside = ((nu1 > 0) & ((a < lo1) | (a > hi1))) | ((nu2 > 0) & ((b < lo2) | (b > hi2)))
    value = np.where(outside, 0.0, value)
    return float(value) if np.ndim(value) == 0 else value
