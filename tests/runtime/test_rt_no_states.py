"""A model without states (a block diagram of sources and algebra, common among Modelica
examples) runs: the compiled integrator, which needs a state, is not taken (it ended in
'cannot be evaluated (a division by zero)'); its variables are the closed form on the grid."""
from __future__ import annotations

import numpy as np

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write


def test_a_model_without_states_runs_and_says_why_not_compiled(tmp_path):
    mod = load(write(tmp_path, "NoState", """
        model NoState
          Modelica.Blocks.Sources.Ramp ramp(height = 2, duration = 1, startTime = 0.5);
          Real y = 2*time + ramp.y;
        end NoState;
    """), "forward")
    t = np.linspace(0.0, 2.0, 21)
    ramp = np.clip(2*(t - 0.5), 0.0, 2.0)
    for method in ("auto", "compiled", "LSODA", "RK45"):
        res = mod.simulate(t, None, method=method)
        assert np.max(np.abs(res["y"] - (2*t + ramp))) < 1e-12, method
        if method in ("auto", "compiled"):
            assert "NoState has no states: nothing to integrate" in res.stats["method"]
