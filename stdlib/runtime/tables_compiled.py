"""The tables of the compiled (numba) flavours: the same splines as :mod:`.tables` (scipy's BSpline
of a 1-D table, the tensor-product spline of scipy's RectBivariateSpline of a 2-D table), evaluated
from their knots and coefficients point by point, with the same rule outside the nodes (the
argument held at the nearest end node, a derivative along it 0 there).

A generated module's compiled functions call :func:`spline1d_n` and :func:`spline2d_n` as
``_rt.spline1d_n`` (imported with the first compile, not with the module), the knots and
coefficients as module-level arrays that numba takes as constants.
"""
from __future__ import annotations

import numpy as np
from numba import njit

#: the degree of a 2-D table's spline in both arguments (scipy's RectBivariateSpline, kx = ky = 3)
BICUBIC = 3



@njit(cache=True, inline="always")
def _span(knots, degree, x):
    """The knot interval i (degree <= i < n) with knots[i] <= x < knots[i + 1], the last one at
    the right end (n: the number of coefficients)."""
    n = knots.shape[0] - degree - 1
    if x >= knots[n]:
        i = n - 1
        while i > degree and knots[i] == knots[i + 1]:
            i -= 1
        return i
    lo, hi = degree, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < knots[mid]:
            hi = mid
        else:
            lo = mid
    return lo


@njit(cache=True)
def _basis_derivative(knots, degree, i, x, nu, out):
    """The ``nu``-th derivatives of the degree + 1 B-splines that are non-zero on interval i, at
    x, into out[0..degree] (Piegl & Tiller, The NURBS Book, algorithm A2.3); 0 for nu > degree."""
    p = degree
    ndu = np.zeros((p + 1, p + 1))
    left = np.zeros(p + 1)
    right = np.zeros(p + 1)
    ndu[0, 0] = 1.0
    for j in range(1, p + 1):
        left[j] = x - knots[i + 1 - j]
        right[j] = knots[i + j] - x
        saved = 0.0
        for r in range(j):
            ndu[j, r] = right[r + 1] + left[j - r]
            temp = ndu[r, j - 1] / ndu[j, r]
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved
    if nu > p:
        out[:p + 1] = 0.0
        return
    if nu == 0:
        for j in range(p + 1):
            out[j] = ndu[j, p]
        return
    a = np.zeros((2, p + 1))
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[0, 0] = 1.0
        d = 0.0
        for k in range(1, nu + 1):
            d = 0.0
            rk, pk = r - k, p - k
            if r >= k:
                a[s2, 0] = a[s1, 0] / ndu[pk + 1, rk]
                d = a[s2, 0] * ndu[rk, pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2, j] = (a[s1, j] - a[s1, j - 1]) / ndu[pk + 1, rk + j]
                d += a[s2, j] * ndu[rk + j, pk]
            if r <= pk:
                a[s2, k] = -a[s1, k - 1] / ndu[pk + 1, r]
                d += a[s2, k] * ndu[r, pk]
            s1, s2 = s2, s1
        out[r] = d
    factor = 1.0
    for k in range(p, p - nu, -1):
        factor *= k
    for j in range(p + 1):
        out[j] *= factor


@njit(cache=True, inline="always")
def _held(x, lo, hi):
    """x held at the nearest end of [lo, hi]; whether it was outside."""
    if x < lo:
        return lo, True
    if x > hi:
        return hi, True
    return x, False


@njit(cache=True)
def spline1d_n(x, nu, degree, knots, coefficients):
    """The ``nu``-th derivative of a 1-D table's spline at x (NaN stays NaN); outside the nodes the
    value at the nearest end node and derivatives 0 (as :func:`.tables.table_spline`)."""
    if not x == x:
        return x
    n = knots.shape[0] - degree - 1
    xc, outside = _held(x, knots[degree], knots[n])
    if nu > 0 and outside:
        return 0.0
    i = _span(knots, degree, xc)
    basis = np.empty(degree + 1)
    _basis_derivative(knots, degree, i, xc, nu, basis)
    value = 0.0
    for j in range(degree + 1):
        value += coefficients[i - degree + j] * basis[j]
    return value


@njit(cache=True)
def spline2d_n(x1, x2, nu1, nu2, knots1, knots2, coefficients):
    """The derivative of order (nu1, nu2) of a 2-D table's bicubic tensor-product spline at (x1, x2)
    (``coefficients`` row-major over the B-splines of x1, then of x2); an argument outside the
    nodes is held at the nearest end node, a derivative along it 0 there (as
    :func:`.tables.table_spline2d`)."""
    if not (x1 == x1 and x2 == x2):
        return x1 + x2
    degree = BICUBIC
    n1 = knots1.shape[0] - degree - 1
    n2 = knots2.shape[0] - degree - 1
    a, out1 = _held(x1, knots1[degree], knots1[n1])
    b, out2 = _held(x2, knots2[degree], knots2[n2])
    if (nu1 > 0 and out1) or (nu2 > 0 and out2):
        return 0.0
    i = _span(knots1, degree, a)
    j = _span(knots2, degree, b)
    basis1 = np.empty(degree + 1)
    basis2 = np.empty(degree + 1)
    _basis_derivative(knots1, degree, i, a, nu1, basis1)
    _basis_derivative(knots2, degree, j, b, nu2, basis2)
    value = 0.0
    for r in range(degree + 1):
        row = (i - degree + r) * n2
        inner = 0.0
        for s in range(degree + 1):
            inner += coefficients[row + j - degree + s] * basis2[s]
        value += basis1[r] * inner
    return value
