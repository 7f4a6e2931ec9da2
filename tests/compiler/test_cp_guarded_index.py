"""An index guarded by an if-expression decided when the model is compiled: ``if i == 1 then 0
else T[i-1]`` and ``if i == n then 0 else T[i+1]`` inside comprehensions and for-equations (the
way Modelica by Example's heat rods are written). T[0] and T[n+1] stand in the branch not taken
and are no error; a rod of four cells against scipy on the hand-written right-hand side."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

ROD = """
    model GuardedRod
      parameter Integer n = 4;
      parameter Real k = 2.0, h = 0.5, Tamb = 20;
      Real T[n](start = {100, 80, 60, 40}, each fixed = true);
      Real Q[n];
    equation
      Q = {(if i == n then h*(T[i] - Tamb) else k*(T[i] - T[i+1])) for i in 1:n};
      for i in 1:n loop
        der(T[i]) = (if i == 1 then 0 else Q[i-1]) - Q[i];
      end for;
    end GuardedRod;
"""


def _reference(t):
    k, h, tamb, n = 2.0, 0.5, 20.0, 4

    def rhs(_, T):
        Q = np.array([h * (T[i] - tamb) if i == n - 1 else k * (T[i] - T[i + 1]) for i in range(n)])
        return np.array([(0.0 if i == 0 else Q[i - 1]) - Q[i] for i in range(n)])

    sol = solve_ivp(rhs, (t[0], t[-1]), [100.0, 80.0, 60.0, 40.0], t_eval=t, rtol=1e-12, atol=1e-12,
                    method="DOP853")
    return sol.y


def test_guarded_indices_against_scipy(tmp_path):
    mod = load(write(tmp_path, "GuardedRod", ROD), "forward")
    t = np.linspace(0.0, 2.0, 21)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-10)
    ref = _reference(t)
    for i in range(4):
        assert np.max(np.abs(res[f"T[{i + 1}]"] - ref[i])) < 1e-6 * 100


def test_an_index_out_of_bounds_in_the_branch_taken_is_still_refused(tmp_path):
    path = write(tmp_path, "BadRod", ROD.replace("if i == 1 then 0 else Q[i-1]", "if i == 2 then 0 else Q[i-1]"))
    with pytest.raises(MdlError, match=r"BadRod.mdl:\d+:\d+: error: index 0 of 'Q' is out of its bounds 1..4"):
        load(path, "forward")
