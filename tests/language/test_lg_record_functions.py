"""Records as the inputs, outputs and locals of functions (Modelica 12.2), passed by their fields:
a record output assigned in an algorithm and in an equation, a record input and a protected
record, against scipy's solve_ivp on the hand-written equations; a record output in an algebraic
loop (OpenModelica's ComplexAlgebraicLoop) against brentq; and the messages of what is refused."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from .helpers import RTOL, messages, model_path, relative_error, simulate

PATH = model_path("RecordFunctions.mdl")


def test_record_outputs_inputs_and_locals_against_solve_ivp():
    res = simulate(PATH, "RecordFunctions.Orbit", t_end=2.0, n=41)
    t = res.t
    ref = solve_ivp(lambda s, y: [1 + 0.5 * (1 + s) * np.sin(y[0])], (0, 2), [0.0], t_eval=t,
                    rtol=1e-12, atol=1e-12).y[0]
    assert relative_error(res["phi"], ref) < RTOL
    assert relative_error(res["p.x"], (1 + t) * np.cos(ref)) < RTOL
    assert relative_error(res["p.y"], (1 + t) * np.sin(ref)) < RTOL
    assert relative_error(res["q.x"], 2 * np.cos(-ref)) < RTOL
    assert relative_error(res["q.y"], 2 * np.sin(-ref)) < RTOL
    assert relative_error(res["n"], 4 * (1 + t) ** 2) < RTOL


def test_a_record_output_in_an_algebraic_loop():
    res = simulate(PATH, "RecordFunctions.Loop", t_end=2.0, n=21)
    x = np.array([brentq(lambda v: v - 2 - np.sin(s) - 0.5 * np.cos(v), -10, 10, xtol=1e-14) for s in res.t])
    assert relative_error(res["x"], x) < RTOL
    assert relative_error(res["r.x"], np.cos(x)) < RTOL and relative_error(res["r.y"], np.sin(x)) < RTOL


_RECORD = "record P\n  Real x;\n  Real y;\nend P;\n"


@pytest.mark.parametrize("function, use, expected", [
    ("function f\n  input Real u;\n  output P p;\n  output Real z;\nalgorithm\n  p.x := u;\n  p.y := u;\n"
     "  z := u;\nend f;\n", "  (a, b) = f(time);",
     "a record output of a function with several outputs is not supported ('f'): a record output must be the "
     "function's only output"),
    ("function f\n  input Real u;\n  output P p;\nalgorithm\n  p := P(u, u);\nend f;\n", "  a = f(time);",
     "'p': a record variable of a function is used by its fields (p.x, p.y), not as a whole"),
    ("function f\n  input P p;\n  output Real z;\nalgorithm\n  z := p.x;\nend f;\n", "  b = f(P(1, 2));",
     "the record input 'p' of 'f' must be given a record variable of the model (a record constructor or "
     "expression is not supported)"),
])
def test_records_in_functions_outside_the_language_are_refused(tmp_path, function, use, expected):
    path = tmp_path / "M.mdl"
    path.write_text(_RECORD + function + f"model M\n  P a;\n  Real b;\nequation\n{use}\nend M;\n")
    found = [m for _, _, m in messages(str(path), "M")]
    assert expected in found, found
