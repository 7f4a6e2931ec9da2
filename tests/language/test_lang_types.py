"""Enumeration types (declaration, literals E.a, comparisons, in if-expressions, as parameters and
in modifiers, Integer(E.a)), Boolean, Integer and String parameters and constants: each model
simulated against rumoca (a Modelica compiler) or its analytic solution, and the messages of
what stays refused."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import RTOL, messages, model_path, relative_error, rumoca_run, simulate

rumoca = pytest.importorskip("rumoca")


def test_enumeration_parameters_select_a_controller_structure_as_rumoca_does(tmp_path):
    path = model_path("ControllerModes.mdl")
    theirs = rumoca_run(path, "ControllerModes", t_end=3.0, dt=0.05, tmp_dir=tmp_path)
    res = simulate(path, "ControllerModes", t_end=3.0, n=theirs["time"].size)
    assert np.allclose(res.t, theirs["time"])
    for name in ("x1", "x2", "pi.xi", "i.xi", "pi.y", "i.y"):
        assert relative_error(res[name], theirs[name]) < RTOL, name


def test_enumeration_values_are_their_literals_numbers():
    from .helpers import forward
    mod = forward(model_path("ControllerModes.mdl"), "ControllerModes")
    assert mod.PARAMETERS["pi.controllerType"] == 2 and mod.PARAMETERS["i.controllerType"] == 3
    assert mod.PARAMETERS["feedForward"] == 0 and mod.PARAMETERS["n"] == 2
    assert "label" not in mod.PARAMETERS                     # a String is no number to set


def write(tmp_path, text: str, name: str = "M") -> str:
    path = tmp_path / f"{name}.mdl"
    path.write_text(text)
    return str(path)


def test_a_boolean_and_an_integer_parameter_in_equations(tmp_path):
    path = write(tmp_path, """model M
  type Mode = enumeration(off, slow, fast);
  parameter Mode mode = Mode.fast;
  parameter Integer k = Integer(mode) "3";
  parameter Boolean on = true;
  constant Boolean invert = false;
  constant Integer m = 2;
  parameter Real rate = if on and not invert then k/m else 0 "1.5";
  parameter String label = "a label, not a number";
  Real x(start = 1, fixed = true);
  Real y(start = 2, fixed = true);
equation
  der(x) = -rate*x;
  der(y) = if mode <> Mode.off and mode < Mode.fast then -y else -2*y;
end M;
""")
    res = simulate(path, t_end=1.0)
    assert relative_error(res["x"], np.exp(-1.5 * res.t)) < RTOL
    assert relative_error(res["y"], 2 * np.exp(-2 * res.t)) < RTOL
    slow = simulate(path, t_end=1.0, p={"mode": 2})         # k = Integer(mode) follows
    assert relative_error(slow["x"], np.exp(-1.0 * slow.t)) < RTOL
    assert relative_error(slow["y"], 2 * np.exp(-slow.t)) < RTOL


@pytest.mark.parametrize("body, expected", [
    ("  type E = enumeration(a, b);\n  parameter E e = E.c;\n  Real x;\nequation\n  x = e;",
     (3, 19, "'c' is not a literal of the enumeration 'M.E'; its literals are a, b")),
    ("  parameter String s = \"x\";\n  Real x;\nequation\n  x = s;",
     (5, 7, "'s' is a String: strings cannot be used in equations")),
    ("  type E = enumeration(:);\n  Real x;\nequation\n  x = 1;",
     (2, 8, "enumeration(:) (an enumeration whose literals a redeclaration gives) is not supported: "
      "list the literals")),
])
def test_refused_type_uses_name_their_place(tmp_path, body, expected):
    found = messages(write(tmp_path, f"model M\n{body}\nend M;\n"))
    line, column, message = expected
    assert (line, column, message) in found, found


def test_if_equations_on_boolean_and_integer_parameters_are_decided_when_compiled():
    from .helpers import forward
    path = model_path("ConditionalDynamics.mdl")
    res = simulate(path, "ConditionalDynamics", t_end=4.0)
    t = res.t
    assert relative_error(res["free.inertia.w"], t) < RTOL                      # no damper connected
    assert relative_error(res["damped.inertia.w"], 2 * (1 - np.exp(-t / 2))) < RTOL
    assert relative_error(res["ideal.y"], res["damped.inertia.w"]) < RTOL       # y = u
    mod = forward(path, "ConditionalDynamics")
    assert "lag.y" in mod.STATES and "ideal.y" not in mod.STATES
    # the parameters that chose the equations are fixed: another value would need other equations
    assert not {"lag.dynamic", "ideal.dynamic", "damped.dampers", "free.dampers"} & set(mod.PARAMETERS)
    assert "lag.T" in mod.PARAMETERS


def test_a_type_that_extends_a_builtin_type_is_its_short_form(tmp_path):
    """``type Len extends Real(start = 2); end Len;`` (the MSL's icon-style long form, OpenModelica
    testsuite ExtendsBasic) is ``type Len = Real(start = 2)``: x(0) = 2 from the type's start."""
    path = tmp_path / "LongType.mdl"
    path.write_text("model LongType\n  type Len \"a length\"\n    extends Real(start = 2, unit = \"m\");\n"
                    "  end Len;\n  Len x(fixed = true);\nequation\n  der(x) = -x;\nend LongType;\n")
    res = simulate(str(path), "LongType", t_end=1.0)
    assert relative_error(res["x"], 2*np.exp(-res.t)) < RTOL
