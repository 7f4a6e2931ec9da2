"""Hybrid models, forward (issue 15 part D): when-clauses with reinit and discrete Real, Integer
and Boolean variables, pre/edge/change/initial, sample and time events, the event iteration;
each against an analytic solution (and rumoca where it simulates the model)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.runtime import SimulationError, simulate_forward
from tests.compiler.helpers import write

BALL = """
    model BouncingBall "A ball dropped from h0 onto the floor"
      parameter Real e = 0.8 "coefficient of restitution";
      parameter Real g = 9.81 "gravity";
      parameter Real h0 = 1 "height it is dropped from";
      Real h(start = h0, fixed = true) "height";
      Real v(start = 0, fixed = true) "velocity";
    equation
      der(h) = v;
      der(v) = -g;
      when h <= 0 then
        reinit(v, -e*pre(v));
      end when;
    end BouncingBall;
"""


def _bounce_times(n: int, e=0.8, g=9.81, h0=1.0) -> np.ndarray:
    """The analytic bounce times: the fall, then flights of 2 v_k / g with v_k = e^k v_1."""
    t1 = math.sqrt(2 * h0 / g)
    times, v = [t1], g * t1
    for _ in range(n - 1):
        v *= e
        times.append(times[-1] + 2 * v / g)
    return np.array(times)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("hybrid")


def _fired(res, branch: int = 0) -> np.ndarray:
    return np.array([t for t, k in res.stats["when_fired"] if k == branch])


def test_bouncing_ball_bounce_times_are_the_analytic_ones(folder):
    """10 bounces: each at the analytic time to 1e-6 relative (state events located by root
    finding), and the height between bounces the analytic parabola."""
    mod = load(write(folder, "BouncingBall", BALL))
    expected = _bounce_times(10)
    t = np.linspace(0.0, expected[-1] + 0.01, 801)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    fired = _fired(res)
    assert fired.size == 10
    assert np.max(np.abs(fired - expected) / expected) < 1e-6
    # the height on the grid: in flight k, h = v_k (t - t_k) - g/2 (t - t_k)^2
    starts = np.concatenate([[0.0], expected])
    speeds = np.concatenate([[0.0], [0.8 ** k * 9.81 * expected[0] for k in range(1, 11)]])
    k = np.searchsorted(starts, t, side="right") - 1
    s = t - starts[k]
    h = np.where(k == 0, 1.0 - 0.5 * 9.81 * t ** 2, speeds[k] * s - 0.5 * 9.81 * s ** 2)
    assert np.max(np.abs(res["h"] - h)) < 1e-6


@pytest.mark.parametrize("tolerances", [{}, {"rtol": 1e-3, "atol": 1e-3}])
def test_bouncing_ball_past_its_zeno_time_stops_with_a_located_message(folder, tolerances):
    """The bounces pile up at t = t1 (1 + 2e/(1 - e)) = 4.06 s: a message with the time and
    the condition, not a hang and not a ball falling through the floor. A run past that time
    stops at the 12th bounce, where 11 intervals each 0.8 times the one before make the
    accumulation clear, also at loose tolerances (rtol = atol = 1e-3: before, the solver lost a
    bounce at 3.9 s, as its apex fell below atol, and the ball fell through the floor with no
    message)."""
    mod = load(write(folder, "BouncingBall", BALL))
    t = np.linspace(0.0, 6.0, 61)
    with pytest.raises(SimulationError) as err:
        mod.simulate(t, None, **tolerances)
    text = str(err.value)
    zeno = _bounce_times(1)[0] * (1 + 2 * 0.8 / 0.2)
    stopped = float(text.split("Zeno behaviour at t = ")[1].split(" ")[0])
    limit = float(text.split("accumulate at t = ")[1].split(" ")[0])
    loose = 5e-2 if tolerances else 1e-5       # rtol = 1e-3 locates the bounces to a few 1e-2 s
    assert abs(stopped - _bounce_times(12)[-1]) < loose and abs(limit - zeno) < loose * zeno, text
    assert "BouncingBall.mdl:10 (when)" in text, text


def test_bouncing_ball_before_its_zeno_time_runs(folder):
    """A run that ends before the accumulation point (19 bounces by t = 4.0 s) is no Zeno case."""
    mod = load(write(folder, "BouncingBall", BALL))
    res = mod.simulate(np.linspace(0.0, 4.0, 41), None, rtol=1e-10, atol=1e-12)
    expected = _bounce_times(19)
    assert np.max(np.abs(_fired(res) - expected) / expected) < 1e-6


def test_hysteresis_thermostat_switches_at_the_analytic_times(folder):
    """T' = 30 - T while heating, -T while not; on at T < 15, off at T > 25, from T = 20 and off:
    the first switch at ln(20/15), then every ln 3 (heating 15 -> 25) and ln(5/3) (cooling)."""
    mod = load(write(folder, "Thermostat", """
        model Thermostat
          parameter Real Tlow = 15, Thigh = 25, Th = 30;
          Boolean on(start = false) "heating";
          Real T(start = 20, fixed = true);
        equation
          der(T) = if on then Th - T else -T;
          when T < Tlow then
            on = true;
          elsewhen T > Thigh then
            on = false;
          end when;
        end Thermostat;
    """))
    t = np.linspace(0.0, 6.0, 601)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-10)
    ons, offs = _fired(res, 0), _fired(res, 1)
    first = math.log(20 / 15)
    expected_on = first + math.log(5) * np.arange(ons.size)
    expected_off = first + math.log(3) + math.log(5) * np.arange(offs.size)
    assert ons.size == 4 and offs.size == 3
    assert np.max(np.abs(ons - expected_on) / expected_on) < 1e-6
    assert np.max(np.abs(offs - expected_off) / expected_off) < 1e-6
    switches = np.sort(np.concatenate([[0.0], ons, offs]))
    k = np.searchsorted(switches, t, side="right") - 1
    s = t - switches[k]
    heating = k % 2 == 1
    T0 = np.where(k == 0, 20.0, np.where(heating, 15.0, 25.0))
    T = np.where(heating, 30 - (30 - T0) * np.exp(-s), T0 * np.exp(-s))
    assert np.max(np.abs(res["T"] - T)) < 1e-6
    assert set(np.unique(res["on"])) == {0.0, 1.0}


def test_sampled_counter_is_exact(folder):
    """n = pre(n) + 1 at every sample(0, 0.1) from t = 0 (the first at the start): n(t) =
    floor(10 t) + 1 and x' = n integrates it exactly; time events are scheduled, not searched."""
    mod = load(write(folder, "Counter", """
        model Counter
          Integer n(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = n;
          when sample(0, 0.1) then
            n = pre(n) + 1;
          end when;
        end Counter;
    """))
    t = np.arange(0.0, 1.0, 0.1) + 0.05
    t = np.concatenate([[0.0], t])
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    k = np.floor(t / 0.1 + 1e-9)
    assert np.array_equal(res["n"], k + 1)
    x = 0.1 * k * (k + 1) / 2 + (k + 1) * (t - 0.1 * k)
    assert np.max(np.abs(res["x"] - x)) < 1e-12
    fired = _fired(res)
    assert np.max(np.abs(fired - 0.1 * np.arange(fired.size))) < 1e-14


