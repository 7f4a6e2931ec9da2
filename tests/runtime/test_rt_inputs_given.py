"""A forward module's inputs must be given as numbers: ``simulate(t, None)`` on a model with an
input, or an input holding NaN, is refused naming the input (both gave NaN inside the solver and a
far-away message: "the step size fell below the resolution of t"). Given, the input drives the
closed form x' = -x + u, x(0) = 0: x = 1 - exp(-t) for u = 1."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

MODEL = """
    block Lag
      input Real u;
      output Real x(start = 0, fixed = true);
    equation
      der(x) = -x + u;
    end Lag;
"""


@pytest.fixture(scope="module")
def lag(tmp_path_factory):
    return load(write(tmp_path_factory.mktemp("lag"), "Lag", MODEL), "forward")


def test_no_value_for_an_input_names_it(lag):
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match=r"no values for the inputs u: give u"):
        lag.simulate(t, None)


def test_a_nan_input_names_the_input_and_the_time(lag):
    t = np.linspace(0.0, 1.0, 11)
    u = np.ones(11)
    u[3] = np.nan
    with pytest.raises(ValueError, match=r"the input 'u' is nan at t = 0\.3 s \(sample 3\)"):
        lag.simulate(t, u)


def test_a_given_input_drives_the_closed_form(lag):
    t = np.linspace(0.0, 1.0, 11)
    res = lag.simulate(t, 1.0, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(res["x"] - (1.0 - np.exp(-t)))) < 1e-8
