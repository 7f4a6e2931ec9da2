"""The inverse side of initialization: initial equations on the zero-dynamics states give eta(0), a
steady-state initial equation gives the quasi-static start eta(0) with s(eta, Y(t0)) = 0."""
from __future__ import annotations

import numpy as np
import pytest

from tests.compiler.helpers import module, write

ZD = """
    model ZeroDynamicsStart "y = x1 (relative degree 1); eta = x2 with eta' = -3 eta + y"
      input Real u;
      output Real y;
      Real x1(start = 0);
      Real x2(start = 5);
    initial equation
      {condition};
    equation
      der(x1) = -x1 + x2 + u;
      der(x2) = -3*x2 + x1 + 0.1*x2^2;
      y = x1;
      annotation(inverse(eta = {{x2}}));
    end ZeroDynamicsStart;
"""


def _eta_exact(t, eta0):
    """eta' = -3 eta + sin(t) + 0.1 eta^2 by scipy (the reference: solve_ivp at 1e-12)."""
    from scipy.integrate import solve_ivp
    sol = solve_ivp(lambda s, e: -3 * e + np.sin(s) + 0.1 * e ** 2, (t[0], t[-1]), [eta0], t_eval=t,
                    rtol=1e-12, atol=1e-14, method="DOP853")
    return sol.y[0]


def _outputs(t):
    return {"y": np.vstack([np.sin(t), np.cos(t)])}


@pytest.mark.parametrize("condition, eta0", [("x2 = 2", 2.0), ("x2 = x1 + 1.5", 1.5)])
def test_initial_equation_on_eta_gives_eta0(tmp_path, condition, eta0):
    mod = module(write(tmp_path, "ZeroDynamicsStart", ZD.format(condition=condition)), "inverse")
    assert mod.ETA == ("x2",)
    t = np.linspace(0.0, 3.0, 3001)
    res = mod.simulate(t, _outputs(t))
    assert res.eta[0, 0] == pytest.approx(eta0, rel=1e-12)
    exact = _eta_exact(t, eta0)
    assert np.max(np.abs(res.eta[0] - exact)) / np.max(np.abs(exact)) < 1e-5     # BDF2 on dt = 1 ms


def test_steady_state_initial_equation_gives_the_quasi_static_start(tmp_path):
    """der(x2) = 0 at t0: -3 eta + y(0) + 0.1 eta^2 = 0 with y(0) = sin(0.5): the smaller root."""
    mod = module(write(tmp_path, "ZeroDynamicsStart", ZD.format(condition="der(x2) = 0")), "inverse")
    t = np.linspace(0.5, 3.0, 2501)
    res = mod.simulate(t, _outputs(t))
    y0 = np.sin(0.5)
    eta0 = (3.0 - np.sqrt(9.0 - 0.4 * y0)) / 0.2
    assert res.eta[0, 0] == pytest.approx(eta0, rel=1e-10)
    exact = _eta_exact(t, eta0)
    assert np.max(np.abs(res.eta[0] - exact)) / np.max(np.abs(exact)) < 1e-5


def test_an_explicit_eta0_still_wins(tmp_path):
    mod = module(write(tmp_path, "ZeroDynamicsStart", ZD.format(condition="x2 = 2")), "inverse")
    t = np.linspace(0.0, 1.0, 101)
    res = mod.simulate(t, _outputs(t), eta0=[0.25])
    assert res.eta[0, 0] == pytest.approx(0.25)
