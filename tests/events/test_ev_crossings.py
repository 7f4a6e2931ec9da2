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
