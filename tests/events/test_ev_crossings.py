"""Events you can trust (issue 15): no pair of crossings jumped over by a long step, state events
located to the solver's tolerance, a switching function that stays at exactly zero is not
chattering; with the default solver (LSODA), RK45 and the compiled integrator."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.runtime import SimulationError
from tests.compiler.helpers import write

# numba's first compile of the integrator takes about a minute in a fresh clone: the runs on it
# are slow tests; the runs that fall back from it (a condition on time itself) are quick
COMPILED = pytest.param("compiled", marks=pytest.mark.slow)
METHODS = ("LSODA", "RK45", COMPILED)
METHODS_FALLING_BACK = ("LSODA", "RK45", "compiled")
#: the compiled integrator's evaluations of the switching functions for the slopes at the first
#: two steps of a run (no kept step ends yet: 2 at the first step's start, 2 at each end)
EVALUATIONS_AT_THE_START = 6


def _run(path, t, method, compiled_falls_back=False, **kw):
    """The run; with ``method="compiled"``: on the numba integrator, or (``compiled_falls_back``,
    a condition on time itself) on LSODA, saying why."""
    mod = load(path, "forward")
    res = mod.simulate(t, None, method=method, **kw)
    if method == "compiled" and compiled_falls_back:
        assert "LSODA (the compiled path is not used: the switching condition" in res.stats["method"]
        assert "depends on time itself" in res.stats["method"], res.stats["method"]
    elif method == "compiled":
        assert "numba" in res.stats["method"], res.stats["method"]
    return res


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("events")


@pytest.mark.parametrize("method", METHODS_FALLING_BACK)
def test_no_pair_of_crossings_is_missed(folder, method):
    """x' = 2 while sin(2 pi t) > 0: the right-hand side is constant between the switches, so the
    solver's steps grow past a whole period; x(5) = 5 (it was 1.0 with LSODA, 9.0 with RK45)."""
    path = write(folder, "SinCondition", """
        model SinCondition
          constant Real pi = 3.141592653589793;
          Real x(start = 0, fixed = true);
        equation
          der(x) = if sin(2*pi*time) > 0 then 2 else 0;
        end SinCondition;
    """)
    t = np.linspace(0.0, 5.0, 11)
    res = _run(path, t, method, compiled_falls_back=True)  # the default tolerances
    assert res["x"][-1] == pytest.approx(5.0, rel=1e-8)
    assert res.stats["events"] == 10                      # every crossing in (0, 5): 0.5, 1, ..., 4.5


@pytest.mark.parametrize("method", METHODS_FALLING_BACK)
def test_narrow_windows_between_long_steps(folder, method):
    """x' = 1 only while sin(20 pi t) > 0.5, a third of each 0.1 s period: x(5) = 5/3."""
    path = write(folder, "NarrowWindows", """
        model NarrowWindows
          constant Real pi = 3.141592653589793;
          Real x(start = 0, fixed = true);
        equation
          der(x) = if sin(20*pi*time) > 0.5 then 1 else 0;
        end NarrowWindows;
    """)
    res = _run(path, np.linspace(0.0, 5.0, 6), method, compiled_falls_back=True)
    assert res["x"][-1] == pytest.approx(5.0 / 3.0, rel=1e-8)


@pytest.mark.parametrize("method", METHODS)
def test_abs_of_a_function_that_stays_at_zero(folder, method):
    """der(m) = -0.1 |f| with f = 1 - t until t = 1 and exactly 0 afterwards: m(t >= 1) = 0.95
    (it stopped with "chattering at t = 1 s")."""
    path = write(folder, "AbsAtZero", """
        model AbsAtZero
          Real m(start = 1, fixed = true);
          Real f;
        equation
          f = if time < 1 then 1 - time else 0;
          der(m) = -0.1*abs(f);
        end AbsAtZero;
    """)
    t = np.linspace(0.0, 5.0, 51)
    res = _run(path, t, method, rtol=1e-10)
    exact = np.where(t < 1, 1 - 0.1 * (t - t ** 2 / 2), 0.95)
    assert np.max(np.abs(res["m"] - exact)) < 1e-8


@pytest.mark.parametrize("method", METHODS)
def test_sign_of_a_state_that_is_exactly_zero(folder, method):
    """sign(x) with x = 0 for ever (a backlash at rest): y' = 1 + sign(x) = 1, y = t."""
    path = write(folder, "SignAtZero", """
        model SignAtZero
          Real x(start = 0, fixed = true);
          Real y(start = 0, fixed = true);
        equation
          der(x) = 0;
          der(y) = 1 + sign(x);
        end SignAtZero;
    """)
    t = np.linspace(0.0, 3.0, 31)
    res = _run(path, t, method)
    assert np.max(np.abs(res["y"] - t)) < 1e-10
    assert res.stats["events"] == 0


