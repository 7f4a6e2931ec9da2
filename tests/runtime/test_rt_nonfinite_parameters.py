"""A parameter that is not a number stops the run naming it: a computed one that is NaN or
infinite (its binding, or a function's result), or a NaN given. Before, such a model ran with NaN
columns and exit 0 where it had no states (OpenModelica's ArrayInitSorting), or stopped with a
misleading "step size fell below the resolution of t"."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.common import SimulationError
from tests.compiler.helpers import write

NAN_PARAMETER = """
model NanParameter
  parameter Real q = 1;
  parameter Real p = log(-q);
  parameter Real r = exp(q);
  Real y = p + r;
end NanParameter;
"""


def test_a_computed_nan_parameter_is_named(tmp_path):
    mod = load(write(tmp_path, "NanParameter", NAN_PARAMETER))
    with pytest.raises(SimulationError, match=r"the parameter 'p' = log\(-q\) is nan"):
        mod.simulate(np.linspace(0.0, 1.0, 3), None)


def test_a_computed_infinite_parameter_is_named(tmp_path):
    mod = load(write(tmp_path, "NanParameter", NAN_PARAMETER.replace("log(-q)", "log(q)")))
    with pytest.raises(SimulationError, match=r"the parameter 'r' = exp\(q\) is inf"):
        mod.simulate(np.linspace(0.0, 1.0, 3), None, p={"q": 1000.0})


def test_a_nan_given_is_named_and_finite_values_run(tmp_path):
    mod = load(write(tmp_path, "NanParameter", NAN_PARAMETER.replace("log(-q)", "log(q + 1)")))
    with pytest.raises(SimulationError, match=r"the parameter 'q' is nan"):
        mod.simulate(np.linspace(0.0, 1.0, 3), None, p={"q": float("nan")})
    res = mod.simulate(np.linspace(0.0, 1.0, 3), None, p={"q": 3.0})
    np.testing.assert_allclose(res["y"], np.log(4.0) + np.exp(3.0))
