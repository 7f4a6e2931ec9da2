"""The tables of generated expressions: a table's cubic spline (knots, coefficients) evaluated
with scipy's BSpline, the argument held at the end nodes outside them (the language's rule; see
:mod:`mdlsim.compiler.tables`)."""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.interpolate import BSpline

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
