"""If-expressions: the forward solver stops exactly on each switching surface (issue 3)."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.runtime import SimulationError

from .helpers import module, write

TIGHT = dict(rtol=1e-10, atol=1e-12)

SWITCH = """
    model Switch "x' = 1 until x = 1, then 2; y' = 1 until then, then -y: the switch is at t = 1 exactly"
      parameter Real x_s = 1 "switching level";
      input Real u(start=0);
      output Real x(start=0);
      Real y(start=0);
    equation
      der(x) = if x > x_s then 2 + u else 1 + u;
      der(y) = if x > 1 then -y else 1;
    end Switch;
"""


def _exact(t, ts=1.0):
    x = np.where(t <= ts, t, ts + 2 * (t - ts))
    y = np.where(t <= ts, t, ts * np.exp(-(t - ts)))
    return x, y


def test_switch_at_a_known_time(tmp_path):
    mod = module(write(tmp_path, "Switch", SWITCH))
    assert len(mod.EVENTS) == 2 and all("x" in e for e in mod.EVENTS)      # x > 1 and x > x_s
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    x, y = _exact(t)
    later = t > 1.0
    assert np.max(np.abs(res["x"][later] - x[later]) / x[later]) < 1e-9
    assert np.max(np.abs(res["y"][later] - y[later]) / y[later]) < 1e-9
    assert np.max(np.abs(res["x"] - x)) < 1e-8 and np.max(np.abs(res["y"] - y)) < 1e-8
    # the solver stopped at the switch (both conditions cross there: one stop) and restarted once
    assert res.stats["events"] == 1
    assert res.stats["segments"] == 2


def test_switch_time_moves_with_a_parameter(tmp_path):
    mod = module(write(tmp_path, "Switch", SWITCH.replace("if x > 1 then -y", "if x > x_s then -y")))
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, np.zeros((1, t.size)), p={"x_s": 0.37}, **TIGHT)
    x, y = _exact(t, 0.37)
    assert np.max(np.abs(res["x"][1:] - x[1:]) / x[1:]) < 1e-9
    later = t > 0.37
    assert np.max(np.abs(res["y"][later] - y[later]) / y[later]) < 1e-9
    assert res.stats["events"] == 1


def test_switch_on_time(tmp_path):
    """A condition on ``time``: the kink of x at t = 1.25 is exact, between grid points."""
    mod = module(write(tmp_path, "TimeSwitch", """
        model TimeSwitch
          parameter Real k = 3;
          input Real u(start=0);
          output Real x(start=0);
        equation
          der(x) = if time >= 1.25 then -k*x + u else 1 + u;
        end TimeSwitch;
    """))
    t = np.linspace(0.0, 3.0, 13)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    exact = np.where(t <= 1.25, t, 1.25 * np.exp(-3 * (t - 1.25)))
    assert np.max(np.abs(res["x"] - exact) / exact.clip(1e-3)) < 1e-9
    assert res.stats["events"] == 1


def test_noevent_generates_no_event(tmp_path):
    text = SWITCH.replace("if x > x_s then 2 + u else 1 + u", "noEvent(if x > x_s then 2 + u else 1 + u)") \
        .replace("if x > 1 then -y else 1", "noEvent(if x > 1 then -y else 1)") \
        .replace("model Switch", "model NoEventSwitch").replace("end Switch", "end NoEventSwitch")
    mod = module(write(tmp_path, "NoEventSwitch", text))
    assert mod.EVENTS == ()
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    assert res.stats["events"] == 0
    assert res.stats["segments"] == 1
    x, y = _exact(t)
    # the step-size control still resolves the kink (not to event precision)
    assert np.max(np.abs(res["x"] - x)) < 1e-6 and np.max(np.abs(res["y"] - y)) < 1e-6


def test_mixed_event_and_noevent(tmp_path):
    text = SWITCH.replace("if x > 1 then -y else 1", "noEvent(if x > 1 then -y else 1)") \
        .replace("model Switch", "model Mixed").replace("end Switch", "end Mixed")
    mod = module(write(tmp_path, "Mixed", text))
    assert mod.EVENTS == ("x_s < x",) or mod.EVENTS == ("x > x_s",)
    res = mod.simulate(np.linspace(0.0, 3.0, 31), np.zeros((1, 31)), **TIGHT)
    assert res.stats["events"] == 1


def test_chattering_is_a_clear_error(tmp_path):
    """x' = if x > 1 then -2 else 1 from x(0) = 0 reaches x = 1 at t = 1 and then slides on the surface:
    the solver stops with the time and the condition instead of stepping forever."""
    mod = module(write(tmp_path, "Chatter", """
        model Chatter
          parameter Real q = 1;
          input Real u(start=0);
          output Real x(start=0);
        equation
          der(x) = if x > q then -2 + u else 1 + u;
        end Chatter;
    """))
    with pytest.raises(SimulationError) as err:
        mod.simulate(np.linspace(0.0, 3.0, 31), np.zeros((1, 31)), **TIGHT)
    message = str(err.value)
    assert "t = 1 s" in message and ("q < x" in message or "x > q" in message)


def test_noevent_on_the_condition(tmp_path):
    """Modelica's usual spelling, if noEvent(x > 1) then ...: no event, the same solution (it was a
    TypeError in the sympy conversion: a Piecewise condition must be a Boolean)."""
    text = SWITCH.replace("if x > x_s then 2 + u else 1 + u", "if noEvent(x > x_s) then 2 + u else 1 + u") \
        .replace("if x > 1 then -y else 1", "if noEvent(x > 1 and time > 0.5) then -y else 1") \
        .replace("model Switch", "model NoEventCondition").replace("end Switch", "end NoEventCondition")
    mod = module(write(tmp_path, "NoEventCondition", text))
    assert mod.EVENTS == ()
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    assert res.stats["events"] == 0
    x, y = _exact(t)
    assert np.max(np.abs(res["x"] - x)) < 1e-6 and np.max(np.abs(res["y"] - y)) < 1e-6
