"""Events that accumulate (Zeno behaviour) in a when-clause with a second condition that ends them:
Modelica by Example's StableBouncingBall, as written there, against the analytic bounce times, the
free fall after the accumulation point and the rest at h = -eps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.runtime import SimulationError
from tests.compiler.helpers import write

STABLE_BALL = """
    model StableBouncingBall
      "The 'classic' bouncing ball model with numerical tolerances"
      type Height=Real(unit="m");
      type Velocity=Real(unit="m/s");
      parameter Real e=0.8 "Coefficient of restitution";
      parameter Height h0=1.0 "Initial height";
      constant Height eps=1e-3 "Small height";
      Boolean done "Flag when to turn off gravity";
      Height h "Height";
      Velocity v(start=0.0, fixed=true) "Velocity";
    initial equation
      h = h0;
      done = false;
    equation
      v = der(h);
      der(v) = if done then 0 else -9.81;
      when {h<0,h<-eps} then
        done = h<-eps;
        reinit(v, -e*(if h<-eps then 0 else pre(v)));
      end when;
    end StableBouncingBall;
"""
G, E, H0, EPS = 9.81, 0.8, 1.0, 1e-3
TIGHT = dict(rtol=1e-10, atol=1e-12)
#: the first fall, then flights of 2 v_k / g, v_k = e^k v_1: they accumulate at T_INF
T1, V1 = math.sqrt(2 * H0 / G), math.sqrt(2 * G * H0)
T_INF = T1 + 2 * V1 / G * E / (1 - E)
#: then the ball falls from rest at h = 0 to h = -eps, where the second condition stops it
T_DONE = T_INF + math.sqrt(2 * EPS / G)


def _bounce_times(n: int) -> np.ndarray:
    return T1 + np.concatenate([[0.0], np.cumsum(2 * V1 / G * E ** np.arange(1, n))])


@pytest.fixture(scope="module")
def ball(tmp_path_factory):
    return load(write(tmp_path_factory.mktemp("zeno"), "StableBouncingBall", STABLE_BALL))


def test_stable_bouncing_ball_matches_the_analytic_bounces_fall_and_rest(ball):
    t = np.linspace(0.0, 5.0, 501)
    with pytest.warns(RuntimeWarning, match="the run goes on because another condition of that when-clause"):
        res = ball.simulate(t, None, **TIGHT)
    bounces = np.array([s for s, k in res.stats["when_fired"] if k == 0])
    done = [s for s, k in res.stats["when_fired"] if k == 1]
    exact = _bounce_times(bounces.size)
    assert bounces.size > 40 and np.max(np.abs(bounces - exact) / exact) < 1e-6
    # the bounces end where a flight (apex (e^n v1)^2 / 2g) falls below the solver's resolution:
    # the ball is then that flight and the unresolved ones (2 e^n v1 / (g (1 - e)) in all) early
    lost = E ** bounces.size * V1 * (2 * E / (1 - E) + 1) / G
    assert lost < 1e-6
    assert len(done) == 1 and abs(done[0] - T_DONE) < lost + np.max(np.abs(bounces - exact)) + 1e-7
    falling = (t > T_INF + 1e-3) & (t < T_DONE - 1e-3)
    assert falling.sum() >= 1
    assert np.max(np.abs(res["h"][falling] + G / 2 * (t[falling] - T_INF) ** 2)) < 1e-6
    resting = t > T_DONE + 1e-3
    assert np.max(np.abs(res["h"][resting] + EPS)) < 1e-8
    assert np.all(res["v"][resting] == 0.0) and np.all(res["done"][resting] == 1.0)
    assert np.all(res["done"][t < T_DONE - 1e-3] == 0.0)


def test_a_run_that_ends_inside_the_accumulation_is_refused(ball):
    """Between T_INF and the second condition the result is the solver's resolution: a run that
    ends there, before the condition fired, stops with the Zeno message instead."""
    t = np.linspace(0.0, T_INF + 0.005, 51)
    with pytest.raises(SimulationError) as err, pytest.warns(RuntimeWarning):
        ball.simulate(t, None, **TIGHT)
    text = str(err.value)
    assert "Zeno behaviour at t = " in text and "StableBouncingBall.mdl:17 (when)" in text, text
    limit = float(text.split("accumulate at t = ")[1].split(" ")[0])
    assert abs(limit - T_INF) < 1e-6 * T_INF, text
    assert "but that condition has not fired by the end of the run at t = 4.0687" in text, text


SPIN = """
    model Spin "a shaft that speeds up exponentially, its teeth (0.06 rad apart) counted"
      parameter Real d = 0.06;
      Real phi(start = 0, fixed = true);
      Real w(start = 1, fixed = true);
      discrete Real next(start = 0.06);
      Integer count(start = 0);
    equation
      der(phi) = w;
      der(w) = w;
      when phi >= pre(next) then
        next = pre(next) + d;
        count = pre(count) + 1;
      end when;
    end Spin;
"""


@pytest.mark.parametrize("method", ["LSODA", "compiled"])
def test_teeth_of_a_shaft_speeding_up_are_no_zeno_behaviour(tmp_path, method):
    """The intervals between teeth shrink with a ratio rising toward 1 (1 - 1/(k + 1/d)): a
    geometric look over a few teeth that the Zeno check took for an accumulation at 1.33 s and
    refused. phi = e^t - 1, so tooth k passes at t_k = ln(1 + 0.06 k): 318 teeth by t = 3 s."""
    mod = load(write(tmp_path, "Spin", SPIN), "forward")
    t = np.linspace(0.0, 3.0, 301)
    res = mod.simulate(t, None, method=method, rtol=1e-10, atol=1e-10)
    fired = np.array([tk for tk, _ in res.stats["when_fired"]], dtype=float)
    expected = np.log1p(0.06 * np.arange(1, 319))
    assert res["count"][-1] == 318 and fired.shape == expected.shape
    assert np.max(np.abs(fired - expected)) < 1e-7
