"""Discrete variables defined by if-expressions (OpenModelica's testsuite: ZeroCrossingAlg,
ZeroCrossingInactiveBranch, discreteTest03 use them): an Integer or Boolean that an equation or an
algorithm sets to an if-expression of constant values or truth values changes only at the events
of its relations. They were refused as "discrete equations are not supported", and a Boolean
bound to a literal inside an algorithm's condition (`if u <= 0.5 and fed`) crashed the compiler
(OpenModelica's ZeroCrossing). References: closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

DISCRETE_IF = """
model DiscreteIfExpr
  parameter Boolean p = {p};
  Real x = sin(10*time);
  Boolean b;
  Integer d;
  Real y(start = 0, fixed = true);
equation
  b = if p then x >= 0 else true;
  d = if x > 0.5 then 1 else 2;
  der(y) = if b then d else 0;
end DiscreteIfExpr;
"""

ALGORITHM_LITERAL = """
model BoolIfAndLiteral
  Boolean fed = {fed};
  Real u = 1 - time;
  Boolean w;
algorithm
  w := true;
  if u <= 0.5 and fed then
    w := false;
  end if;
end BoolIfAndLiteral;
"""


def _measure(t: float, lo: float, hi: float, period: float) -> float:
    """The time in [0, t] spent in the windows (lo, hi) + k period."""
    total, k = 0.0, 0
    while lo + k * period < t:
        total += max(0.0, min(t, hi + k * period) - (lo + k * period))
        k += 1
    return total


@pytest.mark.parametrize("p", ["false", "true"])
def test_integer_and_boolean_defined_by_if_expressions(tmp_path, p):
    mod = load(write(tmp_path, f"DiscreteIfExpr_{p}", DISCRETE_IF.format(p=p).replace(
        "DiscreteIfExpr", f"DiscreteIfExpr_{p}")))
    t = np.linspace(0.0, 1.0, 41)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    period = 2 * math.pi / 10
    one = np.array([_measure(tk, math.pi / 60, 5 * math.pi / 60, period) for tk in t])    # d = 1 there
    if p == "false":
        y = 2 * t - one                                   # d = 2 elsewhere, b always true
    else:
        positive = np.array([_measure(tk, 0.0, math.pi / 10, period) for tk in t])        # b: x >= 0
        y = 2 * positive - one
    np.testing.assert_allclose(res["y"], y, atol=1e-8)
    np.testing.assert_array_equal(res["d"][1:-1], np.where(np.sin(10 * t[1:-1]) > 0.5, 1.0, 2.0))


@pytest.mark.parametrize("fed", ["false", "true"])
def test_a_boolean_literal_in_an_algorithm_condition(tmp_path, fed):
    name = f"BoolIfAndLiteral_{fed}"
    mod = load(write(tmp_path, name, ALGORITHM_LITERAL.format(fed=fed).replace("BoolIfAndLiteral", name)))
    t = np.array([0.0, 0.25, 0.4, 0.6, 0.75, 1.0])
    res = mod.simulate(t, None)
    expected = np.where((1 - t <= 0.5) & (fed == "true"), 0.0, 1.0)
    np.testing.assert_array_equal(res["w"], expected)
