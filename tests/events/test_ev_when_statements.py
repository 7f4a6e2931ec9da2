"""When-statements in algorithm sections (Modelica 11.2.7): the branches run their statements in
order, a variable read before the branch assigns it has its value before the event (pre), several
when-statements of one section may assign the same variable (the later one's value where both act
at once); against closed forms."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("when_statements")


def test_a_hysteresis_controller_written_as_an_algorithm(folder):
    """An oven at 300 K cools towards 285 K with the heater off (C T' = Q - h (T - 285)); the
    algorithm turns the heater on below 294 K and off above 296 K. Between the switches T is an
    exponential towards 285 K (off) or 285 + Q/h = 297.5 K (on): the switching times in closed form."""
    path = write(folder, "Oven", """
        model Oven
          parameter Real C = 1.0, h = 2.0, Q0 = 25.0, Tamb = 285, Tset = 295;
          Boolean heat(start = false);
          Real T(start = 300, fixed = true);
          Real Q;
        equation
          Q = if heat then Q0 else 0;
          C*der(T) = Q - h*(T - Tamb);
        algorithm
          when T < Tset - 1 then
            heat := true;
          end when;
          when T > Tset + 1 then
            heat := false;
          end when;
        end Oven;
    """)
    tau = 1.0 / 2.0
    t_on = tau * math.log((300 - 285) / (294 - 285))
    rise = tau * math.log((297.5 - 294) / (297.5 - 296))
    fall = tau * math.log((296 - 285) / (294 - 285))
    expected = [t_on]
    while expected[-1] < 3.0:
        expected.append(expected[-1] + (rise if len(expected) % 2 else fall))
    t = np.linspace(0.0, 3.0, 301)
    res = load(path, "forward").simulate(t, None, rtol=1e-10)
    fired = [when for when, _ in res.stats["when_fired"]]
    # rtol 1e-10 of T = 300 K is 3e-8 K, over |T'| >= 3 K/s at a switch: 1e-8 s each, over 11 switches
    assert fired == pytest.approx([e for e in expected if e < 3.0], abs=2e-7)
    before = t < t_on
    assert np.max(np.abs(res["T"][before] / (285 + 15 * np.exp(-t[before] / tau)) - 1)) < 1e-9
    assert np.all(res["heat"][before] == 0) and res["heat"][np.searchsorted(t, t_on) + 1] == 1


def test_statements_in_order_and_two_when_statements_on_one_variable(folder):
    """Each second n := n + 1 (n read before it is assigned: its value before the event) and
    twice := 2*n (the n just assigned); every third second, in a later when-statement, n := 0. At
    t = 0 and 3 both act, the later one last: n = 0 0 1 2 0 1, twice = 2 2 2 4 6 2 at t = 0.5 ...;
    x' = n: x(4.5) = 1 + 2 + 0.5 = 3.5."""
    path = write(folder, "Ticks", """
        model Ticks
          discrete Integer n(start = 0);
          discrete Real twice(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = n;
        algorithm
          when sample(0, 1) then
            n := n + 1;
            twice := 2*n;
          end when;
          when sample(0, 3) then
            n := 0;
          end when;
        end Ticks;
    """)
    res = load(path, "forward").simulate(np.array([0.0, 0.5, 1.5, 2.5, 3.5, 4.5]), None, rtol=1e-10)
    assert res["n"].tolist() == [0, 0, 1, 2, 0, 1]
    assert res["twice"].tolist() == [2, 2, 2, 4, 6, 2]
    assert res["x"][-1] == pytest.approx(3.5, abs=1e-9)


def test_reinit_in_a_when_statement(folder):
    """A ball dropped from 1 m, its speed reversed (e = 0.5) in a when-statement: the bounce times
    t1 = sqrt(2/g), then each 2 v / g later with v = e^k g t1 (three in 1.2 s)."""
    path = write(folder, "Ball", """
        model Ball
          parameter Real g = 9.81, e = 0.5;
          Real h(start = 1, fixed = true);
          Real v(start = 0, fixed = true);
        equation
          der(h) = v;
          der(v) = -g;
        algorithm
          when h <= 0 then
            reinit(v, -e*pre(v));
          end when;
        end Ball;
    """)
    t1 = math.sqrt(2 / 9.81)
    bounces = [t1, t1 + 2 * 0.5 * t1, t1 + 2 * 0.5 * t1 + 2 * 0.25 * t1]
    res = load(path, "forward").simulate(np.linspace(0.0, 1.2, 13), None, rtol=1e-10)
    assert [w for w, _ in res.stats["when_fired"]] == pytest.approx(bounces, abs=1e-8)


@pytest.mark.parametrize("body, message", [
    ("""algorithm
          if time > 1 then
            when x > 1 then
              n := 1;
            end when;
          end if;""", "a when-statement inside an if- or for-statement is not allowed"),
    ("""algorithm
          n := 2;
          when x > 1 then
            n := 1;
          end when;""", "'n' is assigned both inside and outside the when-statements"),
    ("""algorithm
          when x > 1 then
            n := 1;
          end when;
          when x > 2 then
            m := n + 1;
          end when;""", "this when-statement reads 'n', which an earlier when-statement of the algorithm assigns"),
])
def test_refused_when_statements_name_their_place(folder, body, message):
    path = write(folder, "Refused", f"""
        model Refused
          discrete Integer n(start = 0);
          discrete Integer m(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
        {body}
        end Refused;
    """)
    with pytest.raises(MdlError) as err:
        load(path, "forward")
    text = str(err.value)
    assert message in text and "Refused.mdl:" in text, text
