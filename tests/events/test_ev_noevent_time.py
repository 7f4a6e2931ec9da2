"""A relation under noEvent that depends on time itself switches without events, but the
solver's step control follows its zero-crossing function (as it does an event condition's on
time): Modelica by Example's WithNoEvents, der(x) = noEvent(if sin(2 pi t) > 0 then 2 else 0),
lost whole half-periods (x(5) = 4 instead of 5: the right-hand side was 0 at every stage of a
step spanning a pulse). Against the closed form x(t) = 2 * (time spent where sin(2 pi t) > 0)."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write


def _closed_form(t):
    whole, part = np.floor(t), t - np.floor(t)
    return 2*(0.5*whole + np.minimum(part, 0.5))


@pytest.mark.parametrize("rtol", [1e-9, 1e-6])
def test_a_noevent_switch_on_time_is_not_stepped_over(tmp_path, rtol):
    mod = load(write(tmp_path, "WithNoEvents", """
        model WithNoEvents
          parameter Real freq = 1.0;
          Real x(start = 0, fixed = true);
        equation
          der(x) = noEvent(if sin(2*3.141592653589793*freq*time) > 0 then 2.0 else 0.0);
        end WithNoEvents;
    """), "forward")
    assert mod.TRACKED == 1
    t = np.linspace(0.0, 5.0, 1001)
    res = mod.simulate(t, None, rtol=rtol, atol=rtol, method="auto")
    assert np.max(np.abs(res["x"] - _closed_form(t))) < 100*rtol*5
    assert "a noEvent(...) condition depends on time itself" in res.stats["method"]
    assert res.stats["events"] == 0


def test_a_noevent_relation_on_the_states_only_is_not_followed(tmp_path):
    mod = load(write(tmp_path, "Clip", """
        model Clip
          Real x(start = 1, fixed = true);
        equation
          der(x) = noEvent(if x > 0.5 then -x else -0.5*x);
        end Clip;
    """), "forward")
    assert mod.TRACKED == 0


@pytest.mark.parametrize("method", ["LSODA", "RK45"])
def test_a_narrow_noevent_pulse_on_time_alone_is_not_stepped_over(tmp_path, method):
    """``noEvent(time > t1 and time < t1 + width)``: its switching functions are linear in time,
    so no error estimate sees them; the run's segments end at t1 and t1 + width instead (from the
    parameters of the run). x(t) = 10 * (time spent inside the pulse): exact 1.0 after it."""
    mod = load(write(tmp_path, "Pulse", """
        model Pulse
          parameter Real t1 = 1;
          parameter Real width = 0.1;
          Real x(start = 0, fixed = true);
        equation
          der(x) = if noEvent(time > t1 and time < t1 + width) then 10 else 0;
        end Pulse;
    """), "forward")
    assert mod.NOEVENT_INSTANTS == 2
    t = np.linspace(0.0, 5.0, 51)
    for t1, width in ((1.0, 0.1), (2.33, 0.05)):
        res = mod.simulate(t, None, p={"t1": t1, "width": width}, rtol=1e-10, atol=1e-12, method=method)
        exact = 10*np.clip(t - t1, 0.0, width)
        assert np.max(np.abs(res["x"] - exact)) < 1e-6, (t1, width)