PULSE = """
    model PulseGenerator
      parameter Real amplitude = 2, width = 0.2, period = 0.5;
      discrete Real T0(start = 0) "start of the current period";
      Real y;
      Real x(start = 0, fixed = true);
    equation
      when sample(0, period) then
        T0 = time;
      end when;
      y = if time < T0 + width then amplitude else 0;
      der(x) = y;
    end PulseGenerator;
"""


def test_pulse_generator_from_a_sample_and_a_time_relation(folder):
    """Modelica.Blocks.Sources.Pulse's way: T0 = time at each sample(0, period), y = amplitude
    while time < T0 + width; x' = y is amplitude * width per period plus the current pulse."""
    mod = load(write(folder, "PulseGenerator", PULSE))
    t = np.linspace(0.0, 2.3, 47)
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    periods = np.floor(t / 0.5 + 1e-12)
    x = 2 * (0.2 * periods + np.minimum(t - 0.5 * periods, 0.2))
    assert np.max(np.abs(res["x"] - x)) < 1e-7


def test_time_event_is_scheduled_exactly_and_reinit_sets_the_state(folder):
    """when time >= 0.35 then reinit(x, 0): the event at 0.35 itself (integrated up to it, not
    searched), x = t before and t - 0.35 after."""
    mod = load(write(folder, "Reset", """
        model Reset
          parameter Real T = 0.35;
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
          when time >= T then
            reinit(x, 0);
          end when;
        end Reset;
    """))
    t = np.linspace(0.0, 1.0, 21)
    res = mod.simulate(t, None)
    assert list(_fired(res)) == [0.35]
    # the grid's 7 * 0.05 is 0.35000000000000003: the event's instant to rounding, the value before it
    assert np.max(np.abs(res["x"] - np.where(t <= 0.35 + 1e-12, t, t - 0.35))) < 1e-12


