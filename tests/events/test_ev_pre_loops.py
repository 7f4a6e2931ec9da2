"""Loops through pre() outside when-clauses that the event iteration does not solve are refused
by name (a flip-flop's pair of Booleans, a Real defined from its own pre(), a Boolean defined
through itself without pre()): pre(v) there was read as v, turning the memory into a loop that
Newton's method solved for an arbitrary fixed point (the hysteresis y = not pre(y) and ... showed
y = 0 throughout while x followed the hysteresis, exit 0; that one-variable form now runs, see
test_ev_pre_equations and the check below). The same hysteresis as a when-clause, and a pre() of
a variable computed elsewhere, run: against their closed forms."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

HYSTERESIS = """
model Hysteresis
  Real x(start = 0, fixed = true);
  Boolean y(start = false);
  parameter Real uLow = 0.2, uHigh = 0.8;
equation
  der(x) = if y then -1 else 1;
  y = not pre(y) and x > uHigh or pre(y) and x >= uLow;
end Hysteresis;
"""

FLIP_FLOP = """
model FlipFlop
  Boolean S, R, Q(start = false), nQ(start = true);
equation
  S = time > 0.5;
  R = time > 1.5;
  Q = not (R or nQ);
  nQ = not (S or pre(Q));
end FlipFlop;
"""

WHEN_HYSTERESIS = """
model WhenHysteresis
  Real x(start = 0, fixed = true);
  Boolean y(start = false, fixed = true);
  parameter Real uLow = 0.2, uHigh = 0.8;
equation
  der(x) = if y then -1 else 1;
  when x > uHigh then
    y = true;
  elsewhen x < uLow then
    y = false;
  end when;
end WhenHysteresis;
"""

PRE_ELSEWHERE = """
model PreElsewhere
  Real x(start = 0, fixed = true);
  Boolean b;
  Real z;
equation
  der(x) = 1;
  b = x > 0.5;
  z = if pre(b) then 2 else 1;
end PreElsewhere;
"""


BOOLEAN_LATCH = """
model BooleanLatch
  Boolean b(start = false);
equation
  b = b or time > 0.5;
end BooleanLatch;
"""

REAL_FROM_ITS_PRE = """
model RealFromItsPre
  Real x(start = 0, fixed = true);
  Real y;
equation
  der(x) = y;
  y = 0.5*pre(y) + sin(y) + 1;
end RealFromItsPre;
"""


@pytest.mark.parametrize("name, text, message", [
    ("FlipFlop", FLIP_FLOP, r"FlipFlop\.mdl:6:3: error: the Booleans Q, nQ are defined through each other in a "
                            r"loop .*a loop of several variables through pre\(\).*from pre\(Q\)"),
    ("BooleanLatch", BOOLEAN_LATCH, r"BooleanLatch\.mdl:4:3: error: the Boolean 'b' is defined through itself .*"
                                    r"no unique solution: write pre\(b\) for its value before the event"),
    ("RealFromItsPre", REAL_FROM_ITS_PRE, r"RealFromItsPre\.mdl:6:11: error: pre\(y\) in an equation of the "
                                          r"algebraic loop that computes 'y' \(unknowns y\)"),
])
def test_a_variable_defined_from_its_own_pre_is_refused(tmp_path, name, text, message):
    with pytest.raises(MdlError, match=message):
        load(write(tmp_path, name, text))


@pytest.mark.parametrize("name, text", [("WhenHysteresis", WHEN_HYSTERESIS), ("Hysteresis", HYSTERESIS)])
def test_the_hysteresis_switches_at_its_thresholds(tmp_path, name, text):
    """As a when-clause, and in the form of Blocks.Logical.Hysteresis (solved from pre(y) by the
    event iteration): the same closed form."""
    mod = load(write(tmp_path, name, text))
    t = np.linspace(0.0, 3.0, 31)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    # x rises to 0.8 (t = 0.8), falls to 0.2 (t = 1.4), rises to 0.8 (t = 2.0), falls ...
    phase = np.mod(t - 0.8, 1.2)
    falling = (t > 0.8) & (phase < 0.6)
    x = np.where(t <= 0.8, t, np.where(falling, 0.8 - phase, 0.2 + phase - 0.6))
    np.testing.assert_allclose(res["x"], x, atol=1e-8)
    half = np.mod(t - 0.8, 0.6)
    inner = np.minimum(half, 0.6 - half) > 1e-6                # off the switching instants themselves
    np.testing.assert_array_equal(res["y"][inner] > 0.5, falling[inner])


def test_pre_of_a_variable_computed_elsewhere_is_its_value(tmp_path):
    mod = load(write(tmp_path, "PreElsewhere", PRE_ELSEWHERE))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(res["z"], np.where(t > 0.5 + 1e-9, 2.0, 1.0))