@pytest.mark.parametrize("method", METHODS)
def test_a_tank_that_drains_to_exactly_empty(folder, method):
    """h' = -c sqrt(h) while h > 0: h = (sqrt(h0) - c t / 2)^2 until it is empty at t = 2 sqrt(h0)/c,
    then 0; the switching function touches zero tangentially and stays there."""
    path = write(folder, "DrainingTank", """
        model DrainingTank
          parameter Real c = 1;
          Real h(start = 1, fixed = true);
        equation
          der(h) = if h > 0 then -c*sqrt(h) else 0;
        end DrainingTank;
    """)
    t = np.linspace(0.0, 4.0, 81)
    res = _run(path, t, method)
    exact = np.where(t < 2.0, (1.0 - t / 2.0) ** 2, 0.0)
    assert np.max(np.abs(res["h"] - exact)) < 1e-6


@pytest.mark.parametrize("method", METHODS)
def test_a_state_event_located_to_the_tolerance(folder, method):
    """A falling mass reaches h = 0 at t1 = sqrt(2 h0 / g); z' = 1 from then on: z(3) = 3 - t1."""
    path = write(folder, "FallingMass", """
        model FallingMass
          parameter Real g = 9.81;
          Real h(start = 1, fixed = true);
          Real v(start = 0, fixed = true);
          Real z(start = 0, fixed = true);
        equation
          der(h) = v;
          der(v) = -g;
          der(z) = if h > 0 then 0 else 1;
        end FallingMass;
    """)
    res = _run(path, np.linspace(0.0, 3.0, 4), method, rtol=1e-9)
    assert res["z"][-1] == pytest.approx(3.0 - math.sqrt(2.0 / 9.81), rel=1e-8)
    assert res.stats["events"] == 1


@pytest.mark.parametrize("method", METHODS)
def test_real_chattering_is_still_reported(folder, method):
    path = write(folder, "Sliding", """
        model Sliding
          Real x(start = 0, fixed = true);
        equation
          der(x) = if x > 1 then -2 else 1;
        end Sliding;
    """)
    with pytest.raises(SimulationError) as err:
        _run(path, np.linspace(0.0, 3.0, 31), method)
    message = str(err.value)
    assert "chattering at t = 1 s" in message and ("x > 1" in message or "1 < x" in message), message


def test_a_sliding_point_under_noevent_ends_with_a_message(folder):
    """der(x) = if noEvent(x >= 1) then -1 else 1 from x = 2 (Modelica by Example's WithoutChatter):
    x = 2 - t reaches the switching surface at t = 1 and the right-hand side flips sign there
    without an event, so the implicit solvers' steps shrink to about 1e-7 s and stay there (the
    run never ended). With the default solver (LSODA) it ends with a message naming the time,
    within seconds."""
    import time
    path = write(folder, "Sliding", """
        model Sliding
          Real x(start = 2, fixed = true);
        equation
          der(x) = if noEvent(x >= 1) then -1 else 1;
        end Sliding;
    """)
    mod = load(path, "forward")
    started = time.monotonic()
    with pytest.raises(SimulationError, match=r"the solver crawls at t = 1\.0\d* s .*noEvent\(\)") as err:
        mod.simulate(np.linspace(0.0, 2.0, 21), None)
    assert time.monotonic() - started < 30
    at = float(str(err.value).split("t = ")[1].split(" s")[0])
    assert 1.0 <= at < 1.1                 # the analytic arrival on the surface is t = 1


@pytest.mark.parametrize("method", ("LSODA", "RK45", "Radau", COMPILED))
def test_a_state_relation_that_is_true_only_inside_one_step(folder, method):
    """x = 2 t - t² (the solvers integrate it exactly, so their steps grow long) is above 0.99 only
    for |t - 1| < 0.1, inside one step: both crossings happen between two step ends where the
    condition is false. z' = 1 there: z(3) = 0.2 (it was 0 with LSODA, RK45, Radau and the compiled
    integrator: the pair was stepped over)."""
    path = write(folder, "Arc", """
        model Arc
          Real x(start = 0, fixed = true);
          Real v(start = 2, fixed = true);
          Real z(start = 0, fixed = true);
        equation
          der(x) = v;
          der(v) = -2;
          der(z) = if x > 0.99 then 1 else 0;
        end Arc;
    """)
    res = _run(path, np.linspace(0.0, 3.0, 4), method)
    assert res.stats["events"] == 2
    assert res["z"][-1] == pytest.approx(0.2, abs=1e-8)


@pytest.mark.parametrize("method", ("LSODA", "RK45", COMPILED))
def test_an_oscillator_that_barely_peaks_above_a_threshold(folder, method):
    """x = sin t exceeds 0.999 for 2 acos(0.999) = 0.0894 s around each peak (3 peaks in 20 s); z' = 1
    there: z(20) = 6 acos(0.999). At the default tolerances LSODA stepped over the first peak (z was
    short by one window, 0.089). Each crossing time is as accurate as x over |x'| = 0.0447 there
    (2e-5 s for an error of 1e-6 in x): 5e-4 on the six of them."""
    path = write(folder, "Peak", """
        model Peak
          Real x(start = 0, fixed = true);
          Real v(start = 1, fixed = true);
          Real z(start = 0, fixed = true);
        equation
          der(x) = v;
          der(v) = -x;
          der(z) = if x > 0.999 then 1 else 0;
        end Peak;
    """)
    res = _run(path, np.linspace(0.0, 20.0, 21), method)
    assert res.stats["events"] == 6
    assert res["z"][-1] == pytest.approx(6 * math.acos(0.999), abs=5e-4)
    tight = _run(path, np.linspace(0.0, 20.0, 21), method, rtol=1e-10)
    assert tight["z"][-1] == pytest.approx(6 * math.acos(0.999), abs=1e-7)


