"""reinit(x, expr) takes expr once, with x as it was before the event (Modelica 8.3.6): the event
iteration used to apply the action again on its own result within one instant, so that
reinit(x, 0.5*x + 1) gave the map's fixed point 2 instead of 6 without a word, and reinit(x, x + 1)
or the textbook ball's reinit(v, -e*v) stopped with "the event iteration does not settle".
References: closed forms; the second model is OpenModelica's testsuite model TestReinit (events/
Reinit.mos) as published, with OpenModelica's values at t = 1 (x 1.1839, y -0.0544, z 0.1593)
equal to the closed forms below."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import Options, load
from tests.compiler.helpers import write

AFFINE = """
model ReinitAffine
  Real x(start = 10, fixed = true);
equation
  der(x) = 0;
  when time > 0.1 then
    reinit(x, 0.5*x + 1);
  end when;
end ReinitAffine;
"""

TEST_REINIT = """
package TestReinit
  model test1
    Real x;
  initial equation
    x = 0;
  equation
    der(x) = 0;

    when {time > 0.1, time > 0.2} then
      reinit(x, x+1);
    end when;
  end test1;
  model test2
    Real x, y, z;
  initial equation
    x = 0;
    y = -1;
    z = 0;
  equation
    der(x) = sin(time*10);
    der(y) = cos(time*10);
    der(z) = sin(time*10);
    when {time > 0.1, time > 0.2} then
      reinit(x, x+1);
      reinit(y, y+1);
    elsewhen time>0.5 then
      reinit(x, x-1);
      reinit(y, y-1);
    elsewhen time>0.7 then
      reinit(z, 0);
    end when;
  end test2;

end TestReinit;
"""

BALL_NO_PRE = """
model BallNoPre
  parameter Real e = 0.8, g = 9.81;
  Real h(start = 1, fixed = true), v(start = 0, fixed = true);
equation
  der(h) = v;
  der(v) = -g;
  when h <= 0 then
    reinit(v, -e*v);
  end when;
end BallNoPre;
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("reinit")


def test_reinit_of_an_affine_map_applies_it_once(folder):
    mod = load(write(folder, "ReinitAffine", AFFINE))
    t = np.array([0.0, 0.05, 0.1, 0.15, 0.5])
    res = mod.simulate(t, None)
    np.testing.assert_array_equal(res["x"], [10.0, 10.0, 10.0, 6.0, 6.0])


def test_openmodelica_test_reinit_against_its_closed_forms(folder):
    write(folder, "TestReinit", TEST_REINIT)
    t = np.linspace(0.0, 1.0, 98)          # (no grid point at an event instant: 1/97 apart)
    one = load(folder / "TestReinit.mdl", options=Options(model="TestReinit.test1"))
    one = one.simulate(t, None)
    np.testing.assert_array_equal(one["x"], np.select([t <= 0.1, t <= 0.2], [0.0, 1.0], 2.0))
    two = load(folder / "TestReinit.mdl", options=Options(model="TestReinit.test2"))
    res = two.simulate(t, None, rtol=1e-10, atol=1e-12)
    base = (1 - np.cos(10 * t)) / 10
    x = base + (t > 0.1) + (t > 0.2) - (t > 0.5)
    y = -1 + np.sin(10 * t) / 10 + (t > 0.1) + (t > 0.2) - (t > 0.5)
    z = np.where(t > 0.7, (np.cos(7.0) - np.cos(10 * t)) / 10, base)
    for name, ref in (("x", x), ("y", y), ("z", z)):
        assert np.max(np.abs(res[name] - ref)) < 1e-8, name
    assert abs(res["x"][-1] - 1.1839) < 1e-4 and abs(res["y"][-1] + 0.0544) < 1e-4
    assert abs(res["z"][-1] - 0.1593) < 1e-4


def test_the_textbook_ball_bounces_on_reinit_without_pre(folder):
    mod = load(write(folder, "BallNoPre", BALL_NO_PRE))
    g, e = 9.81, 0.8
    t1 = math.sqrt(2 / g)
    times, v = [t1], g * t1
    for _ in range(5):
        v *= e
        times.append(times[-1] + 2 * v / g)
    res = mod.simulate(np.linspace(0.0, times[-1] + 0.01, 401), None, rtol=1e-10, atol=1e-12)
    fired = np.array([tk for tk, _ in res.stats["when_fired"]])
    assert fired.size == 6
    assert np.max(np.abs(fired - times) / np.array(times)) < 1e-6
