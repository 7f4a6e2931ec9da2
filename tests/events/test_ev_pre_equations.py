"""Equations of a discrete variable from its own pre() (Modelica.Blocks.Logical.Hysteresis's
``y = not pre(y) and u > uHigh or pre(y) and u >= uLow``) and pre() in a when-clause of a
Boolean an equation defines: solved by the event iteration from pre(y) until it settles. Against
closed-form switching times and trajectories; the latch written without pre() is refused."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from mdlsim.dsl.diagnostics import MdlError
from tests.compiler.helpers import write

THERMOSTAT = """
block Hysteresis "as Modelica.Blocks.Logical.Hysteresis writes it"
  parameter Real uLow = 0, uHigh = 1;
  parameter Boolean pre_y_start = false;
  input Real u;
  output Boolean y;
initial equation
  pre(y) = pre_y_start;
equation
  y = not pre(y) and u > uHigh or pre(y) and u >= uLow;
end Hysteresis;

model Thermostat
  Hysteresis cooling(uLow = 19, uHigh = 21);
  Real T(start = 15, fixed = true);
equation
  cooling.u = T;
  der(T) = if cooling.y then 10 - T else 30 - T;
end Thermostat;
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("pre_equations")


def _thermostat_exact(t: np.ndarray) -> np.ndarray:
    """T from 15 toward 30 until 21 (t1 = ln(15/9)), then toward 10 until 19, toward 30 until 21,
    ...: each later leg lasts ln(11/9)."""
    t1, leg = np.log(15 / 9), np.log(11 / 9)
    out = np.where(t <= t1, 30 - 15 * np.exp(-t), 0.0)
    k = np.floor((t - t1) / leg)
    s = t - t1 - k * leg
    cooling = np.mod(k, 2) == 0
    later = np.where(cooling, 10 + 11 * np.exp(-s), 30 - 11 * np.exp(-s))
    return np.where(t <= t1, out, later)


def test_the_hysteresis_block_switches_at_its_thresholds(folder):
    mod = load(write(folder, "Thermostat", THERMOSTAT), "forward", Options(model="Thermostat"))
    t = np.linspace(0.0, 2.0, 41)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    t1, leg = np.log(15 / 9), np.log(11 / 9)
    fired = [when for when, _ in res.stats["when_fired"]]
    assert fired == pytest.approx([t1 + k * leg for k in range(len(fired))], abs=1e-7)
    assert len(fired) == 8                        # 0.511 ... 1.916
    assert np.max(np.abs(res["T"] - _thermostat_exact(t))) < 1e-6
    k = np.floor((t - t1) / leg)
    assert np.array_equal(res["cooling.y"][t > t1 + 1e-6], (np.mod(k, 2) == 0)[t > t1 + 1e-6])


LATCHES = """
model Latches
  Boolean b(start = false, fixed = true);
  Integer n(start = 0, fixed = true);
  Integer k(start = 0, fixed = true);
  Real x(start = 0, fixed = true);
equation
  b = pre(b) or (time > 0.3 and time < 0.6);
  n = if pre(n) == 10 or (time > 0.3 and time < 0.6) then 10 else 0;
  k = if pre(k) < 3 and time > 0.5 then pre(k) + 1 else pre(k);
  der(x) = if b then 1 else 0;
end Latches;
"""


def test_latches_hold_and_the_iteration_repeats_until_it_settles(folder):
    """b and n latch at t = 0.3 (time events) and hold after 0.6; k counts 0 -> 1 -> 2 -> 3 in
    three steps of the event iteration at t = 0.5; x = max(0, t - 0.3)."""
    res = load(write(folder, "Latches", LATCHES), "forward").simulate(np.linspace(0, 1, 21), None,
                                                                       rtol=1e-10, atol=1e-12)
    t = res.t
    after = t > 0.3 + 1e-9
    assert np.array_equal(res["b"], after.astype(float))
    assert np.array_equal(res["n"], 10.0 * after)
    assert np.array_equal(res["k"], 3.0 * (t > 0.5 + 1e-9))
    assert np.max(np.abs(res["x"] - np.maximum(0.0, t - 0.3))) < 1e-9
    assert [k for when, k in res.stats["when_fired"] if abs(when - 0.5) < 1e-12] == [2, 2, 2]


COUNTER = """
model NegatedCounter
  Boolean u = time > 0.5;
  Boolean nu;
  Integer k(start = 0, fixed = true);
equation
  nu = not u;
  when sample(0.1, 0.1) then
    k = pre(k) + (if pre(nu) then 1 else 0);
  end when;
end NegatedCounter;
"""


