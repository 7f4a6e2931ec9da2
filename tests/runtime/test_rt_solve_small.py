"""runtime.solve_small: many small linear systems at once, against numpy.linalg.solve."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.runtime import solve_small, zero_dynamics_jacobian


@pytest.mark.parametrize("n", [1, 2, 3, 4, 6])
def test_solve_small_equals_lapack_also_where_pivoting_is_needed(n):
    rng = np.random.default_rng(n)
    A = rng.normal(size=(n, n, 5, 40))
    B = rng.normal(size=(n, 2, 5, 40))
    if n > 1:                       # a zero leading pivot at some points: needs row exchanges
        A[0, 0, :, ::3] = 0.0
        A[:, :, 0, 0] = np.eye(n)[::-1]
    X = solve_small(A, B)
    ref = np.moveaxis(np.linalg.solve(np.moveaxis(A, (0, 1), (-2, -1)), np.moveaxis(B, (0, 1), (-2, -1))),
                      (-2, -1), (0, 1))
    assert X.shape == (n, 2, 5, 40)
    assert np.allclose(X, ref, rtol=1e-10, atol=1e-12)
    assert np.allclose(np.einsum("ij...,jk...->ik...", A, X), B, atol=1e-10)


def test_a_singular_point_is_not_finite_and_the_others_are_solved():
    A = np.array([[2.0, 1.0], [1.0, 3.0]])[:, :, None].repeat(4, axis=2)
    A[:, :, 2] = [[1.0, 2.0], [2.0, 4.0]]
    B = np.ones((2, 1, 4))
    X = solve_small(A, B)
    assert not np.all(np.isfinite(X[:, :, 2]))
    assert np.allclose(X[:, 0, 0], np.linalg.solve(A[:, :, 0], B[:, 0, 0]))


def test_zero_dynamics_jacobian_by_hand():
    """x = (x1, x2), y = x1 (rho = 1), eta = x2; (3.9) Phi_x dx + Phi_u du = 0; s = F_x x + F_u u.
    With psi = (x1 + 2 x2, x2): dx/deta = (-2, 1); du/deta = -(Phi_x dx)/Phi_u."""
    Jpsi = np.array([[1.0, 2.0], [0.0, 1.0]])[:, :, None]
    Phi_x = np.array([[3.0, 1.0]])[:, :, None]
    Phi_u = np.array([[2.0]])[:, :, None]
    F_x = np.array([[0.5, -1.0]])[:, :, None]
    F_u = np.array([[4.0]])[:, :, None]
    dx = np.array([-2.0, 1.0])
    du = -(3.0 * dx[0] + 1.0 * dx[1]) / 2.0
    expected = 0.5 * dx[0] - 1.0 * dx[1] + 4.0 * du
    J = zero_dynamics_jacobian(Jpsi, Phi_x, Phi_u, F_x, F_u, 1)
    assert J.shape == (1, 1, 1) and J[0, 0, 0] == pytest.approx(expected, rel=1e-14)
