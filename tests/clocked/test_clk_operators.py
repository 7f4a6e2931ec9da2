"""Synchronous (clocked) models, Modelica chapter 16: each operator in a small model against a
closed form or a recursion computed here with NumPy. The grids avoid the tick instants (where a
result holds the value just before the tick), except where that convention is the point."""
from __future__ import annotations

import numpy as np

from tests.language.helpers import SOLVER_TOL, forward, relative_error

#: the run's start (the clocks' first tick), then grid times between ticks (none within 1e-4 s of a
#: multiple of 1/60 s)
GRID = np.concatenate([[0.0], np.linspace(0.0013, 0.9991, 163)])


def _write(tmp_path, name: str, body: str) -> str:
    path = tmp_path / f"{name}.mdl"
    path.write_text(f"model {name}\n{body}\nend {name};\n", encoding="utf-8")
    return str(path)


def _on(path: str, t: np.ndarray):
    mod = forward(path)
    return mod.simulate(t, np.zeros((len(mod.INPUTS), len(t))), rtol=SOLVER_TOL, atol=SOLVER_TOL)


FILTER = """  parameter Real a = 0.3, T = 0.1;
  Real x(start = 1);
  Real u, y;
equation
  u = sin(2*time) + time;
  x = previous(x) + a*(sample(u, Clock(T)) - previous(x));
  y = hold(x);"""


def _filter_reference(t: np.ndarray, a=0.3, T=0.1, start=1.0) -> np.ndarray:
    """x_k = x_{k-1} + a (u(kT) - x_{k-1}), x_{-1} = start; at t the value of the last tick."""
    k_last = int(np.floor(t.max() / T + 1e-9))
    x, values = start, []
    for k in range(k_last + 1):
        u = np.sin(2 * k * T) + k * T
        x = x + a * (u - x)
        values.append(x)
    return np.asarray(values)[np.floor(t / T + 1e-9).astype(int)]


def test_a_discrete_first_order_filter_follows_its_recursion(tmp_path):
    res = _on(_write(tmp_path, "Filter", FILTER), GRID)
    reference = _filter_reference(GRID)
    assert relative_error(res["x"], reference) < 1e-12
    assert relative_error(res["y"], reference) < 1e-12
    assert res.stats["when_fired"][:3] == [(0.0, 0), (0.1, 0), (0.2, 0)]


def test_at_a_tick_the_result_holds_the_value_before_it(tmp_path):
    t = np.linspace(0.0, 1.0, 11)                 # every point a tick
    res = _on(_write(tmp_path, "Filter", FILTER), t)
    values = _filter_reference(t)
    assert relative_error(res["x"][1:], values[:-1]) < 1e-12     # before the tick at t
    assert abs(res["x"][0] - values[0]) < 1e-12                   # at t0: after the start's tick


def test_hold_of_a_sampled_sine_is_the_staircase(tmp_path):
    body = """  Real xs, y;
equation
  xs = sample(sin(3*time), Clock(0.05));
  y = hold(xs) + 1;"""
    res = _on(_write(tmp_path, "Stairs", body), GRID)
    assert relative_error(res["y"], np.sin(3 * 0.05 * np.floor(GRID / 0.05)) + 1) < 1e-12


def test_sub_super_and_shift_sampling_on_a_rational_clock(tmp_path):
    body = """  Real x, z, w, v;
equation
  x = sample(time, Clock(1, 10));
  z = subSample(x, 2);
  w = superSample(x, 3);
  v = shiftSample(x, 1, 2);"""
    res = _on(_write(tmp_path, "Rates", body), GRID)
    tenth = 0.1 * np.floor(GRID * 10)
    assert relative_error(res["x"], tenth) < 1e-12
    assert relative_error(res["z"], 0.2 * np.floor(GRID * 5)) < 1e-12        # every other tick of x
    assert relative_error(res["w"], tenth) < 1e-12                           # x's last value, 3 times a tick
    shifted = np.where(GRID < 0.05, 0.0, 0.1 * np.floor((GRID - 0.05) * 10))  # ticks at 0.05 + 0.1 k
    assert relative_error(res["v"], shifted) < 1e-12
    fired = [t for t, _ in res.stats["when_fired"]]
    assert np.allclose(np.diff(fired), 1 / 60)         # the base clock: gcd of 1/10, 1/5, 1/30, shift 1/20


def test_super_sampling_reads_the_value_of_the_tick_it_shares(tmp_path):
    # at a tick of x, w = superSample(x) sees x's new value (x is solved first), not the one before:
    # on (0.2, 0.25) w is 0.2, not 0
    body = """  Real x, w;
equation
  x = sample(time, Clock(0.2));
  w = superSample(x, 4);"""
    res = _on(_write(tmp_path, "Shared", body), GRID)
    assert relative_error(res["w"], 0.2 * np.floor(GRID * 5)) < 1e-12


def test_interval_and_first_tick(tmp_path):
    body = """  Real c, dt, first, n(start = 0);
equation
  c = sample(time, Clock(0.25));
  dt = interval(c);
  first = if firstTick(c) then 1 else 0;
  n = previous(n) + first + 2*dt;"""
    res = _on(_write(tmp_path, "Ticks", body), GRID)
    k = np.floor(GRID / 0.25)
    assert relative_error(res["dt"], np.full_like(GRID, 0.25)) < 1e-12
    assert relative_error(res["first"], (k == 0).astype(float)) < 1e-12
    assert relative_error(res["n"], 1 + 0.5 * (k + 1)) < 1e-12