@pytest.mark.slow        # (the compiled integrator: its first compile in a fresh clone)
def test_a_switching_function_near_but_clear_of_zero_costs_no_evaluations_on_the_compiled_path(folder):
    """x = cos t, n' = 1 while x > -1.1: the switching function x + 1.1 swings between 0.1 and 2.1,
    clear of zero over stretches of a few steps at a time and near it in between (as the Diesel
    engines' pressure ratios). The compiled integrator keeps the step ends of a clear stretch's last
    steps, so the steps after it predict their turn from them: the switching function is evaluated
    beyond the steps' ends only at the run's first steps (90 evaluations before over the 239 steps, for the
    slopes at a history's start after each clear stretch). n(20) = 20, x(20) = cos 20."""
    path = write(folder, "NearThreshold", """
        model NearThreshold
          Real x(start = 1, fixed = true);
          Real v(start = 0, fixed = true);
          Real n(start = 0, fixed = true);
        equation
          der(x) = v;
          der(v) = -x;
          der(n) = if x > -1.1 then 1 else 0;
        end NearThreshold;
    """)
    res = _run(path, np.linspace(0.0, 20.0, 201), "compiled", rtol=1e-8)
    assert res.stats["events"] == 0
    assert res["n"][-1] == pytest.approx(20.0, rel=1e-12)
    assert res["x"][-1] == pytest.approx(math.cos(20.0), abs=1e-6)
    assert res.stats["event_evaluations"] <= EVALUATIONS_AT_THE_START


def test_the_cubic_that_finds_a_turn_inside_a_step():
    """turns.turn on cubics, which their Hermite interpolant reproduces exactly (values and
    derivatives at θ = 0 and 1 written from the closed forms)."""
    from mdlsim.stdlib.runtime import turns

    # g = (θ - 0.3)² - 0.01, positive at both ends: it turns towards zero at θ = 0.3
    th, lo, hi = turns.turn(0.08, -0.6, 0.48, 1.4)
    assert (th, lo, hi) == (pytest.approx(0.3, abs=1e-12), 0.0, 1.0)
    # g = 0.5 - (θ - 0.6)²: positive at both ends with a maximum inside, turned away from zero
    assert turns.turn(0.14, 1.2, 0.34, -0.8)[0] == -1.0
    # g = θ³ - 1.5 θ² + 0.6 θ + 0.1: a maximum and a minimum inside; the minimum's bracket is
    # (the maximum, 1)
    a = 1.5 - math.sqrt(2.25 - 1.8)
    th, lo, hi = turns.turn(0.1, 0.6, 0.2, 0.6)
    assert th == pytest.approx((1.5 + math.sqrt(2.25 - 1.8)) / 3, abs=1e-12)
    assert lo == pytest.approx(a / 3, abs=1e-12) and hi == 1.0


@pytest.mark.slow        # (importing the kernel compiles it in a fresh clone)
def test_the_compiled_integrators_prediction_from_the_kept_step_ends_is_the_scipy_sides():
    """The compiled integrator's turn predicted from the last three or four step ends (no model
    evaluation) is forward_turns' on the same values: θ, bracket, the value there and its error,
    on random step ends (the plain-Python body of the compiled function)."""
    from mdlsim.stdlib.runtime import forward_kernel, forward_turns, turns

    rng = np.random.default_rng(15)
    seen = {3: 0, 4: 0}
    for _ in range(4000):
        m = int(rng.integers(3, 5))
        t = np.cumsum(rng.uniform(0.1, 1.0, forward_turns.HISTORY))
        g = rng.normal(size=forward_turns.HISTORY) + rng.uniform(-2.0, 2.0)
        t0, t1 = t[-2], t[-1]
        h = t1 - t0
        state = forward_kernel.pair_state(1)          # (one switching function, then the times)
        state[:forward_turns.HISTORY, 0] = g
        state[forward_turns.HISTORY - m:forward_turns.HISTORY, 1] = t[-m:]
        sg = turns.side(g[-2], g[-1])
        points = [((ti - t0) / h, gi) for ti, gi in zip(t[-m:], g[-m:])]
        want = forward_turns._interpolated_turn(points, sg)
        got = forward_kernel._history_turn.py_func(state, m, (t0, h), 0, sg)
        if want is None:
            assert got[0] == -1.0
            continue
        seen[m] += 1
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * (1 + np.max(np.abs(g))))
    assert min(seen.values()) > 100
