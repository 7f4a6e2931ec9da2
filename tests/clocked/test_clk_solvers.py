"""Solver clocks (Modelica 16.8.2): a clocked partition with der() discretized by
Clock(c, solverMethod="ExplicitEuler") or "ImplicitEuler" with the step interval(), each against
the method's recursion computed here with NumPy (x_i = x_{i-1} + h·ẋ_{i-1}, resp. h·ẋ_i, the start
value at the first tick), a continuous plant between the ticks in closed form. The grids avoid
the tick instants (where a result holds the value before the tick)."""
from __future__ import annotations

import numpy as np

from tests.language.helpers import SOLVER_TOL, forward, relative_error

H = 0.1
#: grid times between the ticks of a 0.1 s clock over 1 s (the first just after the start's tick)
GRID = np.concatenate([[0.0], np.arange(10) * H + 0.037])
#: the tick each grid time follows
LAST_TICK = np.floor(GRID / H + 1e-9).astype(int)


def _write(tmp_path, name: str, body: str) -> str:
    path = tmp_path / f"{name}.mdl"
    path.write_text(f"model {name}\n{body}\nend {name};\n", encoding="utf-8")
    return str(path)


def _on(path: str, t: np.ndarray = GRID):
    mod = forward(path)
    return mod.simulate(t, np.zeros((len(mod.INPUTS), len(t))), rtol=SOLVER_TOL, atol=SOLVER_TOL)


Z_TRANSFORMS = """  Real x;
  Real v;
  Real a;
equation
  der(x) = v;
  der(v) = a;
  a = sample(sin(time), Clock(Clock(0.1), solverMethod="ExplicitEuler"));"""


def test_explicit_euler_integrates_a_sampled_acceleration_twice(tmp_path):
    res = _on(_write(tmp_path, "ZTransforms", Z_TRANSFORMS))
    x, v, xs, vs, accs = 0.0, 0.0, [], [], []
    for i in range(11):
        if i > 0:
            x, v = x + H * v, v + H * accs[-1]
        xs.append(x)
        vs.append(v)
        accs.append(np.sin(i * H))
    assert relative_error(res["x"], np.array(xs)[LAST_TICK]) < 1e-12
    assert relative_error(res["v"], np.array(vs)[LAST_TICK]) < 1e-12
    assert relative_error(res["der_v"], np.array(accs)[LAST_TICK]) < 1e-12
    assert res["x"][-1] > 0.08                       # x_10 = 0.0814 (a real integration, not zeros)


FIRST_ORDER = """  Real x(start = 1, fixed = true);
  Real u, y;
equation
  u = sample(sin(time), Clock(Clock(1, 10), solverMethod="{method}"));
  der(x) = -x + u;
  y = hold(x);"""


def test_explicit_and_implicit_euler_of_a_first_order_lag(tmp_path):
    explicit = _on(_write(tmp_path, "LagE", FIRST_ORDER.format(method="ExplicitEuler")))
    implicit = _on(_write(tmp_path, "LagI", FIRST_ORDER.format(method="ImplicitEuler")))
    xe, xi, ue, ie = 1.0, 1.0, [], []
    for i in range(11):
        u = np.sin(i * H)
        if i > 0:
            xe = xe + H * (-xe + np.sin((i - 1) * H))        # x_i = x_{i-1} + h·f(x_{i-1}, u_{i-1})
            xi = (xi + H * u) / (1 + H)                      # x_i = x_{i-1} + h·f(x_i, u_i)
        ue.append(xe)
        ie.append(xi)
    assert relative_error(explicit["y"], np.array(ue)[LAST_TICK]) < 1e-12
    assert relative_error(implicit["y"], np.array(ie)[LAST_TICK]) < 1e-12
    assert abs(explicit["y"][-1] - implicit["y"][-1]) > 1e-3      # the two methods differ


PI_PLANT = """  parameter Real k = 2, Ti = 0.5, m = 1, ref = 1;
  Real x1(start = 0, fixed = true), x2(start = 0, fixed = true);
  Real vd, e, xd, u, f;
equation
  // continuous PI controller in a clocked partition
  vd = sample(x2, Clock(Clock(1, 10), solverMethod="ImplicitEuler"));
  e = ref - vd;
  der(xd) = e / Ti;
  u = k * (e + xd);
  // physical model
  f = hold(u);
  der(x1) = x2;
  m * der(x2) = f;"""


def test_an_implicit_euler_pi_controller_drives_a_continuous_mass(tmp_path):
    res = _on(_write(tmp_path, "SolverPI", PI_PLANT))
    k, ti, m = 2.0, 0.5, 1.0
    x1, x2, xd, ticks = 0.0, 0.0, 0.0, []
    for i in range(11):
        e = 1.0 - x2
        if i > 0:
            xd = xd + H * e / ti
        u = k * (e + xd)
        ticks.append((x1, x2, u))
        x1, x2 = x1 + H * x2 + u * H ** 2 / (2 * m), x2 + H * u / m   # the force constant until the next tick
    x1s, x2s, us = (np.array(c) for c in zip(*ticks))
    dt = GRID - LAST_TICK * H
    last = LAST_TICK
    assert relative_error(res["u"], us[last]) < 1e-12
    assert relative_error(res["x2"], x2s[last] + dt * us[last] / m) < 1e-9
    assert relative_error(res["x1"], x1s[last] + x2s[last] * dt + us[last] * dt ** 2 / (2 * m)) < 1e-9


INFERENCE = """  Real x(start = 3) "explicitly ExplicitEuler";
  Real y "explicitly ImplicitEuler";
  Real z "ExplicitEuler inferred through subSample";
equation
  der(x) = -x + sample(1, Clock(Clock(1, 10), solverMethod="ExplicitEuler"));
  der(y) = subSample(x, 2) + sample(1, Clock(Clock(2, 10), solverMethod="ImplicitEuler"));
  der(z) = subSample(x, 2) + 1;"""


def test_a_sub_clock_without_a_method_takes_the_one_it_is_linked_to(tmp_path):
    res = _on(_write(tmp_path, "InferenceTest", INFERENCE))
    x, dx, y, z, dz, rows = 3.0, 0.0, 0.0, 0.0, 0.0, []
    for i in range(11):
        if i > 0:
            x = x + H * dx
        dx = -x + 1
        if i % 2 == 0:                             # the 0.2 s sub-clock of y and z
            if i > 0:
                y = y + 2 * H * (x + 1)            # implicit: der(y) at this tick
                z = z + 2 * H * dz                 # explicit: der(z) at the last tick
            dz = x + 1
        rows.append((x, y, z))
    xs, ys, zs = (np.array(c) for c in zip(*rows))
    assert relative_error(res["x"], xs[LAST_TICK]) < 1e-12
    assert relative_error(res["y"], ys[LAST_TICK]) < 1e-12
    assert relative_error(res["z"], zs[LAST_TICK]) < 1e-12
