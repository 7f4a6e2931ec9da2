"""``der(x) = x`` is a state equation, not a singular system: the structural test that merges each
state with its derivative must count the pair structurally (substituting der(x) -> x cancelled the
residual der(x) - x to 0 and refused the model as "structurally singular"). Closed forms:
x = exp(t), p = exp(t) - 1, and y = exp(-t) for der(y) = -y beside them."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write


def test_growth_equal_to_the_state_compiles_and_runs(tmp_path):
    mod = load(write(tmp_path, "Growth", """
        model Growth
          Real p(start = 0, fixed = true);
          Real x(start = 1, fixed = true);
          Real y(start = 1, fixed = true);
        equation
          der(p) = x;
          der(x) = x;
          der(y) + y = 0;
        end Growth;
    """), "forward")
    t = np.linspace(0.0, 2.0, 21)
    res = mod.simulate(t, None, method="LSODA", rtol=1e-11, atol=1e-12)
    assert np.max(np.abs(res["x"] / np.exp(t) - 1)) < 1e-8
    assert np.max(np.abs(res["p"] - (np.exp(t) - 1))) / (np.exp(2) - 1) < 1e-8
    assert np.max(np.abs(res["y"] / np.exp(-t) - 1)) < 1e-8