def test_a_linear_system_of_clocked_equations_is_solved_at_each_tick(tmp_path):
    # a + b = 2 s, a - b = previous(a): solved together (one BLT block) at every tick
    body = """  Real s, a(start = 0), b;
equation
  s = sample(time, Clock(0.1));
  a + b = 2*s;
  a - b = previous(a);"""
    res = _on(_write(tmp_path, "Block", body), GRID)
    a, values = 0.0, []
    for k in range(10):
        a = (2 * 0.1 * k + a) / 2
        values.append(a)
    assert relative_error(res["a"], np.asarray(values)[np.floor(GRID * 10).astype(int)]) < 1e-12


def test_an_integer_counter_and_an_interval_set_when_the_model_runs(tmp_path):
    body = """  parameter Real T = 0.1;
  Integer n(start = 0);
  Real s, total(start = 0);
equation
  s = sample(time, Clock(T));
  n = previous(n) + (if firstTick(s) then 10 else 1);
  total = previous(total) + interval(s);"""
    mod = forward(_write(tmp_path, "Counter", body))
    res = mod.simulate(GRID, np.zeros((0, len(GRID))), p={"T": 0.25}, rtol=SOLVER_TOL, atol=SOLVER_TOL)
    k = np.floor(GRID / 0.25)                       # ticks at 0, 0.25, 0.5, 0.75 with T = 0.25
    assert relative_error(res["n"], 10 + k) < 1e-12
    assert relative_error(res["total"], 0.25 * (k + 1)) < 1e-12


def test_a_tick_on_a_grid_point_to_rounding_holds_the_value_before_it(tmp_path):
    # the base clock of 1/30 s ticks at k * fl(1/30): its 21st tick, 0.69999999999999996, is the grid's
    # 0.7000000000000001 to rounding; that grid point holds the value before the tick, as every tick's does
    body = """  Real x, w;
equation
  x = sample(time, Clock(1, 10));
  w = superSample(x, 3);"""
    t = np.linspace(0.0, 1.0, 1001)
    res = _on(_write(tmp_path, "OnGrid", body), t)
    before = 0.1 * np.maximum(np.ceil(t * 10 - 1e-9) - 1, 0)      # the last tick strictly before t
    assert np.max(np.abs(res["x"] - before)) < 1e-15
    assert np.max(np.abs(res["w"] - before)) < 1e-15


BLOCKS = """package Chain
  connector RealInput = input Real;
  connector RealOutput = output Real;
  block Sampler "samples its input on a periodic clock"
    parameter Real period = 0.1;
    Clock clock = Clock(period);
    RealInput u;
    RealOutput y;
  equation
    y = sample(u, clock);
  end Sampler;
  block FirstOrder "a clocked first-order filter"
    parameter Real a = 0.5;
    RealInput u;
    RealOutput y(start = 0);
  equation
    y = previous(y) + a*(u - previous(y));
  end FirstOrder;
  block Hold
    RealInput u;
    RealOutput y;
  equation
    y = hold(u);
  end Hold;
  model Test
    Sampler sampler(period = 0.1);
    FirstOrder filter(a = 0.3, y(start = 1));
    Hold hold1;
    Real out;
  equation
    sampler.u = sin(2*time) + time;
    connect(sampler.y, filter.u);
    connect(filter.y, hold1.u);
    out = hold1.y;
  end Test;
end Chain;
"""


def test_clocked_blocks_connected_in_a_diagram(tmp_path):
    # the filter as blocks with connectors, the clock a Clock variable of the sampler, its interval
    # and the filter's gain modifiers
    path = tmp_path / "Chain.mdl"
    path.write_text(BLOCKS, encoding="utf-8")
    res = forward(str(path), "Chain.Test").simulate(GRID, None, rtol=SOLVER_TOL, atol=SOLVER_TOL)
    reference = _filter_reference(GRID)
    for name in ("out", "filter.y", "hold1.y"):
        assert relative_error(res[name], reference) < 1e-12, name


def test_sample_with_the_inferred_clock_and_a_shift_by_whole_ticks(tmp_path):
    body = """  Real x, y, v;
equation
  x = sample(time, Clock(0.1));
  y = sample(2*time) + 0*x;
  v = shiftSample(x, 2);"""
    res = _on(_write(tmp_path, "Inferred", body), GRID)
    tenth = 0.1 * np.floor(GRID * 10)
    assert relative_error(res["y"], 2 * tenth) < 1e-12          # sample(u) on x's clock
    # two ticks later: from 0.2 on, at ticks it shares with x, x's value of that tick
    assert relative_error(res["v"], np.where(GRID < 0.2, 0.0, tenth)) < 1e-12


def test_a_clock_variable_stands_for_its_clock(tmp_path):
    body = """  parameter Real T = 0.2;
  Clock c = Clock(T);
  Clock fast = c;
  Real x(start = 1), y;
equation
  x = previous(x) + 0.3*(sample(sin(2*time) + time, fast) - previous(x));
  y = hold(x);"""
    mod = forward(_write(tmp_path, "ClockVariable", body))
    res = mod.simulate(GRID, np.zeros((0, len(GRID))), p={"T": 0.1}, rtol=SOLVER_TOL, atol=SOLVER_TOL)
    assert relative_error(res["y"], _filter_reference(GRID)) < 1e-12
