"""Conditional components (Modelica 4.4.5): a resistor's heat port declared ``if useHeatPort``
exists only when its condition holds; removed, its connect() equations go with it. The circuit
with the heat port on against scipy on the hand-flattened equations and against rumoca, with it
off against the closed forms; the located refusals of a removed component used in an equation
and of a condition that is not a Boolean parameter expression."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from .helpers import RTOL, forward, messages, model_path, relative_error, rumoca_run, simulate

PATH = model_path("Conditional.mdl")
#: the parameters of model Heated (Conditional.mdl)
V, R_REF, ALPHA, T_REF, T_FIXED, C_EL, C_TH, T0, G, T_AMB = 10, 2, 0.01, 300, 320, 0.5, 3, 310, 0.4, 300
T_END = 2.0


def heated_reference(t):
    """vC and T of Heated by scipy: the current through R(T) charges C and heats the mass."""
    def rhs(_, y):
        v_c, temp = y
        r = R_REF * (1 + ALPHA * (temp - T_REF))
        i = (V - v_c) / r
        return [i / C_EL, (i * i * r - G * (temp - T_AMB)) / C_TH]
    sol = solve_ivp(rhs, (0, T_END), [0.0, T0], t_eval=t, method="LSODA", rtol=1e-12, atol=1e-12)
    return sol.y


def test_the_heat_port_on_against_scipy_and_rumoca(tmp_path):
    res = simulate(PATH, "Heated", t_end=T_END)
    v_c, temp = heated_reference(res.t)
    assert relative_error(res["C.v"], v_c) < RTOL
    assert relative_error(res["mass.T"], temp) < RTOL
    assert relative_error(res["R.T_heatPort"], temp) < RTOL      # heatPort.T = T_heatPort, connected to the mass
    ref = rumoca_run(PATH, "Heated", T_END, 0.02, tmp_path)
    ours = simulate(PATH, "Heated", t_end=T_END, n=len(ref["time"]))
    assert relative_error(ours["mass.T"], np.interp(ours.t, ref["time"], ref["mass.T"])) < RTOL


def test_the_heat_port_off_removes_it_and_its_connect():
    res = simulate(PATH, "Unheated", t_end=T_END)
    t = res.t
    r = R_REF * (1 + ALPHA * (T_FIXED - T_REF))                   # T_heatPort = T, no heat port
    assert relative_error(res["C.v"], V * (1 - np.exp(-t / (r * C_EL)))) < RTOL
    assert relative_error(res["mass.T"], T_AMB + (T0 - T_AMB) * np.exp(-G * t / C_TH)) < RTOL
    assert "R.T_heatPort" in res.variables and not any(name.startswith("R.heatPort") for name in res.variables)
    # the condition's parameters are structural: fixed by the compile, not settable at run time
    assert "use" not in forward(PATH, "Unheated").PARAMETERS and "R.T" in forward(PATH, "Unheated").PARAMETERS


def test_a_condition_bound_to_a_parameter_declared_after_the_component():
    """h.R.useHeatPort = h.use = off, 'off' declared below h: decided all the same (and fixed)."""
    res = simulate(PATH, "LateFlag", t_end=T_END)
    r = R_REF * (1 + ALPHA * (T_FIXED - T_REF))
    assert relative_error(res["h.C.v"], V * (1 - np.exp(-res.t / (r * C_EL)))) < RTOL
    assert "h.R.T_heatPort" in res.variables and not any(n.startswith("h.R.heatPort") for n in res.variables)
    assert "off" not in forward(PATH, "LateFlag").PARAMETERS


HEADER = """connector HeatPort
  Real T;
  flow Real Q_flow;
end HeatPort;
"""


def _messages(tmp_path, text):
    path = tmp_path / "Cond.mdl"
    path.write_text(HEADER + text)
    return messages(str(path), "Wall")


def test_a_removed_component_used_in_an_equation_is_refused_at_the_use(tmp_path):
    found = _messages(tmp_path, """model Wall
  parameter Boolean useHeatPort = false;
  HeatPort heatPort if useHeatPort;
  Real T(start = 1, fixed = true);
equation
  der(T) = -T + heatPort.Q_flow;
end Wall;
""")
    assert found == [(10, 17, "'heatPort.Q_flow' is used here, but the conditional component 'heatPort' is "
                      "removed (its condition 'useHeatPort' is false): a conditional component may be used in "
                      "connect() only")]


def test_a_condition_on_a_variable_is_refused_at_the_condition(tmp_path):
    found = _messages(tmp_path, """model Wall
  Real x(start = 1, fixed = true);
  HeatPort port if x > 0;
equation
  der(x) = -x;
end Wall;
""")
    assert found == [(7, 20, "the condition of the conditional component 'port' must be a Boolean parameter "
                      "expression: 'x' is a continuous variable, not a parameter")]


def test_a_numeric_condition_is_refused(tmp_path):
    found = _messages(tmp_path, """model Wall
  parameter Integer n = 1;
  HeatPort port if n;
  Real x(start = 1, fixed = true);
equation
  der(x) = -x;
end Wall;
""")
    assert found == [(7, 20, "the condition of the conditional component 'port' must be a Boolean parameter "
                      "expression: it must be a Boolean expression, not a number")]


def test_a_conditional_component_in_a_function_is_refused(tmp_path):
    found = _messages(tmp_path, """function f
  input Real a;
  output Real b;
  Real c if a > 0;
algorithm
  b := 2*a;
end f;

model Wall
  Real x(start = 1, fixed = true);
equation
  der(x) = -f(x);
end Wall;
""")
    assert found == [(8, 13, "conditional components (declared with 'if') in functions are not supported yet")]
