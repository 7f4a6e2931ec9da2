"""replaceable / redeclare (Modelica 7.3) in the common forms, short classes with modifiers,
final elements: each circuit against its analytic solution v_C = V (1 - exp(-t/(R C))), the short
class against rumoca too."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import RTOL, messages, model_path, relative_error, rumoca_run, simulate

PATH = model_path("Replaceable.mdl")


def charging(t, v, r, c=0.5):
    return v * (1 - np.exp(-t / (r * c)))


def test_a_redeclared_class_and_component_in_modifiers():
    res = simulate(PATH, "Circuit", t_end=2.0)
    t = res.t
    assert relative_error(res["a.C.v"], charging(t, 2, 1.0)) < RTOL           # as declared
    assert relative_error(res["b.C.v"], charging(t, 2, 1 / 4)) < RTOL         # Load = Conductor(G = 4)
    assert relative_error(res["c.C.v"], charging(t, 3, 0.25)) < RTOL          # source, and Load = Resistor(R = 0.25)
    assert relative_error(res["b.load.i"], 4 * res["b.load.v"]) < RTOL


def test_a_redeclaration_in_an_extends_clause():
    res = simulate(PATH, "Extended", t_end=2.0)
    assert relative_error(res["C.v"], charging(res.t, 2, 1 / 0.5)) < RTOL


def test_a_redeclared_element_of_a_class_body():
    res = simulate(PATH, "Replaced", t_end=2.0)
    assert relative_error(res["C.v"], charging(res.t, 5, 1.0)) < RTOL


def test_a_redeclared_class_of_a_class_body():
    res = simulate(PATH, "BodyClass", t_end=2.0)
    assert relative_error(res["C.v"], charging(res.t, 2, 1 / 4)) < RTOL


SHORT = """model Decay
  parameter Real k = 1;
  Real x(start = 1, fixed = true);
equation
  der(x) = -k*x;
end Decay;

model Fast = Decay(k = 3) "a short class with a modifier";

model Top
  Fast f;
  Fast g(k = 0.5);
end Top;
"""


def test_a_short_class_keeps_its_modifiers_as_rumoca_does(tmp_path):
    path = tmp_path / "Short.mdl"
    path.write_text(SHORT)
    theirs = rumoca_run(str(path), "Top", t_end=1.0, dt=0.05, tmp_dir=tmp_path)
    res = simulate(str(path), "Top", t_end=1.0, n=theirs["time"].size)
    assert relative_error(res["f.x"], np.exp(-3 * res.t)) < RTOL          # k = 3 was lost before
    assert relative_error(res["g.x"], np.exp(-0.5 * res.t)) < RTOL
    assert relative_error(res["f.x"], theirs["f.x"]) < RTOL and relative_error(res["g.x"], theirs["g.x"]) < RTOL


@pytest.mark.parametrize("text, expected", [
    ("model D\n  final parameter Real k = 1;\n  Real x;\nequation\n  der(x) = -k*x;\nend D;\n"
     "model M\n  D d(k = 2);\nend M;\n", (8, 7, "'k' is declared final in 'D' and cannot be modified")),
    ("model D\n  Real x;\nequation\n  der(x) = -x;\nend D;\nmodel M\n  inner outer D d;\nend M;\n",
     (7, 3, "'inner outer' elements are not supported ('d'): declare it 'inner' in the model that shares it "
            "and 'outer' in the ones that use it")),
])
def test_refused_forms_name_their_place(tmp_path, text, expected):
    path = tmp_path / "F.mdl"
    path.write_text(text)
    assert expected in messages(str(path), "M"), messages(str(path), "M")


FUNCTIONS = """package Lib
  function f
    input Real x;
    output Real y;
  algorithm
    y := x;
  end f;
  function g
    input Real x;
    output Real y;
  algorithm
    y := 2*x;
  end g;
  model M
    replaceable function h = f "a short function class: f under another name";
    Real z;
  equation
    z = h(time);
  end M;
end Lib;
model Top
  Lib.M m;
end Top;
"""


def test_a_short_function_class_is_its_base_function(tmp_path):
    path = tmp_path / "Fun.mdl"
    path.write_text(FUNCTIONS)
    res = simulate(str(path), "Top", t_end=1.0, n=11)
    assert relative_error(res["m.z"], res.t) < RTOL


def test_redeclaring_a_function_is_refused_not_ignored(tmp_path):
    path = tmp_path / "Fun.mdl"
    path.write_text(FUNCTIONS.replace("  Lib.M m;", "  Lib.M m(redeclare function h = Lib.g);"))
    assert (22, 30, "redeclaring the function 'h' is not supported (models, blocks, connectors, records and "
                    "types can be redeclared)") in messages(str(path), "Top")


CONSTRAINED = """
model Constrained
  model Source "a decay towards k"
    parameter Real k = 1;
    parameter Real tau = 1;
    Real y(start = 0, fixed = true);
  equation
    tau*der(y) = k - y;
  end Source;
  model FastSource
    extends Source(tau = 0.25);
  end FastSource;
  model Holder
    replaceable Source a constrainedby Source(k = 5);
    replaceable Source b(k = 6) constrainedby Source(k = 5);
  end Holder;
  Holder plain "constraint k = 5 on a; b's own k = 6 over it";
  Holder over(a(k = 7)) "an outer modifier over the constraint";
  Holder swapped(redeclare FastSource a, redeclare FastSource b) "redeclared: the constraint's k = 5 stays";
  Holder own(redeclare FastSource a(k = 9)) "the redeclaration's own k over the constraint";
end Constrained;
"""


def test_constrainedby_modifiers_apply_to_the_declaration_and_to_its_redeclarations(tmp_path):
    """Modelica 7.3.2: the modifiers of a constraining clause apply to the declaration and to
    every redeclaration of it, below the declaration's own (dropped by a redeclaration) and the
    redeclaration's; each trajectory against y = k (1 - exp(-t/tau))."""
    path = tmp_path / "Constrained.mdl"
    path.write_text(CONSTRAINED, encoding="utf-8")
    res = simulate(str(path), t_end=2.0)
    t = res.t
    expected = {"plain.a.y": (5, 1), "plain.b.y": (6, 1), "over.a.y": (7, 1), "over.b.y": (6, 1),
                "swapped.a.y": (5, 0.25), "swapped.b.y": (5, 0.25), "own.a.y": (9, 0.25)}
    for name, (k, tau) in expected.items():
        assert relative_error(res[name], k * (1 - np.exp(-t / tau))) < RTOL, name
