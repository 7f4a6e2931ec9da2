"""pre() at the start of a discrete variable an equation computes (Modelica 8.6): pre(d) is its
own unknown of the initial system, given by an initial equation pre(d) = ..., by fixed = true
(pre(d) = d.start for a discrete variable) or else pre(d) = d. OpenModelica's testsuite model
discreteTest3 (initialization/discreteTest03.mos, as published, its comments the reference:
d1 = 0, d2 = 1, d3 = 0 and every pre() and x 1 at the start) was refused as over-determined."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

DISCRETE_TEST3 = """
within ;
package initializationTests
  model discreteTest3
    discrete Real d1(start=1, fixed=false); // d1 = 0.0 | pre(d1) = 1.0
    discrete Real d2(start=1, fixed=false); // d2 = 1.0 | pre(d2) = 1.0
    discrete Real d3(start=1, fixed=true);  // d3 = 0.0 | pre(d3) = 1.0

    Real x1;  // 1.0
    Real x2;  // 1.0
    Real x3;  // 1.0

  initial equation
    pre(d1) = 1;
    pre(d2) = 1;

    x1 = pre(d1);
    x2 = pre(d2);
    x3 = pre(d3);

  equation
    der(x1) = 0;
    der(x2) = 0;
    der(x3) = 0;

    d1 = if time > 0.5 then 1.0 else 0.0;
    d2 = if time < 0.5 then 1.0 else 0.0;
    d3 = if time > 0.5 then 1.0 else 0.0;
  end discreteTest3;
end initializationTests;
"""


def test_discrete_test3_as_published(tmp_path):
    path = write(tmp_path, "initializationTests", DISCRETE_TEST3)
    res = load(path, "forward", Options(model="initializationTests.discreteTest3")).simulate(
        np.array([0.0, 0.25, 0.75, 1.0]), None, rtol=1e-10, atol=1e-12)
    for name in ("x1", "x2", "x3"):
        assert list(res[name]) == [1.0] * 4
    assert list(res["d1"]) == [0, 0, 1, 1] and list(res["d2"]) == [1, 1, 0, 0] and list(res["d3"]) == [0, 0, 1, 1]


@pytest.mark.parametrize("declaration, x0", [
    ("Integer n(start = 7);", 2.0),                 # pre(n) = n = 2 at the start (time < 0.5)
    ("Integer n(start = 7, fixed = true);", 7.0),   # pre(n) = n.start
])
def test_pre_of_a_computed_integer_at_the_start(tmp_path, declaration, x0):
    """x = pre(n) at the start, then x' = -x: x = x0 exp(-t)."""
    path = write(tmp_path, "PreStart", f"""
        model PreStart
          {declaration}
          Real x;
        initial equation
          x = pre(n);
        equation
          n = if time > 0.5 then 3 else 2;
          der(x) = -x;
        end PreStart;
    """)
    t = np.linspace(0.0, 1.0, 5)
    res = load(path, "forward").simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["x"] - x0 * np.exp(-t))) < 1e-8


def test_two_values_of_pre_at_the_start_are_refused(tmp_path):
    path = write(tmp_path, "PreTwice", """
        model PreTwice
          discrete Real d(start = 1, fixed = true);
          Real x;
        initial equation
          pre(d) = 2;
          x = pre(d);
        equation
          d = if time > 0.5 then 1 else 0;
          der(x) = 0;
        end PreTwice;
    """)
    with pytest.raises(MdlError, match=r"PreTwice\.mdl:5:\d+: error: pre\(d\) has two values at the start: this "
                                       r"initial equation and the start value of 'd' with fixed = true"):
        load(path, "forward")
