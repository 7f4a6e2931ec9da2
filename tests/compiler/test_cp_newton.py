"""Algebraic loops left to a Newton solve in the generated code."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import module, write

ROOT = """
    model Root "z^2 = x + 3 has two roots; Newton from z's start value picks one (0 would be singular)"
      parameter Real a = 1;
      input Real u(start=0);
      output Real x(start=1);
      Real z(start=START);
    equation
      der(x) = -a*x + u + z;
      z^2 = x + 3 + u;
    end Root;
"""


@pytest.mark.parametrize("start, sign", [(1.5, 1.0), (-1.5, -1.0)])
def test_newton_starts_from_the_start_values(tmp_path, start, sign):
    mod = module(write(tmp_path, "Root", ROOT.replace("START", repr(start))))
    for x in (1.0, 6.0, -2.5):
        f = mod.rhs(0.0, np.array([x]), np.array([0.0]))
        assert f[0] == pytest.approx(-x + sign * np.sqrt(x + 3), rel=1e-12)
    # x' = -x + sqrt(x + 3) (or -sqrt): the solution settles where x = +-sqrt(x + 3)
    t = np.linspace(0.0, 12.0, 25)
    res = mod.simulate(t, np.zeros((1, t.size)), rtol=1e-10, atol=1e-12)
    end = (1 + np.sqrt(13)) / 2 if sign > 0 else (1 - np.sqrt(13)) / 2
    assert res["x"][-1] == pytest.approx(end, rel=1e-4)
