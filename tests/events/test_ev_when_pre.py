"""When-conditions that compare with pre() of a discrete variable (`when time > pre(next)`): the
solver watches them like any relation (between events pre(v) is v), and the relation's value at
the event it causes is the one after the crossing. Against the closed-form firing times."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from tests.compiler.helpers import write


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("when_pre")


@pytest.mark.parametrize("clock", ["time", "s"])
def test_a_threshold_moved_by_the_clause_itself(folder, clock):
    """next = 0.25, 0.5, 0.75, ...: the clause fires at t = 0.25, 0.5, 0.75 and records the time
    (on `time` itself, and on a state s with s' = 1)."""
    path = write(folder, f"Threshold_{clock}", f"""
        model Threshold_{clock}
          discrete Real next(start = 0.25);
          discrete Real y(start = 0);
          Real s(start = 0, fixed = true);
        equation
          der(s) = 1;
          when {clock} > pre(next) then
            y = time;
            next = pre(next) + 0.25;
          end when;
        end Threshold_{clock};
    """)
    t = np.array([0.0, 0.2, 0.3, 0.45, 0.55, 0.7, 0.8, 0.95])      # no sample at an event instant
    res = load(path, "forward").simulate(t, None, rtol=1e-10)
    fired = [when for when, _ in res.stats["when_fired"]]
    assert fired == pytest.approx([0.25, 0.5, 0.75], abs=1e-9)
    expected_y = np.select([t >= 0.75, t >= 0.5, t >= 0.25], [0.75, 0.5, 0.25], 0.0)
    assert np.allclose(res["y"], expected_y, atol=1e-9)
    assert np.allclose(res["next"], expected_y + 0.25, atol=1e-12)


def test_a_tooth_counter_with_two_thresholds(folder):
    """A wheel at 2 pi rad/s with 10 teeth: `when {phi >= pre(next), phi <= pre(prev)}` counts a
    tooth every 0.1 s (the measured speed from the last interval: 2 pi exactly)."""
    path = write(folder, "Teeth", """
        model Teeth
          constant Real pi = 3.141592653589793;
          parameter Real d = 2*pi/10 "tooth spacing";
          Real phi(start = 0, fixed = true);
          discrete Real next(start = 2*pi/10);
          discrete Real prev(start = -2*pi/10);
          discrete Real last(start = 0);
          discrete Real w_measured(start = 0);
          discrete Integer count(start = 0);
        equation
          der(phi) = 2*pi;
          when {phi >= pre(next), phi <= pre(prev)} then
            next = pre(next) + d;
            prev = pre(prev) + d;
            count = pre(count) + 1;
            w_measured = d/(time - pre(last));
            last = time;
          end when;
        end Teeth;
    """)
    t = np.concatenate([[0.0], np.arange(0.05, 0.96, 0.1)])       # between the teeth
    res = load(path, "forward").simulate(t, None, rtol=1e-10, atol=1e-12)
    assert np.array_equal(res["count"], np.floor(t / 0.1))
    assert res["w_measured"][-1] == pytest.approx(2 * np.pi, rel=1e-7)


def test_a_sample_at_the_instant_of_a_state_event_is_not_lost(folder):
    """x = time at sample(0, 0.1); y = time where time passes pre(next), next += 0.1: both clauses
    act at the same instants (0.1, 0.2, ...); the sample must not be stepped over when the state
    event is located first (x froze at 0.5 from t = 0.6: Modelica by Example's IndependentSampling)."""
    path = write(folder, "TwoWays", """
        model TwoWays
          discrete Real x(start = 0);
          discrete Real y(start = 0);
          discrete Real next(start = 0);
        equation
          when sample(0, 0.1) then
            x = time;
          end when;
          when {initial(), time > pre(next)} then
            y = time;
            next = pre(next) + 0.1;
          end when;
        end TwoWays;
    """)
    t = np.arange(0.0, 0.96, 0.1) + 0.05                           # between the instants
    t[0] = 0.0
    res = load(path, "forward").simulate(np.concatenate([[0.0], t[1:]]), None, rtol=1e-10)
    expected = np.floor(res.t / 0.1 + 1e-9) * 0.1
    assert np.allclose(res["x"], expected, atol=1e-9), res["x"]
    assert np.allclose(res["y"], expected, atol=1e-6), res["y"]
