"""Regression tests for compiler fixes found while composing the powertrain library.

Each test is a small model written to a temporary folder, analysed with ``analyse_file``.
"""
import textwrap

import numpy as np
import sympy as sp

from mdlsim.compiler.algebra import solve_explicit
from mdlsim.compiler.pipeline import analyse_file, generate, import_text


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


def test_states_keep_their_top_level_names(tmp_path):
    # the differentiated component variable used to win over the top-level alias: states were
    # named 'tank.h' instead of 'h'
    _write(tmp_path, "Tank", """
        model Tank "Tank"
          Real h(start=2) "Level";
        equation
          der(h) = -0.5*h;
        end Tank;
        """)
    path = _write(tmp_path, "TopTank", """
        model TopTank "Top"
          output Real y "Twice the level";
          Real h "Level";
          Real q "Derived";
          Tank tank "Tank";
        equation
          h = tank.h;
          q = 3*h;
          y = 2*h;
        end TopTank;
        """)
    c = analyse_file(path)
    assert c.statespace.states == ("h",)
    assert [float(v) for v in c.statespace.x0] == [2.0]
    (f,) = c.statespace.f
    assert sp.simplify(f - (-0.5*sp.Symbol("h", real=True))) == 0


def test_derivative_follows_a_kept_alias_that_is_dropped_later(tmp_path):
    # after 'a = b' moved der(b) onto a, a later alias 'c = 2*a' (c kept, top level) must rewrite
    # der(a) as well; the set of differentiated variables was not updated and der(a) dangled
    _write(tmp_path, "Leaf", """
        model Leaf "Leaf"
          Real b(start=1) "State";
        equation
          der(b) = -b;
        end Leaf;
        """)
    _write(tmp_path, "Mid", """
        model Mid "Middle"
          Real a "Copy";
          Leaf leaf "Leaf";
        equation
          a = leaf.b;
        end Mid;
        """)
    path = _write(tmp_path, "TopMid", """
        model TopMid "Top"
          output Real c "Twice the state";
          Mid mid "Middle";
        equation
          c = 2*mid.a;
        end TopMid;
        """)
    c = analyse_file(path)
    assert c.statespace.states == ("c",)
    (f,) = c.statespace.f
    assert sp.simplify(f + sp.Symbol("c", real=True)) == 0
    assert float(c.statespace.x0[0]) == 2.0


def test_explicit_solve_refuses_a_coefficient_that_vanishes_in_a_branch():
    # der(w_e) = if w > w_idle then der(w) else 0 does not determine der(w) at idle; solving it
    # for der(w) divided by the Piecewise and put zoo into the generated code (launch clutch)
    x, y, w = sp.symbols("x y w", real=True)
    residual = x - sp.Piecewise((y, w > 1), (0, True))
    assert solve_explicit(residual, y) is None
    assert solve_explicit(residual, x) == sp.Piecewise((y, w > 1), (0, True))
