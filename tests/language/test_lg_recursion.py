"""A recursive function inlined with constant arguments ends where its if-expression's condition
is decided (OpenModelica's testsuite: fac(5) in a model); one whose recursion depends on a value
known only at run time is refused by name."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

FACTORIAL = """
model Factorial
  function fac
    input Integer x;
    output Integer y;
  algorithm
    y := if x > 0 then x*fac(x - 1) else 1;
  end fac;
  constant Integer x = 5;
  Integer y1;
  Real z(start = 0, fixed = true);
equation
  y1 = fac(x);
  der(z) = fac(3);
end Factorial;
"""


def test_a_recursive_function_of_constants_is_inlined(tmp_path):
    mod = load(write(tmp_path, "Factorial", FACTORIAL))
    t = np.linspace(0.0, 1.0, 5)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(res["y1"], math.factorial(5))
    np.testing.assert_allclose(res["z"], math.factorial(3)*t, rtol=1e-10)


def test_a_recursion_on_a_parameter_is_refused(tmp_path):
    text = FACTORIAL.replace("constant Integer x = 5;", "parameter Integer x = 5;")
    with pytest.raises(MdlError, match=r"function 'Factorial.fac' calls itself recursively"):
        load(write(tmp_path, "Factorial", text))
