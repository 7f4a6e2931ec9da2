"""Arrays (Modelica chapter 10), scalarised in flatten: arrays of states, for-equations, 'end',
matrix literals and the matrix product, comprehensions, slices, 2-D arrays, the array built-ins and
the element-wise operators; each model simulated against its analytic solution (scipy's expm for
the linear systems)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from .helpers import RTOL, messages, model_path, relative_error, simulate


def linear_solution(a, x0, t):
    """x(t) = expm(A t) x0 at each time of ``t``, an array (n, len(t))."""
    return np.stack([expm(np.asarray(a) * tk) @ np.asarray(x0, dtype=float) for tk in t], axis=1)


def test_heat_rod_with_a_for_equation():
    res = simulate(model_path("HeatRod.mdl"), t_end=1.0)
    n, k = 6, 2.0
    K = k * (np.diag(-2*np.ones(n)) + np.diag(np.ones(n - 1), 1) + np.diag(np.ones(n - 1), -1))
    ref = linear_solution(K, [1, 2, 3, 4, 5, 6], res.t)
    assert res.states == tuple(f"T[{i}]" for i in range(1, n + 1))
    for i in range(n):
        assert relative_error(res[f"T[{i + 1}]"], ref[i]) < RTOL


def test_state_space_with_matrix_literals():
    res = simulate(model_path("StateSpace.mdl"), t_end=2.0)
    A = [[-1, 2, 0], [-3, -4, 1], [0, 0.5, -2]]
    C = np.array([[1, 0, 1], [0, 2, 0]])
    x = linear_solution(A, [1, 0, -1], res.t)
    y = C @ x
    for i in range(3):
        assert relative_error(res[f"x[{i + 1}]"], x[i]) < RTOL
    for i in range(2):
        assert relative_error(res[f"y[{i + 1}]"], y[i]) < RTOL


def test_array_built_ins_and_element_wise_operators():
    res = simulate(model_path("ArrayFunctions.mdl"), t_end=0.5)
    t = res.t
    w, v = np.array([1, 4, 9, 16.0]), np.linspace(1, 2, 4)
    assert relative_error(res["s"], 30*t) < RTOL
    assert relative_error(res["p"], 576*t) < RTOL
    assert relative_error(res["m"], 15*t) < RTOL
    for i in range(4):
        assert relative_error(res[f"e[{i + 1}]"], np.exp(-w[i]*v[i]*t)) < RTOL
        assert relative_error(res[f"r[{i + 1}]"], np.exp(-w[i]/v[i]*t)) < RTOL
    q = linear_solution(np.array([[1, 3], [2, 4]]) + np.eye(2), [1, 1], t)
    for i in range(2):
        assert relative_error(res[f"q[{i + 1}]"], q[i]) < RTOL
    for i, rate in enumerate((4, 2 + 2 + 3 + 4 + 5, 3)):
        assert relative_error(res[f"z[{i + 1}]"], rate*t) < RTOL


def test_slices_and_two_dimensional_arrays():
    res = simulate(model_path("Slices.mdl"), t_end=1.0)
    t = res.t
    K = np.array([[1, 2, 3], [4, 5, 6.0]])
    for i in range(2):
        for j in range(3):
            assert relative_error(res[f"X[{i + 1},{j + 1}]"], np.exp(-K[i, j]*t)) < RTOL
    x = [np.exp(-t)] + [(k + 2)*np.exp(-K[0, k]*t) for k in range(3)]
    for i in range(4):
        assert relative_error(res[f"x[{i + 1}]"], x[i]) < RTOL
    assert relative_error(res["total"], sum(x)) < RTOL


@pytest.mark.parametrize("text, expected", [
    ("Real x[3];\nequation\n  x = {1, 2};", (3, 3, "the two sides of this equation have the sizes [3] and [2]")),
    ("Real x[3];\nequation\n  x[4] = 1;\n  x[1:2] = {1, 2};",
     (3, 3, "index 4 of 'x' is out of its bounds 1..3")),
    ("Real x[2];\n  Real k;\nequation\n  x[k] = 1;\n  x[2] = k;\n  der(k) = 1;",
     (4, 5, "this must be a constant (a number, or a parameter or constant with a value)")),
    ("Real x[2](start = {1, 2, 3});\nequation\n  der(x) = -x;",
     (1, 21, "the attribute 'start' has the size [3], the array [2]")),
    ("Real A[2, 2];\nequation\n  A*{1, 2, 3} = {1, 2};",
     (3, 3, "'*' of arrays of sizes [2, 2] and [3]: the inner sizes differ (write '.*' for element by element)")),
])
def test_array_errors_are_located_and_named(tmp_path, text, expected):
    path = tmp_path / "Bad.mdl"
    path.write_text("model Bad\n  " + text + "\nend Bad;\n")
    got = messages(str(path))
    assert expected in [(line - 1, col, msg) for line, col, msg in got], got


def test_arrays_of_components_connected_in_a_for_equation():
    res = simulate(model_path("ComponentArrays.mdl"), "Ladder.RCLadder", t_end=5.0)
    R, C, V = np.array([1, 2, 3.0]), np.array([0.5, 1, 2.0]), 4.0
    M = np.zeros((3, 3))
    for i in range(3):
        M[i, i] -= 1/R[i]
        if i > 0:
            M[i, i - 1] += 1/R[i]
        if i + 1 < 3:
            M[i, i] -= 1/R[i + 1]
            M[i, i + 1] += 1/R[i + 1]
    M /= C[:, None]
    b = np.array([V/(R[0]*C[0]), 0, 0])
    steady = -np.linalg.solve(M, b)
    v = steady[:, None] + linear_solution(M, -steady, res.t)
    for i in range(3):
        assert relative_error(res[f"C[{i + 1}].v"], v[i]) < RTOL


def test_zero_size_arrays(tmp_path):
    """A state-space block of size 0 (A[0, 0] * x[0]) adds no equation; the rest of the model runs."""
    path = tmp_path / "Zero.mdl"
    path.write_text("""model Zero
  parameter Integer n = 0;
  parameter Real A[n, n] = fill(0, n, n);
  Real x[n];
  Real z(start = 1, fixed = true);
equation
  der(x) = A*x;
  der(z) = -z + sum(x);
end Zero;
""")
    res = simulate(str(path), t_end=1.0)
    assert res.states == ("z",)
    assert relative_error(res["z"], np.exp(-res.t)) < RTOL
