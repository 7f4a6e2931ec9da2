"""Regression tests for compiler fixes found while composing the powertrain library.

Each test is a small model written to a temporary folder, analysed with ``analyse_file``.
"""
import textwrap

import numpy as np
import pytest
import sympy as sp

from compiler.algebra import solve_explicit
from compiler.pipeline import analyse_file, generate, import_text


def _write(tmp_path, name, text):
    path = tmp_path / f"{name}.mdl"
    path.write_text(textwrap.dedent(text))
    return path


def test_component_integer_input_bound_to_a_top_level_input_by_an_equation(tmp_path):
    # 'sub.k = k;' used to be left as a discrete equation ("discrete variable 'sub.k' must be a
    # parameter, a top-level input, or equal to one"): inputs were not alias targets
    _write(tmp_path, "Sub", """
        model Sub "Gain chosen by an integer"
          input Integer k "Selector";
          Real x(start=1) "State";
        equation
          der(x) = -(if k <= 1 then 1 else 2)*x;
        end Sub;
        """)
    path = _write(tmp_path, "Top", """
        model Top "Top"
          input Integer k(start=1) "Selector";
          input Real u "Input";
          output Real y "Output";
          Sub sub "Component";
          Real e "Input copy";
        equation
          sub.k = k;
          e = 2*u;
          y = sub.x + e;
        end Top;
        """)
    c = analyse_file(path)
    aliases = {a.name: a for a in c.structured.aliases}
    assert aliases["sub.k"].target == "k" and aliases["sub.k"].coefficient == 1
    assert aliases["e"].target == "u" and aliases["e"].coefficient == 2   # continuous inputs too
    assert c.statespace.known == ("k",) and c.statespace.inputs == ("u",)
    mod = import_text(generate(path, "forward")[0], "fix_integer_input")
    x = np.array([[3.0, 3.0]])
    f = mod.rhs(np.zeros(2), x, np.array([[0.5, 0.5]]), None, {"k": np.array([1, 2])})
    assert np.allclose(f, [[-3.0, -6.0]])
    assert np.allclose(mod.outputs(0.0, np.array([3.0]), np.array([0.5]), None, {"k": 1}), [4.0])


def test_explicit_solve_refuses_a_coefficient_that_vanishes_in_a_branch():
    # der(w_e) = if w > w_idle then der(w) else 0 does not determine der(w) at idle; solving it
    # for der(w) divided by the Piecewise and put zoo into the generated code (launch clutch)
    x, y, w = sp.symbols("x y w", real=True)
    residual = x - sp.Piecewise((y, w > 1), (0, True))
    assert solve_explicit(residual, y) is None
    assert solve_explicit(residual, x) == sp.Piecewise((y, w > 1), (0, True))