def test_event_iteration_edge_change_initial_pre(folder):
    """One event instant, several iterations (Modelica's event iteration): b rises at x > 0.3,
    edge(b) counts it in the same instant, change(k) then adds 10; initial() fires at the start
    only; the values afterwards are those, once."""
    mod = load(write(folder, "Iteration", """
        model Iteration
          Boolean b(start = false);
          Integer k(start = 0);
          Integer c(start = 0);
          discrete Real i(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1 + i;
          when x > 0.3 then
            b = true;
          end when;
          when edge(b) then
            k = pre(k) + 1;
          end when;
          when change(k) then
            c = pre(c) + 10;
          end when;
          when initial() then
            i = 1;
          end when;
        end Iteration;
    """))
    t = np.array([0.0, 0.1, 0.2, 0.5])
    res = mod.simulate(t, None, rtol=1e-10, atol=1e-12)
    assert list(res["b"]) == [0, 0, 1, 1]
    assert list(res["k"]) == [0, 0, 1, 1]
    assert list(res["c"]) == [0, 0, 10, 10]
    assert list(res["i"]) == [1, 1, 1, 1]          # set at the start: x' = 2 from t = 0
    assert res["x"] == pytest.approx(2 * t, abs=1e-9)
    assert _fired(res, 0) == pytest.approx([0.15], abs=1e-9)


THERMOSTAT = """
    model Thermostat
      parameter Real Tlow = 15, Thigh = 25, Th = 30;
      Boolean on(start = false) "heating";
      Real T(start = 20, fixed = true);
    equation
      der(T) = if on then Th - T else -T;
      when T < Tlow then
        on = true;
      elsewhen T > Thigh then
        on = false;
      end when;
    end Thermostat;
"""

COUNTER = """
    model Counter
      Integer n(start = 0);
      Real x(start = 0, fixed = true);
    equation
      der(x) = n;
      when sample(0, 0.1) then
        n = pre(n) + 1;
      end when;
    end Counter;
"""


@pytest.mark.parametrize("name, source, t_end, variables", [
    ("BouncingBall", BALL, 3.5, ("h", "v")),
    ("Thermostat", THERMOSTAT, 6.0, ("T", "on")),
    ("Counter", COUNTER, 1.0, ("n", "x")),
    ("PulseGenerator", PULSE, 2.3, ("x", "T0")),
])
def test_hybrid_models_agree_with_rumoca(folder, name, source, t_end, variables):
    """rumoca (an independent Modelica compiler and simulator) on the same source: the
    trajectories agree to 1e-6 of their range away from the events (where both hold two values)."""
    rumoca = pytest.importorskip("rumoca")
    import textwrap
    mo = folder / f"{name}.mo"
    mo.write_text(textwrap.dedent(source).lstrip("\n"))
    theirs = rumoca.Session().load(str(mo), model=name).simulate(
        t=t_end, dt=0.01, config=rumoca.SimConfig(rtol=1e-10, atol=1e-10)).to_dict()
    t_r = np.asarray(theirs["time"])
    t, first = np.unique(t_r, return_index=True)
    ours = load(write(folder, name, source)).simulate(t, None, rtol=1e-10, atol=1e-12)
    events = np.array([s for s, _ in ours.stats["when_fired"]])
    away = np.min(np.abs(t[:, None] - events[None, :]), axis=1) > 1e-3
    assert away.sum() > 0.8 * t.size
    for v in variables:
        theirs_v = np.asarray(theirs["data"][v], dtype=float)[first]
        scale = max(np.ptp(theirs_v), 1.0)
        assert np.max(np.abs(ours[v] - theirs_v)[away]) < 1e-6 * scale, v


