"""A relation on an unknown of the algebraic loop it is in (a mixed system, Modelica's term) is
refused by name: OpenModelica's testsuite model discreteRelations (events/discreteRelations.mos)
checked and then crashed at run time (the generated code read y before the loop solved for it).
A relation on a variable computed outside the loop is fine: against the closed form."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

MIXED = """
model PiecewiseLinear
  Real x;
  Real y(start = 1/3);
  Real z(start = 2/3);
equation
  x = sin(time);
  x + (if y > 0 then 2*y else y) - z = 0;
  3*x + y - 1 + z = 0;
annotation(experiment(StartTime = 0, StopTime = 6.28, Tolerance = 1e-06, Interval = 0.001));
end PiecewiseLinear;
"""

OUTSIDE = """
model SwitchOutsideTheLoop
  Real x;
  Real y;
  Real z;
  Real s(start = 0, fixed = true);
equation
  x = sin(time);
  x + (if x > 0 then 2*y else y) - z = 0;
  3*x + y - 1 + z = 0;
  der(s) = y;
end SwitchOutsideTheLoop;
"""


def test_a_condition_on_an_unknown_of_its_loop_is_refused(tmp_path):
    with pytest.raises(MdlError, match=r"PiecewiseLinear\.mdl:7:3: error: the condition 'y > 0' depends on 'y', "
                                       r"which the algebraic loop it is in solves for \(unknowns y, z\)"):
        load(write(tmp_path, "PiecewiseLinear", MIXED))


def test_a_condition_on_a_variable_outside_the_loop_switches_it(tmp_path):
    mod = load(write(tmp_path, "SwitchOutsideTheLoop", OUTSIDE))
    t = np.linspace(0.0, 6.0, 61)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    x = np.sin(t)
    y = (1 - 4 * x) / (1 + np.where(x > 0, 2, 1))
    np.testing.assert_allclose(res["y"], y, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(res["z"], 1 - 3 * x - y, rtol=1e-9, atol=1e-12)
