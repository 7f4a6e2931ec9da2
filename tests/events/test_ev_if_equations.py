"""If-equations (Modelica 8.3.4): each branch the same number of equations, switched with the same
events as if-expressions; against closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import analyse_file, module, write

TIGHT = dict(rtol=1e-10, atol=1e-12)

PIECES = """
    model IfPieces "x' = 1, then -x, then 2 t"
      Real x(start = 0, fixed = true);
      Real y;
    equation
      if time < 1 then
        y = 1;
      elseif time < 2 then
        y = -x;
      else
        y = 2*time;
      end if;
      der(x) = y;
    end IfPieces;
"""


def _pieces_exact(t):
    x1 = np.exp(-(t - 1.0))
    x2 = math.exp(-1.0) + t ** 2 - 4.0
    return np.where(t <= 1, t, np.where(t <= 2, x1, x2))


def test_if_equation_on_time(tmp_path):
    mod = module(write(tmp_path, "IfPieces", PIECES))
    t = np.linspace(0.0, 3.0, 61)
    res = mod.simulate(t, None, **TIGHT)
    exact = _pieces_exact(t)
    assert np.max(np.abs(res["x"] - exact)) / np.max(np.abs(exact)) < 1e-8
    assert res.stats["events"] == 2


def test_branches_that_solve_different_variables(tmp_path):
    """Where x > 0, a = 2 b and b = x; else b = -x and a = b: a = 2|x| above zero, |x| below."""
    mod = module(write(tmp_path, "IfSolve", """
        model IfSolve
          Real x(start = 1, fixed = true);
          Real a;
          Real b;
        equation
          der(x) = -1;
          if x > 0 then
            a = 2*b;
            b = x;
          else
            b = -x;
            a = b;
          end if;
        end IfSolve;
    """))
    t = np.linspace(0.0, 2.0, 41)
    res = mod.simulate(t, None, **TIGHT)
    x = 1.0 - t
    assert np.max(np.abs(res["x"] - x)) < 1e-12
    assert np.max(np.abs(res["a"] - np.where(x > 0, 2 * x, -x))) < 1e-10


def test_branches_paired_by_position(tmp_path):
    """y + x = 1 before t = 1, 2 y = x after: no branch writes 'y = ...', so the residuals pair:
    x' = 1 - x, then x' = x / 2."""
    mod = module(write(tmp_path, "IfResiduals", """
        model IfResiduals
          Real x(start = 0, fixed = true);
          Real y;
        equation
          der(x) = y;
          if time < 1 then
            y + x = 1;
          else
            2*y = x;
          end if;
        end IfResiduals;
    """))
    t = np.linspace(0.0, 2.0, 41)
    res = mod.simulate(t, None, **TIGHT)
    x1 = 1.0 - math.exp(-1.0)
    exact = np.where(t <= 1, 1.0 - np.exp(-t), x1 * np.exp((t - 1.0) / 2.0))
    assert np.max(np.abs(res["x"] - exact)) < 1e-9


def test_if_equation_in_the_initial_equations(tmp_path):
    mod = module(write(tmp_path, "IfInitial", """
        model IfInitial
          parameter Real k = 2;
          Real x;
        initial equation
          if k > 1 then
            x = k;
          else
            der(x) = 0;
          end if;
        equation
          der(x) = 1 - x;
        end IfInitial;
    """))
    assert mod.initial_state() == pytest.approx([2.0])
    assert mod.initial_state(p={"k": 0.5}) == pytest.approx([1.0])


def test_branches_with_different_numbers_of_equations_are_refused(tmp_path):
    path = write(tmp_path, "IfUnbalanced", """
        model IfUnbalanced
          Real x(start = 0);
          Real y;
        equation
          if time < 1 then
            y = 1;
            der(x) = y;
          else
            y = 2;
          end if;
        end IfUnbalanced;
    """)
    with pytest.raises(MdlError) as err:
        analyse_file(path)
    diag = err.value.diagnostics[0]
    assert diag.span is not None and diag.span.line == 5
    assert "2 equations in the 'then' branch and 1 equation in the 'else' branch" in diag.message
