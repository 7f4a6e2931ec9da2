"""Smooth tables in the language: ``table1D(x, {x_1, ..., x_n}, {y_1, ..., y_n})`` and
``table1D(x, "file.csv")`` (two columns x, y after a header line, the file next to the model).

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
from scipy.interpolate import BSpline, make_interp_spline

#: degree of the interpolating spline: cubic, C² between the nodes
TABLE_DEGREE = 3


class TableError(ValueError):
    """Bad table data; the message says what is wrong (the caller adds the place)."""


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


def spline_data(xs, ys) -> sp.Tuple:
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
    return sp.Tuple(sp.Integer(TABLE_DEGREE), sp.Tuple(*(sp.Float(float(v)) for v in spl.t)),
                    sp.Tuple(*(sp.Float(float(v)) for v in spl.c)))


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
