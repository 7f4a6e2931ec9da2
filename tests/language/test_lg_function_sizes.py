"""A function whose array output is sized by its Integer input, called with a parameter (DrModelica's
WaveEquationSample: ``Real p[n](start = initialPressure(n))``): the parameter's value sizes it, as it
sizes the model's arrays. The compile stopped with "internal error: TypeError: Cannot convert
symbols to int". Against the closed form x_i = i exp(-t)."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

SIZED_BY_A_PARAMETER = """
model SizedByAParameter
  function ramp
    input Integer n;
    output Real p[n];
  algorithm
    for i in 1:n loop
      p[i] := i;
    end for;
  end ramp;
  parameter Integer m = 3;
  parameter Integer n = m;
  Real x[n](start = ramp(n), each fixed = true);
equation
  der(x) = -x;
end SizedByAParameter;
"""


def test_a_function_output_sized_by_a_parameter(tmp_path):
    mod = load(write(tmp_path, "SizedByAParameter", SIZED_BY_A_PARAMETER))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    for i in (1, 2, 3):
        np.testing.assert_allclose(res[f"x[{i}]"], i*np.exp(-t), rtol=1e-8)


LOCALS_OUT_OF_ORDER = """
model LocalsOutOfOrder
  function foo
    input Integer a;
    input Integer b;
    input Integer c;
    output Real[c] r;
  protected
    Real[c] arr = cat(1, arr0, arr2);
    Real arr0[a] = {i for i in 1:a};
    Real arr2[b] = {i*i for i in 1:b};
  algorithm
    r := arr;
  end foo;
  parameter Integer a = 3;
  parameter Integer b = 2;
  parameter Integer c = a + b;
  parameter Real result[c] = foo(a, b, c);
  Real y = result[5];
end LocalsOutOfOrder;
"""


def test_a_functions_locals_are_bound_in_dependency_order(tmp_path):
    """OpenModelica's ArrayInitSorting: arr is declared before the arrays its binding joins
    (Modelica 12.4.4); it read their NaN pre-fill and the run gave y = NaN with exit 0."""
    mod = load(write(tmp_path, "LocalsOutOfOrder", LOCALS_OUT_OF_ORDER))
    res = mod.simulate(np.linspace(0.0, 1.0, 3), None)
    np.testing.assert_array_equal(res["y"], 4.0)                # {1, 2, 3, 1, 4}[5]
