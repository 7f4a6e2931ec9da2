"""Modelica's built-in operators beyond the mathematical functions: homotopy() (the simulation
takes its actual expression, positional or named), semiLinear() (a kink at 0, an event there),
against closed forms; and the operators that are not supported, each refused at its call with
its name and why, not as an "unknown function"."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.language.helpers import messages, relative_error, simulate

T_END = 2.0
T = np.linspace(0.0, T_END, 101)
X = np.exp(-T)                 # der(x) = -x, x(0) = 1


def _model(tmp_path, body: str) -> str:
    path = tmp_path / "Op.mdl"
    path.write_text("model Op\n  Real x(start = 1, fixed = true);\n  Real y;\nequation\n  der(x) = -x;\n"
                    f"  {body}\nend Op;\n", encoding="utf-8")
    return str(path)


@pytest.mark.parametrize("body, factor", [("y = homotopy(2*x, 0);", 2.0),
                                          ("y = homotopy(actual = 3*x, simplified = x);", 3.0),
                                          ("y = homotopy(simplified = 0, actual = x);", 1.0)])
def test_homotopy_is_its_actual_expression(tmp_path, body, factor):
    res = simulate(_model(tmp_path, body), t_end=T_END)
    assert relative_error(res["y"], factor * X) < 1e-8


def test_semilinear_has_each_slope_on_its_side_of_zero(tmp_path):
    # x - 0.5 changes sign at t = ln 2: y = 2 (x - 0.5) before, 3 (x - 0.5) after
    res = simulate(_model(tmp_path, "y = semiLinear(x - 0.5, 2, 3);"), t_end=T_END)
    expected = np.where(T < math.log(2), 2.0, 3.0) * (X - 0.5)
    assert relative_error(res["y"], expected) < 1e-8


@pytest.mark.parametrize("call, why", [
    ("spatialDistribution(x)", "history of a transported quantity"),
    ("cardinality(x)", "counts connections"),
    ("inStream(x)", "stream connectors are not supported"),
    ("actualStream(x)", "stream connectors are not supported"),
    ("noClock(x)", "a clocked value read without its clock"),
    ("activeState(x)", "state machines"),
])
def test_an_unsupported_operator_is_refused_by_name_at_its_call(tmp_path, call, why):
    found = messages(_model(tmp_path, f"y = {call};"))
    name = call.split("(")[0]
    assert [(line, col) for line, col, _ in found] == [(6, 7)]
    assert found[0][2].startswith(f"the Modelica operator '{name}()' is not supported: ")
    assert why in found[0][2]


def test_homotopy_with_one_argument_is_an_error_at_the_call(tmp_path):
    assert messages(_model(tmp_path, "y = homotopy(x);")) == [
        (6, 7, "homotopy(actual, simplified) takes 2 arguments")]
