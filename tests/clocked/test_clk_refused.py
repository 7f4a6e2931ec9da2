"""What chapter 16 has beyond periodic clocks is refused by name, at its place: event clocks,
solver methods but ExplicitEuler and ImplicitEuler, Clock() without an interval, clock variables,
conversions without their factor, der() in a clocked partition without a solver method or of an
expression, partitions without a clock or with two, and misuses of sample() and hold()."""
from __future__ import annotations

import pytest

from tests.language.helpers import messages

PERIODIC = "only periodic clocks Clock(interval) and Clock(intervalCounter, resolution) are supported"

CASES = [
    ("  Real x, y;\nequation\n  x = time;\n  y = sample(x, Clock(x > 0.5));", (5, 17),
     "an event clock Clock(condition) is not supported: " + PERIODIC),
    ('  Real x, y;\nequation\n  der(x) = -x;\n  y = sample(x, Clock(Clock(0.1), solverMethod="ExplicitRungeKutta4"));',
     (5, 35), 'the solverMethod "ExplicitRungeKutta4" is not supported: only "ExplicitEuler" and "ImplicitEuler" '
     "discretize a clocked partition's der()"),
    ('  Real x, y;\nequation\n  x = time;\n  y = sample(x, Clock(Clock(0.1), solverMethod=x));', (5, 35),
     'the solverMethod of a clock must be a String literal, "ExplicitEuler" or "ImplicitEuler"'),
    ("  Real x, y;\nequation\n  x = time;\n  y = sample(x, Clock(Clock(0.1)));", (5, 17),
     "Clock(c) of a clock without its solverMethod is not supported"),
    ('  Real x, y;\nequation\n  y = sample(time, Clock(Clock(0.1), "ExplicitEuler"));\n  der(x)^2 + der(x) = y;',
     (5, 3), "this clocked equation cannot be solved in closed form for"),
    ('  Real x, y;\nequation\n  y = sample(time, Clock(Clock(0.1), solverMethod="ExplicitEuler"));\n'
     "  der(x + y) = 1;", (5, 3), "der() in a clocked partition takes a Real variable, der(x)"),
    ("  Real x(start = 3), y, z;\nequation\n"
     '  der(x) = -x + sample(1, Clock(Clock(1, 10), solverMethod="ExplicitEuler"));\n'
     '  der(y) = subSample(x, 2) + sample(1, Clock(Clock(2, 10), solverMethod="ImplicitEuler"));\n'
     "  der(z) = subSample(x, 4) + 1 + subSample(y, 2);", (5, 60),
     'this solverMethod "ImplicitEuler" differs from the "ExplicitEuler" of the clocked partition it is linked to '
     "(at line 4)"),
    ("  Real x, y;\nequation\n  x = time;\n  y = sample(x, Clock());", (5, 17),
     "Clock() without an interval (a clock inferred from its partition) is not supported: " + PERIODIC),
    ("  input Clock c;\n  Real x;\nequation\n  x = sample(time, c);", (2, 15),
     "a clock input is not supported: a clock is a variable bound to a periodic clock, Clock c = Clock(0.1), used "
     "in sample(u, c)"),
    ("  Clock c;\n  Real x;\nequation\n  x = sample(time, c);", (2, 9),
     "a Clock variable without its clock is not supported"),
    ("  Clock c = Clock(0.1);\n  Clock d = subSample(c, 2);\n  Real x;\nequation\n  x = sample(time, d);", (3, 13),
     "the Clock variable 'd' must be bound to a periodic clock Clock(...): clock expressions (subSample(c, 2), ...)"),
    ("  Clock c = Clock(0.1);\n  Real x;\nequation\n  x = if c then 1 else 0;", (5, 10),
     "a clock is used here outside sample(u, clock): only sample() takes a clock"),
    ("  Real v, a;\nequation\n  der(v) = a;\n  a = sample(time, Clock(0.1));", (4, 3),
     "der() in a clocked equation whose partition has no solverMethod clock (a continuous-time partition "
     'discretized by a solver needs one, Clock(Clock(0.1), solverMethod="ExplicitEuler")): this equation is '
     "clocked because it reads 'a', a variable of the clocked equation at line 5 "
     "(read a continuous-time variable in a clocked equation through sample(), a clocked one in a continuous-time "
     "equation through hold())"),
    ("  Real y(start = 1, fixed = true), u;\nequation\n  der(y) = -y + hold(u);\n"
     "  u = previous(u) + 2*(1 - y) + 0*sample(time, Clock(0.1));", (4, 3),
     "der() in a clocked equation whose partition has no solverMethod clock (a continuous-time partition "
     'discretized by a solver needs one, Clock(Clock(0.1), solverMethod="ExplicitEuler")): this equation is '
     "clocked because it reads 'y', a variable of the clocked equation at line 5"),
    ("  input Real w;\n  Real x;\nequation\n  x = previous(x) + w + sample(time, Clock(0.1));", (5, 3),
     "the input 'w' is read in this clocked equation without sample(): an input is a continuous-time signal, "
     "write sample(w) (or sample(w, Clock(...)))"),
    ("  Real x, y, z;\nequation\n  x = sample(time, Clock(0.1));\n  y = sample(time, Clock(0.2));\n  z = x + y;",
     (5, 20), "this clock differs from the clock of the partition it is in (at line 4)"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1));\n  y = hold(x) + x;", (5, 7),
     "hold() in a clocked equation: hold(x) gives a continuous-time signal, use x here"),
    ("  Real x, y;\nequation\n  x = time;\n  y = hold(x);", (5, 7),
     "hold() takes a clocked expression: 'x' is not a clocked variable"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1));\n  y = subSample(x);", (5, 7),
     "'subSample()' without its factor (a factor inferred from the other clocks) is not supported"),
    ("  Real n(start = 0);\nequation\n  n = previous(n) + 1;", (4, 3),
     "this clocked partition has no clock: sample one of its inputs with a periodic clock"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1));\n  y = backSample(x, 1, 2);", (5, 7),
     "the Modelica operator 'backSample()' is not supported: its value at a tick is the one its argument has at a "
     "later tick"),
    ("  Real x, y, z;\nequation\n  y = previous(y) + 1;\n  x = shiftSample(y, 1, 2) + z;\n"
     "  z = sample(time, Clock(0.1));", (5, 7),
     "'shiftSample()' shifts this clock before the first tick of the partition's clock (its argument ticks earlier)"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1));\n  when time > 0.5 then\n    y = previous(x);\n"
     "  end when;", (6, 9), "'previous()' in a when-clause is not supported"),
    ("  Real x;\nequation\n  x^2 + x = sample(time, Clock(0.1));", (4, 3),
     "this clocked equation cannot be solved in closed form for x"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1));\n  y = sample(x, Clock(0.1));", (5, 3),
     "sample() takes a continuous-time expression, and 'x' is clocked"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(y));\n  y = time;", (4, 20),
     "the interval of Clock() must be a parameter expression ('y' is a variable)"),
    ("  Real x, y;\nequation\n  x = sample(time, Clock(0.1)) + y;", (4, 3),
     "this clocked partition has 1 equation(s) for 2 clocked variable(s) (x, y)"),
    ("  Real x;\nequation\n  x = noClock(time);", (4, 7),
     "the Modelica operator 'noClock()' is not supported"),
]


@pytest.mark.parametrize("body, place, message", CASES, ids=[str(k) for k in range(len(CASES))])
def test_a_refused_clocked_construct_is_named_at_its_place(tmp_path, body, place, message):
    path = tmp_path / "M.mdl"
    path.write_text(f"model M\n{body}\nend M;\n", encoding="utf-8")
    found = messages(str(path))
    assert len(found) == 1, found
    line, column, text = found[0]
    assert (line, column) == place
    assert text.startswith(message), text


def test_an_integer_clocked_variable_must_get_an_integer_value(tmp_path):
    path = tmp_path / "M.mdl"
    path.write_text("model M\n  Integer n(start = 0);\n  Real s;\nequation\n  s = sample(time, Clock(0.1));\n"
                    "  n = previous(n) + s;\nend M;\n", encoding="utf-8")
    (line, column, text), = messages(str(path))
    assert (line, column) == (6, 3)
    assert text.startswith("'n' is an Integer, and this clocked equation gives it "), text
