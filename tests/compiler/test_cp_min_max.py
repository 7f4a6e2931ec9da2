"""min and max of two expressions that share a variable: min(SOC - SOC_min, SOC_max - SOC) made sympy's
Piecewise recurse without end (an internal error of mdlc, RecursionError); the compiler writes
such a condition as a difference against 0. The values against the closed form."""
from __future__ import annotations

import numpy as np

from .helpers import module, write

WINDOW = """
model Window "distances of a state of charge to the ends of its window"
  parameter Real SOC_min(unit="1") = 0.05 "Lower end";
  parameter Real SOC_max(unit="1") = 0.95 "Upper end";
  input Real u(unit="1", start=0) "Rate";
  output Real SOC(unit="1", start=0.3) "State of charge";
  Real d(unit="1") "Distance to the nearer end";
  Real e(unit="1") "Distance to the farther end";
equation
  der(SOC) = u;
  d = min(SOC - SOC_min, SOC_max - SOC);
  e = max(SOC - SOC_min, SOC_max - SOC);
end Window;
"""


def test_min_and_max_of_two_differences_sharing_a_variable(tmp_path):
    path = write(tmp_path, "Window", WINDOW)
    fwd = module(path, "forward")
    t = np.linspace(0.0, 1.0, 21)
    r = fwd.simulate(t, np.full((1, t.size), 0.5), rtol=1e-10, atol=1e-12)
    soc = 0.3 + 0.5 * t                                 # through the middle of the window at t = 0.4
    assert np.max(np.abs(r["SOC"] - soc)) < 1e-9
    assert np.max(np.abs(r["d"] - np.minimum(soc - 0.05, 0.95 - soc))) < 1e-9
    assert np.max(np.abs(r["e"] - np.maximum(soc - 0.05, 0.95 - soc))) < 1e-9
    inv = module(path, "inverse")                       # the inverse compiles too (it crashed)
    y = {"SOC": np.vstack([soc, np.full(t.size, 0.5)])}
    assert np.allclose(inv.simulate(t, y)["u"], 0.5, rtol=0, atol=1e-9)
