"""Generated rhs, outputs and analytic Jacobian against sympy's lambdify of the same expressions
(written here independently) and against finite differences (issue 3)."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from .helpers import module, write

MODEL = """
    model Nonlinear "three states, two inputs, transcendental functions and a switch"
      parameter Real k = 9.81;
      parameter Real c = 0.3;
      parameter Real a = 1.7;
      input Real u1(start=0);
      input Real u2(start=0);
      output Real y;
      output Real y2;
      Real x1(start=0.1);
      Real x2(start=0);
      Real x3(start=0.5);
      Real s "a switched gain";
    equation
      der(x1) = x2;
      der(x2) = -k*sin(x1) - c*x2*abs(x2) + u1*exp(-x3);
      der(x3) = sqrt(x3^2 + 1) - a*x3*x1*s + log(1 + x2^2)*u2 + atan(x1)/cosh(x2);
      s = if x1 > 0 then 1 + x1 else 1 - 0.5*x1;
      y = x1 + x3^2;
      y2 = x2*u2 + tanh(x3);
    end Nonlinear;
"""


@pytest.fixture(scope="module")
def mod(tmp_path_factory):
    return module(write(tmp_path_factory.mktemp("jac"), "Nonlinear", MODEL))


def _reference():
    x1, x2, x3, u1, u2, k, c, a = sp.symbols("x1 x2 x3 u1 u2 k c a", real=True)
    s = sp.Piecewise((1 + x1, x1 > 0), (1 - x1 / 2, True))
    f = sp.Matrix([x2,
                   -k * sp.sin(x1) - c * x2 * sp.Abs(x2) + u1 * sp.exp(-x3),
                   sp.sqrt(x3 ** 2 + 1) - a * x3 * x1 * s + sp.log(1 + x2 ** 2) * u2 + sp.atan(x1) / sp.cosh(x2)])
    h = sp.Matrix([x1 + x3 ** 2, x2 * u2 + sp.tanh(x3)])
    args = (x1, x2, x3, u1, u2, k, c, a)
    return (sp.lambdify(args, f, "numpy"), sp.lambdify(args, f.jacobian([x1, x2, x3]), "numpy"),
            sp.lambdify(args, h, "numpy"))


def _points(n=200, seed=11):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-2, 2, (3, n))
    u = rng.uniform(-3, 3, (2, n))
    return x, u


def test_rhs_equals_lambdify(mod):
    f_ref, _, h_ref = _reference()
    x, u = _points()
    params = (9.81, 0.3, 1.7)
    f = mod.rhs(0.0, x, u)
    expected = np.array(f_ref(*x, *u, *params)).reshape(3, -1)
    assert f.shape == (3, x.shape[1])
    np.testing.assert_allclose(f, expected, rtol=1e-13, atol=1e-13)
    y = mod.outputs(0.0, x, u)
    np.testing.assert_allclose(y, np.array(h_ref(*x, *u, *params)).reshape(2, -1), rtol=1e-13, atol=1e-13)
    # other parameter values
    p = {"k": 2.0, "c": 1.1, "a": -0.4}
    np.testing.assert_allclose(mod.rhs(0.0, x, u, p=p), np.array(f_ref(*x, *u, 2.0, 1.1, -0.4)).reshape(3, -1),
                               rtol=1e-13, atol=1e-13)


def test_single_point_and_batch_shapes(mod):
    f_ref, _, _ = _reference()
    x, u = _points(1, seed=3)
    f1 = mod.rhs(0.0, x[:, 0], u[:, 0])
    assert f1.shape == (3,)
    np.testing.assert_allclose(f1, np.array(f_ref(*x[:, 0], *u[:, 0], 9.81, 0.3, 1.7)).ravel(), rtol=1e-13)


def test_jacobian_equals_lambdify(mod):
    _, J_ref, _ = _reference()
    x, u = _points()
    J = mod.jacobian(0.0, x, u)
    assert J.shape == (3, 3, x.shape[1])
    expected = np.stack([np.broadcast_to(np.asarray(J_ref(*x[:, k], *u[:, k], 9.81, 0.3, 1.7), dtype=float), (3, 3))
                         for k in range(x.shape[1])], axis=-1)
    np.testing.assert_allclose(J, expected, rtol=1e-12, atol=1e-12)


def test_jacobian_equals_finite_differences(mod):
    x, u = _points(50, seed=21)
    x = x[:, np.abs(x[0]) > 1e-3]          # away from the switch x1 = 0
    u = u[:, :x.shape[1]]
    J = mod.jacobian(0.0, x, u)
    for j in range(3):
        h = 1e-6 * np.maximum(1.0, np.abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fd = (mod.rhs(0.0, xp, u) - mod.rhs(0.0, xm, u)) / (2 * h)
        np.testing.assert_allclose(J[:, j, :], fd, rtol=1e-6, atol=1e-6)
