"""floor, ceil, integer, div, mod and rem (Modelica 3.7.1) on arguments that change at events
only (Integer and discrete variables, pre(), parameters): exact, in when-conditions and in
equations; of a continuous variable they jump at events and are held between them (refused inside
an inlined function), under noEvent() they are plain functions. Against Python's own integer
arithmetic on the closed-form counter."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("integer_functions")


def test_integer_functions_of_a_counter(folder):
    """n = 1, 2, 3, ... from t = 0 every 0.1 s; `when mod(n, 3) == 0` acts at n = 3, 6, ...
    (t = 0.2, 0.5, ...); div, rem and mod of n - 7 by 2 (toward zero and floored: -3 and -1 at n = 1,
    as Python's int() and math.fmod; mod 1 as %), floor, ceil and integer of n / 4."""
    path = write(folder, "Divider", """
        model Divider
          parameter Real T = 0.1;
          Integer n(start = 0);
          discrete Real t3(start = -1);
          Real q, r, m, f;
          Real x(start = 0, fixed = true);
        equation
          der(x) = mod(n, 2);
          when sample(0, T) then
            n = pre(n) + 1;
          end when;
          when mod(n, 3) == 0 then
            t3 = time;
          end when;
          q = div(n - 7, 2);
          r = rem(n - 7, 2);
          m = mod(n - 7, 2);
          f = 100*floor(n/4) + 10*ceil(n/4) + integer(n/4);
        end Divider;
    """)
    t = np.arange(0.05, 2.0, 0.1)                    # between the sample instants
    res = load(path, "forward").simulate(np.concatenate([[0.0], t]), None, rtol=1e-10)
    n = np.floor(t / 0.1 + 1e-9) + 1
    assert res["n"][1:].tolist() == n.tolist()
    assert res["q"][1:].tolist() == [float(int((k - 7) / 2)) for k in n]
    assert res["r"][1:].tolist() == [math.fmod(k - 7, 2) for k in n]
    assert res["m"][1:].tolist() == [(k - 7) % 2 for k in n]
    assert res["f"][1:].tolist() == [100 * (k // 4) + 10 * -(-k // 4) + k // 4 for k in n]
    last3 = [max([j for j in range(1, int(k) + 1) if j % 3 == 0], default=None) for k in n]
    assert res["t3"][1:].tolist() == pytest.approx([-1 if j is None else 0.1 * (j - 1) for j in last3], abs=1e-12)
    # x' = 1 while n is odd: over [0.1 (k - 1), 0.1 k) for k = 1, 3, ..., 19: x(1.95) = 10 * 0.1
    assert res["x"][-1] == pytest.approx(1.0, abs=1e-9)


@pytest.mark.parametrize("equation, expected", [
    ("y = floor(x);", lambda t: np.floor(t)),
    ("y = mod(x, 2);", lambda t: np.mod(t, 2)),
    ("y = if rem(x, 1) > 0.5 + div(n, 2) then 1 else 0;", lambda t: (np.fmod(t, 1) > 0.5).astype(float)),
])
def test_integer_functions_of_a_continuous_variable_are_held_between_events(folder, equation, expected):
    """Of x = t they jump at their events (compiler.integer_events) and are exact off them."""
    path = write(folder, "Continuous", f"""
        model Continuous
          Real x(start = 0, fixed = true);
          discrete Integer n(start = 0);
          Real y;
        equation
          der(x) = 1;
          {equation}
          when x > 1 then
            n = 1;
          end when;
        end Continuous;
    """)
    t = np.linspace(0.0, 3.0, 301)
    res = load(path, "forward").simulate(t, None, rtol=1e-10, atol=1e-10)
    off = np.abs(2 * t - np.round(2 * t)) > 1e-6
    assert np.max(np.abs(np.asarray(res["y"])[off] - expected(t[off]))) < 1e-9


def test_in_an_inlined_function_they_are_refused(folder):
    """A function inlined into the model's equations generates no events of its own."""
    path = write(folder, "Inlined", """
        function f
          input Real u;
          output Real v;
        algorithm
          v := floor(u);
        end f;
        model Inlined
          Real x(start = 0, fixed = true);
          Real y;
        equation
          der(x) = 1;
          y = f(x);
        end Inlined;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward", Options(model="Inlined"))
    assert "of 'x', which changes continuously, is not supported" in str(err.value), str(err.value)


def test_under_noevent_they_are_plain_functions(folder):
    """y = noEvent(floor(x)) with x = t: floor(t) at the grid points, no events."""
    path = write(folder, "Plain", """
        model Plain
          Real x(start = 0, fixed = true);
          Real y;
        equation
          der(x) = 1;
          y = noEvent(floor(x) + mod(x, 0.5));
        end Plain;
    """)
    t = np.linspace(0.0, 2.0, 9) + 0.01
    res = load(path, "forward").simulate(np.concatenate([[0.0], t]), None, rtol=1e-10)
    assert np.allclose(res["y"][1:], np.floor(t) + np.mod(t, 0.5), atol=1e-9)
    assert res.stats["events"] == 0


@pytest.mark.parametrize("value, shown", [("0.5", "0.5"), ("pre(n) + x", "pre(n) + x"), ("n/2", "n/2")])
def test_an_integer_assigned_a_real_value_is_a_type_error(folder, value, shown):
    """An Integer variable set to a Real value at an event (n = 0.5) would silently hold a
    non-integer: the assignment is refused at its place, with the value it would get."""
    path = write(folder, "TypeError", f"""
        model TypeError
          Real x(start = 0, fixed = true);
          discrete Integer n(start = 0);
        equation
          der(x) = 1;
          when x > 1 then
            n = {value};
          end when;
        end TypeError;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward")
    text = str(err.value)
    assert "TypeError.mdl:7:" in text and f"'n' is an Integer, and this assignment gives it {shown}" in text, text


def test_integer_expressions_are_accepted(folder):
    """n = pre(n)*2 + div(7, 2) + integer(x) (integer() of a continuous x in the value a when-clause
    sets is evaluated at the event only: no event of its own): 0 -> 3 + 1 at x = 1.5 (t = 1.5)."""
    path = write(folder, "IntegerOk", """
        model IntegerOk
          Real x(start = 0, fixed = true);
          discrete Integer n(start = 0);
        equation
          der(x) = 1;
          when x > 1.5 then
            n = pre(n)*2 + div(7, 2) + integer(x);
          end when;
        end IntegerOk;
    """)
    res = load(path, "forward").simulate(np.array([0.0, 1.0, 2.0]), None, rtol=1e-10)
    assert res["n"].tolist() == [0, 0, 4]
