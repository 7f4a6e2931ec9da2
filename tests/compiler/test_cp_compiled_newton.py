"""The compiled (numba) Newton of a torn block of psi^-1 (``codegen.inverse_compiled.compiled_newton``), on
blocks with known roots: two tears (the generated elimination), a torn-out inner unknown, a step
that must be damped, and a block without a real root (the status code, never a NaN)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp

numba = pytest.importorskip("numba")

from mdlsim.compiler.ir import Assignment, NewtonBlock  # noqa: E402
from mdlsim.compiler.codegen.names import Names  # noqa: E402
from mdlsim.compiler.codegen.printing import CompiledPrinter  # noqa: E402
from mdlsim.compiler.codegen.inverse_compiled import compiled_newton  # noqa: E402

a, b, z = sp.symbols("a b z", real=True)


def _solver(block: NewtonBlock, status: int = 7):
    """The block's generated lines in a function of the guess array, compiled."""
    pr = CompiledPrinter(Names())
    body = compiled_newton(pr, block, "    ", 0, status)
    src = "def solve(tear):\n" + "\n".join(body) + "\n    return 0\n"
    ns = {"math": math, "np": np}
    exec(src, ns)
    return numba.njit(error_model="numpy")(ns["solve"])


def _block(residuals, tears, inner=()):
    subs = {s.var: s.expr for s in inner}
    jac = tuple(tuple(sp.diff(r.xreplace(subs), t) for t in tears) for r in residuals)
    return NewtonBlock(tears=tuple(tears), inner=tuple(inner), residuals=tuple(residuals), jacobian=jac)


def test_two_tears_converge_to_the_analytic_root():
    # a - b = 1/2, a^2 + b^2 = 4: b = (sqrt(31) - 1)/4
    solve = _solver(_block((a**2 + b**2 - 4, a - b - sp.Rational(1, 2)), (a, b)))
    tear = np.array([1.0, 1.0])
    assert solve(tear) == 0
    want_b = (math.sqrt(31.0) - 1.0) / 4.0
    np.testing.assert_allclose(tear, [want_b + 0.5, want_b], rtol=1e-12)


def test_an_inner_unknown_is_computed_from_the_tears():
    # z := a + 1 (torn out); z^3 = 8 -> a = 1
    solve = _solver(_block((z**3 - 8,), (a,), (Assignment(var=z, expr=a + 1),)))
    tear = np.array([5.0])
    assert solve(tear) == 0
    assert tear[0] == pytest.approx(1.0, rel=1e-12)


def test_a_step_that_overshoots_is_damped():
    # atan(a) = 0 from a = 3: the full Newton step diverges (|a| grows), the damped one converges
    solve = _solver(_block((sp.atan(a),), (a,)))
    tear = np.array([3.0])
    assert solve(tear) == 0
    assert abs(tear[0]) < 1e-10


def test_a_block_without_a_real_root_returns_its_status():
    solve = _solver(_block((a**2 + 1,), (a,)), status=7)
    tear = np.array([0.5])
    assert solve(tear) == 7