def test_pre_of_a_boolean_an_equation_defines_in_a_when_clause(folder):
    """k counts the samples at 0.1, ..., 0.5 where nu was true just before: k(0.45) = 4, then 5
    from 0.5 on (nu turns false after 0.5)."""
    res = load(write(folder, "NegatedCounter", COUNTER), "forward").simulate(
        np.array([0.0, 0.25, 0.45, 0.55, 0.75, 1.0]), None, rtol=1e-10, atol=1e-12)
    assert list(res["k"]) == [0, 2, 4, 5, 5, 5]
    assert list(res["nu"]) == [1, 1, 1, 0, 0, 0]


@pytest.mark.parametrize("equation, var, message", [
    ("b = b or time > 0.3;", "b", r"the Boolean 'b' is defined through itself .*write pre\(b\) for its value"),
    ("n = if n == 10 or time > 0.3 then 10 else 0;", "n",
     r"the Integer 'n' is in an algebraic loop \(unknowns n\).*write pre\(n\) for its value before the event"),
])
def test_a_latch_without_pre_is_refused_by_name(folder, equation, var, message):
    path = write(folder, f"NoPre_{var}", f"""
        model NoPre_{var}
          Boolean b(start = false, fixed = true);
          Integer n(start = 0, fixed = true);
          Real x(start = 0, fixed = true);
        equation
          {equation}
          {"n = 0;" if var == "b" else "b = false;"}
          der(x) = 1;
        end NoPre_{var};
    """)
    with pytest.raises(MdlError, match=rf"NoPre_{var}\.mdl:6:\d+: error: " + message):
        load(path, "forward")


def test_an_integer_equation_of_a_real_value_is_refused(folder):
    path = write(folder, "RealInteger", """
        model RealInteger
          Integer n(start = 0);
          Real x(start = 0, fixed = true);
        equation
          n = pre(n) + 0.5*x;
          der(x) = 1;
        end RealInteger;
    """)
    with pytest.raises(MdlError, match=r"RealInteger\.mdl:5:\d+: error: 'n' is an Integer, and this equation gives "
                                       r"it .*not an Integer expression"):
        load(path, "forward")


def test_an_equation_and_a_when_clause_for_one_variable_are_refused(folder):
    path = write(folder, "Twice", """
        model Twice
          Boolean y(start = false);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
          y = not pre(y) and x > 0.5;
          when x > 0.7 then
            y = true;
          end when;
        end Twice;
    """)
    with pytest.raises(MdlError, match=r"Twice\.mdl:6:\d+: error: 'y' is defined by this equation and assigned in "
                                       r"the when-clause at Twice\.mdl:7"):
        load(path, "forward")


CART = """
model CartEq "two gears chosen by the speed, the gear an equation from its own pre()"
  parameter Real m = 1000, c = 50;
  input Real F "driving force";
  output Real v(start = 0, fixed = true) "speed";
  Integer gear(start = 1);
  Real r "gear ratio";
equation
  m*der(v) = F*r - c*v;
  r = if gear == 1 then 2 else 1;
  gear = if pre(gear) == 1 and v > 10 then 2 else if pre(gear) == 2 and v < 5 then 1 else pre(gear);
end CartEq;
"""


def test_a_gear_from_its_pre_inverse_and_forward(folder):
    """Inverse, v = 12 sin(pi t / 10) prescribed: the gear is a known input evaluated along it (the
    hysteresis by hand at the grid points) and F = (m v' + c v) / r; forward with F = 2000 the
    gear shifts where v = 80 (1 - exp(-t/20)) reaches 10, t = -20 ln(7/8)."""
    path = write(folder, "CartEq", CART)
    t = np.linspace(0.0, 10.0, 101)
    v, dv = 12 * np.sin(np.pi * t / 10), 1.2 * np.pi * np.cos(np.pi * t / 10)
    res = load(path, "inverse").simulate(t, {"v": np.vstack([v, dv])})
    expected = []
    for speed in v:
        last = expected[-1] if expected else 1
        expected.append(2 if speed > 10 else 1 if speed < 5 else last)
    assert list(res.w["gear"]) == expected and 2 in expected
    ratio = np.where(np.array(expected) == 1, 2.0, 1.0)
    assert np.max(np.abs(res.u[0] - (1000 * dv + 50 * v) / ratio)) < 1e-9 * 4000
    t = np.linspace(0.0, 20.0, 201)
    fired = load(path).simulate(t, np.full((1, t.size), 2000.0), rtol=1e-10, atol=1e-10).stats["when_fired"]
    assert [k for _, k in fired] == [0] and fired[0][0] == pytest.approx(-20 * np.log(7 / 8), rel=1e-8)
