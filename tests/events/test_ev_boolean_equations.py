"""Boolean variables defined by an equation (``cold = x < 0.5``) used as the condition of an
if-expression, alone and through another Boolean (Modelica by Example's ChatteringControl writes
``heat = T < Tbar; Q = if heat then Qcapacity else 0``): against the closed-form trajectory."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write


def _piecewise_linear(t, knots, slopes):
    """x(t) from x(0) = 0 with slope slopes[k] between knots[k-1] and knots[k]."""
    x, out = 0.0, np.zeros_like(t)
    bounds = [0.0, *knots, np.inf]
    for k, slope in enumerate(slopes):
        a, b = bounds[k], bounds[k + 1]
        inside = (t >= a) & (t <= b)
        out[inside] = x + slope * (t[inside] - a)
        x += slope * (min(b, t[-1]) - a) if b < np.inf else 0.0
    return out


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("booleans")


def test_boolean_defined_by_a_condition_in_an_if_expression(folder):
    """b = x < 0.5; der(x) = if b then 1 else 0.1 from 0: x = t until t = 0.5, then a tenth of
    the slope (it was an internal error: 'Expecting Boolean or bool but got Zero')."""
    mod = load(write(folder, "BoolIf", """
        model BoolIf
          Boolean b;
          Real x(start = 0, fixed = true);
        equation
          b = x < 0.5;
          der(x) = if b then 1 else 0.1;
        end BoolIf;
    """), "forward")
    t = np.linspace(0.0, 1.0, 21)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["x"] - _piecewise_linear(t, [0.5], [1.0, 0.1]))) < 1e-8
    assert list(res["b"][t < 0.45]) == [1.0] * int(np.sum(t < 0.45))
    assert list(res["b"][t > 0.55]) == [0.0] * int(np.sum(t > 0.55))


def test_booleans_defined_through_each_other(folder):
    """fast = cold and time < 0.3 (written before cold = x < 0.5): x' = 1, then 0.5 from
    t = 0.3, then 0.1 from x = 0.5 at t = 0.7."""
    mod = load(write(folder, "BoolChain", """
        model BoolChain
          Boolean fast, cold;
          Real x(start = 0, fixed = true);
        equation
          fast = cold and time < 0.3;
          cold = x < 0.5;
          der(x) = if fast then 1 else if cold then 0.5 else 0.1;
        end BoolChain;
    """), "forward")
    t = np.linspace(0.0, 1.0, 21)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["x"] - _piecewise_linear(t, [0.3, 0.7], [1.0, 0.5, 0.1]))) < 1e-8


THERMOSTAT = """
    model InitThermostat
      Boolean on(start = true);
      Real T(start = 20, fixed = true);
    initial equation
      {init}
    equation
      der(T) = if on then 30 - T else -T;
      when T < 15 then
        on = true;
      elsewhen T > 25 then
        on = false;
      end when;
    end InitThermostat;
"""


def test_initial_equation_of_a_discrete_boolean(folder):
    """``initial equation on = false;`` (Modelica by Example's HysteresisControl, PulseGenerator)
    overrides start = true: T = 20 exp(-t) falls to 15 at t1 = ln(4/3), then heats as
    T = 30 - 15 exp(-(t - t1)) (with on = true from the start it would heat at once)."""
    mod = load(write(folder, "InitThermostat", THERMOSTAT.format(init="on = false;")), "forward")
    t = np.linspace(0.0, 1.3, 27)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    t1 = np.log(4 / 3)
    exact = np.where(t <= t1, 20 * np.exp(-t), 30 - 15 * np.exp(-(t - t1)))
    assert np.max(np.abs(res["T"] - exact)) < 1e-6


@pytest.mark.parametrize("init, heating", [("on = if T < 22 then true else false;", True),
                                           ("on = T > 22;", False)])
def test_initial_equation_of_a_boolean_to_a_condition(folder, init, heating):
    """A condition on the states at the start (the initial system solves T = 20 first): on = T <
    22 is true, T = 30 - 10 exp(-t) heats to 25 at t1 = ln 2, then T = 25 exp(-(t - t1));
    on = T > 22 is false, as in test_initial_equation_of_a_discrete_boolean."""
    name = f"InitThermostatCond{int(heating)}"
    mod = load(write(folder, name, THERMOSTAT.format(init=init).replace("InitThermostat", name)), "forward")
    t = np.linspace(0.0, 1.15, 24)                  # (heating, T falls back to 15 at 1.204)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    if heating:
        t1 = np.log(2)
        exact = np.where(t <= t1, 30 - 10 * np.exp(-t), 25 * np.exp(-(t - t1)))
    else:
        t1 = np.log(4 / 3)
        exact = np.where(t <= t1, 20 * np.exp(-t), 30 - 15 * np.exp(-(t - t1)))
    assert res["on"][0] == float(heating)
    assert np.max(np.abs(res["T"] - exact)) < 1e-6
