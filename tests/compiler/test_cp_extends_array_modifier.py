"""An array parameter of the extending class used in its extends-modifier (``extends Base(A = S)``
with S declared after the extends clause, as Modelica by Example's RotationalSMD_Concat writes it):
whole, scaled, and element by element in a matrix literal. x' = A x with A = diag(-1, -2)
(and twice that) against the exponentials."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from tests.compiler.helpers import write

PACKAGE = """
    package ExtArr
      model Base
        parameter Integer n = 2;
        parameter Real A[n, n] = fill(0, n, n);
        Real x[n](each start = 1, each fixed = true);
      equation
        der(x) = A*x;
      end Base;
      model Whole
        extends Base(n = 2, A = S);
        parameter Real S[2, 2] = [-1, 0; 0, -2];
      end Whole;
      model Scaled
        extends Base(n = 2, A = 2*S);
        parameter Real S[2, 2] = [-1, 0; 0, -2];
      end Scaled;
      model Elements
        extends Base(n = 2, A = [S[1, 1], 0; 0, S[2, 2]]);
        parameter Real S[2, 2] = [-1, 0; 0, -2];
      end Elements;
    end ExtArr;
"""


@pytest.mark.parametrize("name, scale", [("Whole", 1.0), ("Scaled", 2.0), ("Elements", 1.0)])
def test_array_parameter_in_the_extends_modifier(tmp_path, name, scale):
    path = write(tmp_path, "ExtArr", PACKAGE)
    mod = load(path, "forward", Options(model=f"ExtArr.{name}"))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["x[1]"] - np.exp(-scale * t))) < 1e-8
    assert np.max(np.abs(res["x[2]"] - np.exp(-2 * scale * t))) < 1e-8
