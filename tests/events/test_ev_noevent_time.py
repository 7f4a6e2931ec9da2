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
