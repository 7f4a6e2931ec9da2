"""A forward run's variables that leave their equation's domain are not a silent NaN: the states
are checked as the run goes, and an output or algebraic variable that is NaN or infinite on the
grid is warned of, naming it and the first such time (OpenModelica stops at the division by
zero; here the run's states are right and the variable is undefined there)."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

SQRT_NEGATIVE = """
model SqrtNeg
  Real x(start = 0, fixed = true);
  Real y = sqrt(1 - time);
  output Real r = 1/(time - 1.5);
equation
  der(x) = 1;
end SqrtNeg;
"""


def test_an_undefined_algebraic_variable_and_output_are_named(tmp_path):
    mod = load(write(tmp_path, "SqrtNeg", SQRT_NEGATIVE))
    t = np.linspace(0.0, 2.0, 5)
    with pytest.warns(RuntimeWarning, match=r"the output 'r' is NaN or infinite at t = 1\.5 s \(1 of 5 points\)"):
        res = mod.simulate(t, None, method="LSODA")
    with pytest.warns(RuntimeWarning, match=r"the algebraic variable 'y' is NaN or infinite at t = 1\.5 s "
                                            r"\(2 of 5 points\): its equation is undefined there"):
        y = res["y"]
    np.testing.assert_array_equal(y[:3], np.sqrt(1 - t[:3]))
    np.testing.assert_allclose(res["x"], t, rtol=1e-9)
