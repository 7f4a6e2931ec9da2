"""Two when-clause forms of OpenModelica's testsuite (found by helper corpus3): a tuple equation
`(p, q) = f(...)` in a when-clause (events/bug3092.mos) crashed the compiler, and der() of a
variable the equations compute in a when-condition (events/derInWhenCondition.mos) checked and
then crashed the run on an undefined name. The first is supported (each output to its variable,
as among the equations), the second refused by name; der() of a state in a condition works.
References: closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

TUPLE_IN_WHEN = """
model TupleInWhen
  function two
    input Real a;
    output Real b;
    output Real c;
  algorithm
    b := a + 1;
    c := 2*a;
  end two;
  discrete Real p(start = 2), q(start = 0);
equation
  when sample(0.5, 0.5) then
    (p, q) = two(pre(p));
  end when;
end TupleInWhen;
"""

DER_ALGEBRAIC = """
model DerInWhenCondition
  Real x(start = 0, fixed = true);
  Real y;
equation
  der(x) = 1;
  y = 2 * sin(x);
  when der(y) < 0 then
    assert(y < 100.0, "y stays bounded");
  end when;
end DerInWhenCondition;
"""

DER_STATE = """
model FallingCount
  Real x(start = 0, fixed = true);
  Integer n(start = 0, fixed = true);
equation
  der(x) = cos(time);
  when der(x) < 0 then
    n = pre(n) + 1;
  end when;
end FallingCount;
"""


def test_a_tuple_equation_in_a_when_clause(tmp_path):
    mod = load(write(tmp_path, "TupleInWhen", TUPLE_IN_WHEN))
    t = np.array([0.25, 0.75, 1.25, 1.75])
    res = mod.simulate(t, None)
    np.testing.assert_array_equal(res["p"], [2.0, 3.0, 4.0, 5.0])       # p = pre(p) + 1 at 0.5, 1, 1.5
    np.testing.assert_array_equal(res["q"], [0.0, 4.0, 6.0, 8.0])       # q = 2 pre(p)


def test_der_of_a_computed_variable_in_a_when_condition_is_refused(tmp_path):
    with pytest.raises(MdlError, match=r"DerInWhenCondition\.mdl:7:8: error: der\(y\) in a when-clause: 'y' is not "
                                       r"a state"):
        load(write(tmp_path, "DerInWhenCondition", DER_ALGEBRAIC))


def test_der_of_a_state_in_a_when_condition(tmp_path):
    mod = load(write(tmp_path, "FallingCount", DER_STATE))
    res = mod.simulate(np.linspace(0.0, 10.0, 11), None, rtol=1e-10, atol=1e-12)
    fired = np.array([tk for tk, _ in res.stats["when_fired"]])
    expected = [math.pi / 2 + 2 * math.pi * k for k in range(2)]      # cos(t) falls through 0
    np.testing.assert_allclose(fired, expected, rtol=1e-7)
    assert res["n"][-1] == 2.0
