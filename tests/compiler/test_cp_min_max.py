"""min and max of two expressions that share a variable: min(SOC - SOC_min, SOC_max - SOC) made sympy's
Piecewise recurse without end (an internal error of mdlc, RecursionError); the compiler writes
such a condition as a difference against 0. Nested min/max (a force and a power limit) made the
trim's residual hand numpy.select a scalar condition (an internal TypeError). The values against
the closed form."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.dsl.diagnostics import MdlError

from .helpers import module, write

WINDOW = """
model Window "distances of a state of charge to the ends of its window"
  parameter Real SOC_min(unit="1") = 0.05 "Lower end";
  parameter Real SOC_max(unit="1") = 0.95 "Upper end";
  input Real u(unit="1", start=0) "Rate";
  output Real SOC(unit="1", start=0.3) "State of charge";
  Real d(unit="1") "Distance to the nearer end";
  Real e(unit="1") "Distance to the farther end";
equation
  der(SOC) = u;
  d = min(SOC - SOC_min, SOC_max - SOC);
  e = max(SOC - SOC_min, SOC_max - SOC);
end Window;
"""


def test_min_and_max_of_two_differences_sharing_a_variable(tmp_path):
    path = write(tmp_path, "Window", WINDOW)
    fwd = module(path, "forward")
    t = np.linspace(0.0, 1.0, 21)
    r = fwd.simulate(t, np.full((1, t.size), 0.5), rtol=1e-10, atol=1e-12)
    soc = 0.3 + 0.5 * t                                 # through the middle of the window at t = 0.4
    assert np.max(np.abs(r["SOC"] - soc)) < 1e-9
    assert np.max(np.abs(r["d"] - np.minimum(soc - 0.05, 0.95 - soc))) < 1e-9
    assert np.max(np.abs(r["e"] - np.maximum(soc - 0.05, 0.95 - soc))) < 1e-9
    inv = module(path, "inverse")                       # the inverse compiles too (it crashed)
    y = {"SOC": np.vstack([soc, np.full(t.size, 0.5)])}
    assert np.allclose(inv.simulate(t, y)["u"], 0.5, rtol=0, atol=1e-9)


LIMITED = """
model LimitedDrive "a drive force limited by the motor's force and power (nested min/max)"
  parameter Real F_max(unit="N") = 4000 "Largest motor force";
  parameter Real P_max(unit="W") = 50e3 "Largest motor power";
  parameter Real m(unit="kg") = 1500 "Vehicle mass";
  parameter Real c(unit="kg/m") = 0.4 "Air drag factor";
  input Real T(unit="1", start=0.5, min=-1, max=1) "Normalised force request";
  output Real v(unit="m/s", start=10) "Speed";
equation
  m*der(v) = max(-F_max, min(F_max*T, min(F_max, P_max/max(abs(v), 1)))) - c*v*abs(v);
end LimitedDrive;
"""


def test_nested_min_max_inverse_against_the_closed_form(tmp_path):
    """Nested min/max: the trim's residual, lambdified at one point, gave numpy.select a scalar
    condition (mdlc: internal error: TypeError: invalid entry 0 in condlist). Where neither
    limit is active (m v' + c v^2 < F_max and < P_max / v), T = (m v' + c v |v|) / F_max."""
    inv = module(write(tmp_path, "LimitedDrive", LIMITED), "inverse")
    t = np.linspace(0.0, 5.0, 51)
    v, dv = 10 + np.sin(t), np.cos(t)
    res = inv.simulate(t, {"v": np.vstack([v, dv])})
    assert np.max(np.abs(res["T"] - (1500 * dv + 0.4 * v * np.abs(v)) / 4000)) < 1e-12


def test_undefined_relative_degree_of_nested_min_max_is_a_short_message(tmp_path):
    """At T = 0, v = 0 (the start values, no regular trim) the power limit's kink leaves β
    undefined: a user error naming the output, with the condition where β vanishes cut to a
    readable length (it is thousands of characters long)."""
    text = LIMITED.replace("start=0.5", "start=0").replace("start=10", "start=0")
    with pytest.raises(MdlError) as err:
        module(write(tmp_path, "LimitedDrive", text), "inverse")
    message = str(err.value)
    assert "relative degree of output 'v' is undefined at the operating point" in message
    assert all(len(line) < 400 for line in message.splitlines()), max(map(len, message.splitlines()))


def test_power_limit_dividing_by_the_speed_at_standstill(tmp_path):
    """min(F_max T, P_max T / v) from standstill (v = t^2, so v = v' = 0 at t = 0): the inverse
    gives the force-limited closed form T = (m v' + c v|v|) / min(F_max, P_max / v), which is
    m v' / F_max = 0 at t = 0 (the power term is 0/0 there); where T leaves [-1, 1] the points are
    reported as beyond the limits, not as NaN."""
    text = LIMITED.replace("max(-F_max, min(F_max*T, min(F_max, P_max/max(abs(v), 1))))", "min(F_max*T, P_max*T/v)")
    inv = module(write(tmp_path, "PowerDrive", text.replace("LimitedDrive", "PowerDrive")), "inverse")
    t = np.linspace(0.0, 4.0, 41)
    v, dv = t ** 2, 2 * t
    res = inv.simulate(t, {"v": np.vstack([v, dv])})
    with np.errstate(divide="ignore"):
        force = np.minimum(4000.0, np.where(v > 0, 50e3 / v, np.inf))
    want = (1500 * dv + 0.4 * v * np.abs(v)) / force
    assert np.all(np.isfinite(res["T"]))
    np.testing.assert_allclose(res["T"], want, rtol=1e-6, atol=1e-9)
    np.testing.assert_array_equal(~res.feasible, want > 1)