def test_compiled_integrator_falls_back_to_scipy_saying_so(folder):
    """--solver compiled on a model with when-clauses: the run is the scipy one (the same bounce
    times), and stats["method"] says why in one line."""
    mod = load(write(folder, "BouncingBall", BALL))
    t = np.linspace(0.0, 2.0, 201)
    res = mod.simulate(t, None, method="compiled", rtol=1e-10, atol=1e-12)
    method = res.stats["method"]
    assert method.startswith("LSODA (the compiled path is not used: BouncingBall has when-clauses "
                             "(BouncingBall.mdl:10 (when))"), method
    assert "\n" not in method
    expected = _bounce_times(3)
    assert np.max(np.abs(_fired(res) - expected) / expected) < 1e-6


def test_strict_time_condition_fires_at_its_instant(folder):
    """when time > T (strict): true just after T, so the clause acts at T (a time event there),
    not never."""
    mod = load(write(folder, "Strict", """
        model Strict
          parameter Real T = 0.5;
          discrete Real k(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = k;
          when time > T then
            k = 3;
          end when;
        end Strict;
    """))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None)
    assert list(_fired(res)) == [0.5]
    assert np.max(np.abs(res["x"] - 3 * np.maximum(t - 0.5, 0))) < 1e-12


def test_vector_condition_and_a_when_clause_in_a_component(folder):
    """when {initial(), sample(0.25, 0.5)} in a component (declared twice): each instance acts at
    the start and at 0.25, 0.75, ...; its counter is the instance's own (c1.n, c2.n)."""
    mod = load(write(folder, "Instances", """
        model Instances
          model Ticker
            parameter Real offset = 0.25;
            Integer n(start = 0);
          equation
            when {initial(), sample(offset, 0.5)} then
              n = pre(n) + 1;
            end when;
          end Ticker;
          Ticker c1;
          Ticker c2(offset = 0.1);
        end Instances;
    """))
    t = np.array([0.0, 0.05, 0.2, 0.3, 0.7, 0.8, 1.0])
    res = mod.simulate(t, None)
    assert list(res["c1.n"]) == [1, 1, 1, 2, 2, 3, 3]
    assert list(res["c2.n"]) == [1, 1, 2, 2, 3, 3, 3]


def test_too_many_time_events_stop_with_a_message(folder):
    """sample(0, 1e-6) over a second would be a million event instants: max_events stops the run
    with the time and the clause instead of running for hours."""
    mod = load(write(folder, "Fast", """
        model Fast
          Integer n(start = 0);
        equation
          when sample(0, 1e-6) then
            n = pre(n) + 1;
          end when;
        end Fast;
    """))
    with pytest.raises(SimulationError, match=r"more than 200 event instants where when-clauses act: stopping at "
                                              r"t = 0\.0002 s \(the when-clause at Fast\.mdl:4 \(when\)\)"):
        simulate_forward(mod, np.linspace(0.0, 1.0, 11), None, max_events=200)


def test_conditions_on_time_itself_and_on_pre_are_watched(folder):
    """sin(2 pi time) > 0.5 switches twice a period (watched by the solver, not one scheduled
    time): it rises at 1/12 + k; time >= pre(T0) + 0.3 (pre: between events T0 itself) rises 0.3 s
    after each reset."""
    mod = load(write(folder, "Watched", """
        model Watched
          constant Real pi = 3.141592653589793;
          Integer n(start = 0);
          discrete Real T0(start = 0);
          Integer m(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
          when sin(2*pi*time) > 0.5 then
            n = pre(n) + 1;
          end when;
          when time >= pre(T0) + 0.3 then
            T0 = time;
            m = pre(m) + 1;
          end when;
        end Watched;
    """))
    res = mod.simulate(np.linspace(0.0, 3.0, 31), None, rtol=1e-10, atol=1e-12)
    rises = _fired(res, 0)
    assert rises == pytest.approx(1 / 12 + np.arange(3), abs=1e-7)
    resets = _fired(res, 1)                          # (the tenth is just past the end, 3 s)
    assert resets == pytest.approx(0.3 * np.arange(1, 10), abs=1e-7)
    assert res["n"][-1] == 3 and res["m"][-1] == 9


