"""Initial equations on discrete variables. Without a when-clause that acts at initial(), pre(d)
and d are one value at the start (OpenModelica's testsuite model discreteTest2 of
initialization/discreteTest02.mos, as published, with its own comments as the reference: every
d and x is 1.0 at the start, the d step by 0.1 at each sample from 0.1). With one (`when
{initial(), sample(...)}` assigning d), Modelica's initial system has pre(d) as an unknown of its
own (d = 1 with d = pre(d) + 0.1 gives pre(d) = 0.9), which this initial system does not hold:
such a model is refused, naming the equation and the clause, where it used to start from d =
1.1 without a word."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

DISCRETE_TEST2 = """
within ;
package initializationTests
  model discreteTest2
    discrete Real d1(start=1, fixed=false); // d1 = 1.0 | pre(d1) = 1.0
    discrete Real d2(start=1, fixed=false); // d2 = 1.0 | pre(d2) = 1.0
    discrete Real d3(start=1, fixed=true);  // d3 = 1.0 | pre(d3) = 1.0

    Real x1;  // 1.0
    Real x2;  // 1.0
    Real x3;  // 1.0

  initial equation
    pre(d1) = 1;
    d2 = 1;

    x1 = pre(d1);
    x2 = pre(d2);
    x3 = pre(d3);

  equation
    der(x1) = 0;
    der(x2) = 0;
    der(x3) = 0;

    when {sample(0.1, 0.1)} then
      d1 = pre(d1) + 0.1;
      d2 = pre(d2) + 0.1;
      d3 = pre(d3) + 0.1;
    end when;
  end discreteTest2;
end initializationTests;
"""

AT_INITIAL = """
model InitPreDiscrete
  discrete Real d(start = 1, fixed = false);
initial equation
  d = 1;
equation
  when {initial(), sample(0.1, 0.1)} then
    d = pre(d) + 0.1;
  end when;
end InitPreDiscrete;
"""


def test_discrete_initial_equations_without_an_initial_firing(tmp_path):
    path = write(tmp_path, "initializationTests", DISCRETE_TEST2)
    mod = load(path, options=Options(model="initializationTests.discreteTest2"))
    t = np.array([0.0, 0.05, 0.15, 0.25])
    res = mod.simulate(t, None)
    for d in ("d1", "d2", "d3"):
        np.testing.assert_allclose(res[d], [1.0, 1.0, 1.1, 1.2], rtol=1e-14)
    for x in ("x1", "x2", "x3"):
        np.testing.assert_array_equal(res[x], 1.0)


def test_an_initial_equation_on_a_variable_assigned_at_initial_is_refused(tmp_path):
    path = write(tmp_path, "InitPreDiscrete", AT_INITIAL)
    with pytest.raises(MdlError, match=r"InitPreDiscrete\.mdl:4:3: error: the initial equation 'd = 1' is on 'd', "
                                       r"which the when-clause at InitPreDiscrete\.mdl:6 assigns at initial\(\)"):
        load(path)
