"""A switch located at the very start of a scipy step (abs(v) with v(0) = 0) ends a call that took
no step; its instant's grid point holds the state, not the next point's value. c2873eb's fix for
the braked model's duplicated switch time dropped that step and left the first grid point to the
next call: x(0) came out as x(0.05) with exit 0. Against solve_ivp on the hand-written equations."""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write

OSCILLATOR = """
model DampedAtRest
  Real x(start = 1, fixed = true), v(start = 0, fixed = true);
equation
  der(x) = v;
  der(v) = -4*x - 0.3*v*abs(v);
end DampedAtRest;
"""


def test_the_first_grid_point_is_the_start_on_the_scipy_path(tmp_path):
    mod = load(write(tmp_path, "DampedAtRest", OSCILLATOR))
    t = np.linspace(0.0, 2.0, 41)
    ref = solve_ivp(lambda _, z: [z[1], -4*z[0] - 0.3*z[1]*abs(z[1])], (0.0, 2.0), [1.0, 0.0], t_eval=t,
                    rtol=1e-11, atol=1e-12).y
    for method in ("LSODA", "Radau", "RK45"):
        res = mod.simulate(t, None, rtol=1e-10, atol=1e-12, method=method)
        assert res["x"][0] == 1.0 and res["v"][0] == 0.0, method
        np.testing.assert_allclose(res["x"], ref[0], atol=1e-7, err_msg=method)
