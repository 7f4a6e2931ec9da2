"""An array given to a function by name, `f(A = {1, 2, 3, 4}, x = 21)`: DrModelica's
PolynomialEvaluator3 (in OpenModelica's testsuite, arrays/PolynomialEvaluator3) was refused
("array values can only be given to parameter arrays", then "unknown function 'size'") while the
positional call worked. Reference: the polynomial by hand, 1 + 2 x + 3 x^2 + 4 x^3."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import Options, load
from tests.compiler.helpers import write

PUBLISHED = """
function PolynomialEvaluator3
  input Real A[:]; // Array, size defined at function call time
  input Real x := 1.0; // Default value 1.0 for x
  output Real sum;
protected
  Real xpower;
algorithm
  sum := 0;
  xpower := 1;
  for i in 1:size(A, 1) loop
    sum := sum + A[i]*xpower;
    xpower := xpower*x;
  end for;
end PolynomialEvaluator3;

class NamedCall
  Real p;
  Real q;
  Real r;
equation
  p = PolynomialEvaluator3(A = {1, 2, 3, 4}, x = 21);
  q = PolynomialEvaluator3(x = time, A = {1, 2, 3, 4});
  r = PolynomialEvaluator3(A = {5, 6});
end NamedCall;
"""


def test_named_array_arguments(tmp_path):
    mod = load(write(tmp_path, "NamedCall", PUBLISHED), options=Options(model="NamedCall"))
    t = np.linspace(0.0, 2.0, 5)
    res = mod.simulate(t, None)
    np.testing.assert_array_equal(res["p"], 1 + 2 * 21 + 3 * 21 ** 2 + 4 * 21 ** 3)
    np.testing.assert_allclose(res["q"], 1 + 2 * t + 3 * t ** 2 + 4 * t ** 3, rtol=1e-14)
    np.testing.assert_array_equal(res["r"], 11.0)            # x = 1.0 by default