def test_condition_on_a_known_input_acts_where_the_input_changes(folder):
    """A known (discrete) input that steps from 1 to 3 at t = 0.5: when gear > 2 acts there."""
    mod = load(write(folder, "Known", """
        model Known
          input Integer gear(start = 1);
          input Real u;
          discrete Real k(start = 0);
          Real x(start = 0, fixed = true);
        equation
          der(x) = u + k;
          when gear > 2 then
            k = 10;
          end when;
        end Known;
    """))
    t = np.linspace(0.0, 1.0, 11)
    gear = np.where(t < 0.5, 1.0, 3.0)
    res = mod.simulate(t, np.zeros((1, t.size)), w={"gear": gear})
    assert _fired(res) == pytest.approx([0.5])
    assert np.max(np.abs(res["x"] - 10 * np.maximum(t - 0.5, 0))) < 1e-9


def test_event_iteration_that_does_not_settle_is_a_located_error(folder):
    """a flips at every iteration once go is set (its conditions read pre(a), which each
    iteration updates): an error with the time and the clause, not a hang."""
    mod = load(write(folder, "Flip", """
        model Flip
          Boolean go(start = false);
          Boolean a(start = false);
          Real x(start = 0, fixed = true);
        equation
          der(x) = 1;
          when x > 0.5 then
            go = true;
          end when;
          when go and pre(a) then
            a = false;
          elsewhen go and not pre(a) then
            a = true;
          end when;
        end Flip;
    """))
    with pytest.raises(SimulationError, match=r"the event iteration at t = 0\.5\d* s does not settle: the "
                                              r"when-clauses at Flip\.mdl:1[02] \(when\) keep firing"):
        mod.simulate(np.linspace(0.0, 1.0, 11), None)


def test_modelica_by_example_bouncing_ball(folder):
    """The ball as Modelica by Example writes it: its own types, an initial equation, v = der(h),
    the strict h < 0: its bounces at the analytic times too."""
    mod = load(write(folder, "MBEBall", """
        model MBEBall "The 'classic' bouncing ball model"
          type Height=Real(unit="m");
          type Velocity=Real(unit="m/s");
          parameter Real e=0.8 "Coefficient of restitution";
          parameter Height h0=1.0 "Initial height";
          Height h;
          Velocity v;
        initial equation
          h = h0;
        equation
          v = der(h);
          der(v) = -9.81;
          when h<0 then
            reinit(v, -e*pre(v));
          end when;
        end MBEBall;
    """))
    expected = _bounce_times(6)
    res = mod.simulate(np.linspace(0.0, 3.0, 301), None, rtol=1e-10, atol=1e-12)
    assert np.max(np.abs(_fired(res) - expected) / expected) < 1e-6


def test_sample_and_hold(folder):
    """y = x at every sample(0, 0.125) and held in between: y(t) = sin(0.125 floor(t / 0.125))."""
    mod = load(write(folder, "SampleHold", """
        model SampleHold
          parameter Real sample_time(unit="s") = 0.125;
          Real x "the continuous signal";
          discrete Real y "the sampled value";
        equation
          x = sin(time);
          when sample(0, sample_time) then
            y = x;
          end when;
        end SampleHold;
    """))
    t = np.linspace(0.003, 0.993, 34)               # no grid point on a sample instant
    res = mod.simulate(t, None)
    assert np.max(np.abs(res["y"] - np.sin(0.125 * np.floor(t / 0.125)))) < 1e-15


def test_boolean_defined_by_a_condition(folder):
    """Boolean tooCold = T < Tlow (an equation, not a when-clause) switches with the event of its
    relation; the thermostat written with it switches at the same analytic times."""
    mod = load(write(folder, "Thermostat2", """
        model Thermostat2
          parameter Real Tlow = 15, Thigh = 25, Th = 30;
          Boolean on(start = false);
          Boolean tooCold = T < Tlow;
          Boolean tooHot;
          Real T(start = 20, fixed = true);
        equation
          tooHot = T > Thigh;
          der(T) = if on then Th - T else -T;
          when tooCold then
            on = true;
          elsewhen tooHot then
            on = false;
          end when;
        end Thermostat2;
    """))
    res = mod.simulate(np.linspace(0.0, 6.0, 61), None, rtol=1e-10, atol=1e-10)
    first = math.log(20 / 15)
    ons, offs = _fired(res, 0), _fired(res, 1)
    assert ons == pytest.approx(first + math.log(5) * np.arange(4), rel=1e-6)
    assert offs == pytest.approx(first + math.log(3) + math.log(5) * np.arange(3), rel=1e-6)
    # (true for an instant only: heating starts as soon as T falls below Tlow)
    assert np.array_equal(res["tooCold"], (res["T"] < 15).astype(float))
