"""Smooth tables in the language: ``table1D(x, {x_1, ..., x_n}, {y_1, ..., y_n})`` and
``table1D(x, "file.csv")`` (two columns x, y after a header line, the file next to the model);
``table2D(x1, x2, {nodes 1}, {nodes 2}, {{z_11, z_12, ...}, {z_21, ...}, ...})`` and
``table2D(x1, x2, "file.csv")`` (a header row: a label, then the nodes of x2; each further row:
a node of x1, then its values), the bicubic interpolating spline (scipy's ``RectBivariateSpline``,
s = 0), with the same rules.

A table is the C² interpolating cubic spline through its nodes (scipy's ``make_interp_spline``,
not-a-knot ends): exact on the nodes, twice continuously differentiable between them, so that the
Lie derivatives an inversion of relative degree up to 2 needs exist and are continuous. Outside
the nodes the argument is held at the nearest end node: the table's value stays within the values
the spline takes on its nodes' range, and its derivatives are 0 there (an inverse that has to act
through the table outside its range meets a singular decoupling matrix and says where).

In sympy a table is a :class:`TableSpline` with a known derivative (``fdiff``), so the symbolic
passes differentiate it as they do ``sin``; the data travel inside the expression (a Tuple of
numbers), so no pass needs to know about tables, and the printers emit a call of
``_rt.table_spline``.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import sympy as sp
from scipy.interpolate import BSpline, RectBivariateSpline, make_interp_spline

#: degree of the interpolating spline: cubic, C² between the nodes
TABLE_DEGREE = 3


class TableError(ValueError):
    """Bad table data; the message says what is wrong (the caller adds the place)."""


class TableData(sp.Tuple):
    """A table's numbers inside an expression: a Tuple whose hash is computed once. sympy's Tuple
    hashes its elements at every call, and an expression holding a table is hashed many times
    (sympy's caches, substitutions, common subexpressions): ElectricCar's inverse hashed 1,500,000
    Floats of its tables."""

    def __hash__(self) -> int:
        if self._mhash is None:
            self._mhash = hash(self.args)       # the value of sp.Tuple's hash
        return self._mhash


class TableSpline(sp.Function):
    """``TableSpline(x, nu, data)``: the ``nu``-th derivative of a table's spline at ``x``;
    ``data`` is ``Tuple(degree, knots, coefficients)``."""

    nargs = 3

    @classmethod
    def eval(cls, x, nu, data):
        if x.is_Number:
            return sp.Float(float(evaluate(float(x), int(nu), data)))
        return None

    def fdiff(self, argindex=1):
        if argindex != 1:
            raise sp.ArgumentIndexError(self, argindex)
        x, nu, data = self.args
        return TableSpline(x, nu + 1, data)

    def _eval_derivative(self, s):
        # the chain rule through the argument only: the order and the data are numbers
        return self.fdiff(1) * self.args[0].diff(s)

    def _eval_is_real(self):
        return True


def spline_data(xs, ys) -> TableData:
    """The spline through the nodes ``(xs, ys)`` as the ``data`` argument of :class:`TableSpline`."""
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    if xs.ndim != 1 or xs.shape != ys.shape:
        raise TableError(f"the nodes and the values must be two lists of equal length "
                         f"(got {xs.size} and {ys.size})")
    if xs.size < TABLE_DEGREE + 1:
        raise TableError(f"a table needs at least {TABLE_DEGREE + 1} nodes (got {xs.size})")
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(ys))):
        raise TableError("the nodes and the values must be finite numbers")
    if np.any(np.diff(xs) <= 0):
        k = int(np.argmax(np.diff(xs) <= 0)) + 1
        raise TableError(f"the nodes must increase strictly (node {k + 1}: {xs[k]:g} after {xs[k - 1]:g})")
    spl = make_interp_spline(xs, ys, k=TABLE_DEGREE)
    return TableData(sp.Integer(TABLE_DEGREE), TableData(*(sp.Float(float(v)) for v in spl.t)),
                     TableData(*(sp.Float(float(v)) for v in spl.c)))


def table(x: sp.Expr, xs, ys) -> sp.Expr:
    """The table's value at ``x`` (a sympy expression)."""
    return TableSpline(x, sp.Integer(0), spline_data(xs, ys))


def evaluate(x, nu, data):
    """A table's ``nu``-th derivative at ``x`` for the compiler's own numeric checks (``lambdify``):
    the rule of the generated code's ``_rt.table_spline``; a complex ``x`` is taken at its real part."""
    degree, knots, coefficients = int(data[0]), np.asarray(data[1], dtype=float), np.asarray(data[2], dtype=float)
    lo, hi = knots[degree], knots[-degree - 1]
    xa = np.real(np.asarray(x)).astype(float)
    value = BSpline(knots, coefficients, degree, extrapolate=False)(np.clip(xa, lo, hi), int(nu))
    return np.where((xa >= lo) & (xa <= hi), value, 0.0) if int(nu) > 0 else value


def read_table_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """The nodes and values of a table file: a header line, then rows ``x, y``."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise TableError(f"cannot read table file {path} ({exc.strerror})") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 2:
        raise TableError(f"{path}: a header line and at least one row x, y expected")
    values = []
    for no, row in enumerate(rows[1:], start=2):
        if len(row) != 2:
            raise TableError(f"{path}, row {no}: two columns x, y expected, got {len(row)}")
        try:
            values.append((float(row[0]), float(row[1])))
        except ValueError:
            raise TableError(f"{path}, row {no}: {', '.join(row)!r} are not two numbers") from None
    data = np.array(values)
    return data[:, 0], data[:, 1]


class TableSpline2D(sp.Function):
    """``TableSpline2D(x1, x2, nu1, nu2, data)``: the derivative of order (nu1, nu2) of a 2-D table's
    bicubic spline; ``data`` is ``Tuple(nodes 1, nodes 2, values row by row)``."""

    nargs = 5

    @classmethod
    def eval(cls, x1, x2, nu1, nu2, data):
        if x1.is_Number and x2.is_Number:
            return sp.Float(float(evaluate2d(float(x1), float(x2), int(nu1), int(nu2), data)))
        return None

    def fdiff(self, argindex=1):
        x1, x2, nu1, nu2, data = self.args
        if argindex == 1:
            return TableSpline2D(x1, x2, nu1 + 1, nu2, data)
        if argindex == 2:
            return TableSpline2D(x1, x2, nu1, nu2 + 1, data)
        raise sp.ArgumentIndexError(self, argindex)

    def _eval_derivative(self, s):
        return self.fdiff(1) * self.args[0].diff(s) + self.fdiff(2) * self.args[1].diff(s)

    def _eval_is_real(self):
        return True


def _check_nodes(nodes: np.ndarray, which: str) -> None:
    if nodes.ndim != 1 or nodes.size < TABLE_DEGREE + 1:
        raise TableError(f"a table needs at least {TABLE_DEGREE + 1} nodes {which} (got {nodes.size})")
    if not np.all(np.isfinite(nodes)) or np.any(np.diff(nodes) <= 0):
        raise TableError(f"the nodes {which} must be finite and increase strictly")


def table2d(x1: sp.Expr, x2: sp.Expr, nodes1, nodes2, values) -> sp.Expr:
    """The 2-D table's value at ``(x1, x2)``; ``values[i][j]`` is at ``(nodes1[i], nodes2[j])``."""
    n1, n2 = np.asarray(nodes1, dtype=float), np.asarray(nodes2, dtype=float)
    _check_nodes(n1, "of the first argument")
    _check_nodes(n2, "of the second argument")
    try:
        z = np.asarray(values, dtype=float)
    except ValueError:
        raise TableError("the values must be a list of rows of equal length") from None
    if z.shape != (n1.size, n2.size):
        raise TableError(f"the values must be {n1.size} rows of {n2.size} (one row per node of the "
                         f"first argument), got shape {z.shape}")
    if not np.all(np.isfinite(z)):
        raise TableError("the values must be finite numbers")
    data = TableData(*(TableData(*(sp.Float(float(v)) for v in a)) for a in (n1, n2, z.ravel())))
    return TableSpline2D(x1, x2, sp.Integer(0), sp.Integer(0), data)


def evaluate2d(x1, x2, nu1, nu2, data):
    """:func:`evaluate` for a 2-D table (the rule of ``_rt.table_spline2d``)."""
    n1, n2 = np.asarray(data[0], dtype=float), np.asarray(data[1], dtype=float)
    spl = RectBivariateSpline(n1, n2, np.asarray(data[2], dtype=float).reshape(n1.size, n2.size),
                              kx=TABLE_DEGREE, ky=TABLE_DEGREE, s=0)
    a, b = (np.real(np.asarray(v)).astype(float) for v in (x1, x2))
    a, b = np.broadcast_arrays(a, b)
    value = spl.ev(np.clip(a, n1[0], n1[-1]), np.clip(b, n2[0], n2[-1]), dx=int(nu1), dy=int(nu2))
    outside = ((int(nu1) > 0) & ((a < n1[0]) | (a > n1[-1]))) | ((int(nu2) > 0) & ((b < n2[0]) | (b > n2[-1])))
    return np.where(outside, 0.0, value)


def bicubic_knots(data) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The knots along x1 and x2 and the coefficients (row-major) of a 2-D table's spline, the
    tensor-product B-spline that scipy's RectBivariateSpline interpolates with (for the compiled
    flavours' evaluation, ``_rt.spline2d_n``)."""
    n1, n2 = np.asarray(data[0], dtype=float), np.asarray(data[1], dtype=float)
    spl = RectBivariateSpline(n1, n2, np.asarray(data[2], dtype=float).reshape(n1.size, n2.size),
                              kx=TABLE_DEGREE, ky=TABLE_DEGREE, s=0)
    knots1, knots2 = spl.get_knots()
    return knots1, knots2, spl.get_coeffs()


def read_table2d_csv(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nodes and values of a 2-D table file (see the module's docstring)."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise TableError(f"cannot read table file {path} ({exc.strerror})") from None
    rows = [r for r in csv.reader(text.splitlines()) if r and not r[0].lstrip().startswith("#")]
    try:
        nodes2 = np.array([float(v) for v in rows[0][1:]])
        body = np.array([[float(v) for v in r] for r in rows[1:]])
    except (ValueError, IndexError):
        raise TableError(f"{path}: a header row (a label, then the nodes of the second argument) and "
                         "rows of numbers (a node of the first argument, then its values) expected") from None
    if body.ndim != 2 or body.shape[1] != nodes2.size + 1:
        raise TableError(f"{path}: every row must have {nodes2.size + 1} numbers")
    return body[:, 0], nodes2, body[:, 1:]
