"""Parameters that the initial system computes (Modelica 8.6: ``parameter Real k(fixed = false)``
is an unknown of the initialization, fixed by an initial equation and constant afterwards), each
against a closed form; the forms that are refused, and an under-determined system, located."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import generate, load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import module, write

TIGHT = dict(rtol=1e-10, atol=1e-12)

RATE = """
    model Rate "the decay rate k chosen so that y(0) = k x(0) - 4 = 2: k = 2"
      parameter Real k(fixed = false, start = 1);
      parameter Real x0 = 3;
      Real x(start = 1);
      Real y;
    initial equation
      x = x0;
      y = 2;
    equation
      der(x) = -k*x;
      y = k*x - 4;
    end Rate;
"""

CALIBRATED = """
    model Calibrated "a heater's thermal resistance R calibrated so that T = 80 is its steady state"
      parameter Real P = 100 "heating power";
      parameter Real C = 500 "heat capacity";
      parameter Real Ta = 20 "ambient temperature";
      parameter Real R(fixed = false, start = 0.01) "thermal resistance, computed";
      Real T(start = 20);
      input Real u(start = 1) "power fraction";
    initial equation
      T = 80;
      der(T) = 0;
    equation
      C*der(T) = u*P - (T - Ta)/R;
    end Calibrated;
"""


def test_a_parameter_computed_by_an_initial_equation(tmp_path):
    mod = module(write(tmp_path, "Rate", RATE))
    t = np.linspace(0.0, 2.0, 21)
    res = mod.simulate(t, None, method="LSODA", **TIGHT)
    assert np.max(np.abs(res["k"] - 2.0)) < 1e-12
    assert np.max(np.abs(res["x"] - 3.0 * np.exp(-2.0 * t))) < 1e-8
    assert np.max(np.abs(res["y"] - (2.0 * 3.0 * np.exp(-2.0 * t) - 4.0))) < 1e-8


def test_a_parameter_calibrated_by_a_steady_state_follows_the_parameters(tmp_path):
    mod = module(write(tmp_path, "Calibrated", CALIBRATED))
    t = np.linspace(0.0, 100.0, 11)
    u = np.where(t < 50.0, 1.0, 0.5)                     # down to half the power over 50..60 s (linear)
    for P in (100.0, 250.0):
        res = mod.simulate(t, u[None], p={"P": P}, method="LSODA", **TIGHT)
        R = 60.0 / P                                      # (80 - 20) / R = P
        assert np.max(np.abs(res["R"] - R)) < 1e-10 * R
        ref = solve_ivp(lambda s, T: [(np.interp(s, t, u) * P - (T[0] - 20.0) / R) / 500.0], (0.0, 100.0), [80.0],
                        t_eval=t, rtol=1e-11, atol=1e-12, max_step=0.5)
        assert np.max(np.abs(res["T"] - ref.y[0])) < 1e-6


@pytest.mark.parametrize("declaration, message", [
    ("parameter Integer n(fixed = false, start = 1);",
     "parameter 'n' has fixed = false: only a Real parameter can be computed by the initial equations"),
    ("parameter Real k(fixed = false) = 2;",
     "parameter 'k' has fixed = false and a value: a parameter the initial equations compute has no value"),
])
def test_refused_forms_are_located(tmp_path, declaration, message):
    path = write(tmp_path, "Bad", f"""
        model Bad
          {declaration}
          Real x(start = 1, fixed = true);
        equation
          der(x) = -x;
        end Bad;
    """)
    with pytest.raises(MdlError) as err:
        generate(path, "forward")
    diag = err.value.diagnostics[0]
    assert message in diag.message and diag.span.line == 2


def test_a_computed_parameter_without_an_initial_equation_is_under_determined(tmp_path):
    path = write(tmp_path, "Free", """
        model Free
          parameter Real k(fixed = false, start = 1);
          Real x(start = 1, fixed = true);
        equation
          der(x) = -k*x;
        end Free;
    """)
    with pytest.raises(MdlError) as err:
        generate(path, "forward")
    diag = err.value.diagnostics[0]
    assert "the initial system is under-determined: 1 condition for 2 states" in diag.message
    assert (diag.span.line, diag.span.column) == (2, 18)
    assert any("not determined by any condition: k" in note for note in diag.notes)


def test_a_computed_parameter_as_a_start_value(tmp_path):
    """z(start = q, fixed = true) starts at q, which the initial equation q^2 = 4 gives (Newton
    from q's start 1: q = 2); y(start = 3 q), nothing else fixing it, at 6 (with a warning):
    z = 2 exp(-t), y = 6 exp(-2t). (OpenModelica's StartFromEquation model takes the same form.)"""
    path = write(tmp_path, "QStart", """
        model QStart
          parameter Real q(fixed = false, start = 1);
          Real z(start = q, fixed = true);
          Real y(start = 3*q);
        initial equation
          q^2 = 4;
        equation
          der(z) = -z;
          der(y) = -2*y;
        end QStart;
    """)
    t = np.linspace(0.0, 1.0, 5)
    res = load(path, "forward").simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["q"] - 2.0)) < 1e-12
    assert np.max(np.abs(res["z"] - 2 * np.exp(-t))) < 1e-8
    assert np.max(np.abs(res["y"] - 6 * np.exp(-2 * t))) < 1e-8
