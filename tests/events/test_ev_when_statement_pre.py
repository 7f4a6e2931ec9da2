"""pre(v) in a when-statement after the statement that assigns v reads v's value before the event,
not the value just assigned (Modelica 3.7.5; DrModelica's WhenStatement1). The compile substituted
the assignment under pre() and stopped with "internal error: TypeError: BooleanAtom not allowed in
this context". Against the closed forms."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

COUNTER = """
model Counter
  discrete Real n(start = 0, fixed = true);
  discrete Real m(start = 0, fixed = true);
algorithm
  when sample(0, 0.25) then
    n := pre(n) + 1;
    m := n + pre(n);
  end when;
end Counter;
"""

WHEN_STATEMENT = """
model WhenStatement
  Real x(start = 1, fixed = true);
  Real y1;
  Real y3;
algorithm
  when x > 2 then
    y1 := sin(x);
    y3 := 2*x + pre(y1);
  end when;
equation
  der(x) = 2*x;
end WhenStatement;
"""


def test_pre_after_the_assignment_is_the_value_before_the_tick(tmp_path):
    mod = load(write(tmp_path, "Counter", COUNTER))
    t = np.array([0.0, 0.1, 0.35, 0.6, 0.85, 1.1])    # the first tick, then between the ticks
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    ticks = np.floor(t / 0.25) + 1                     # the ticks so far, t = 0 included
    np.testing.assert_array_equal(res["n"], ticks)
    np.testing.assert_array_equal(res["m"], 2*ticks - 1)


def test_pre_in_a_when_statement_of_a_state_event(tmp_path):
    mod = load(write(tmp_path, "WhenStatement", WHEN_STATEMENT))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    after = t > np.log(2) / 2
    np.testing.assert_allclose(res["y1"][after], np.sin(2), rtol=1e-8)
    np.testing.assert_allclose(res["y3"][after], 4.0, rtol=1e-8)
    np.testing.assert_allclose(res["x"], np.exp(2*t), rtol=1e-8)
