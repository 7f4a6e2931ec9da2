"""The operating point of the zero dynamics' linearisation (issue 16): without --at, the trim of
the model (the prescribed outputs at their start values, every derivative zero), not the start
values, which need not be an equilibrium.

The hovering vehicle's thrust starts at 0, where the body's tilt dynamics J th'' = l F sin(th)
have the eigenvalues 0, 0; at the trim F = m g they are +-sqrt(l m g / J) = +-9.905 (unstable).
The reference is python-control's transmission zeros of the linearisation at the trim (by
central differences of the forward model), and the closed form.
"""
from __future__ import annotations

import control
import numpy as np

from .helpers import module, write

HOVER = """
model Hover
  "A hovering vehicle: the thrust F lifts it and tilts its body on the lever l"
  parameter Real m = 1.0;
  parameter Real g = 9.81;
  parameter Real l = 1.0;
  parameter Real J = 0.1;
  input Real F(start = 0);
  output Real z;
  Real vz(start = 0);
  Real th(start = 0);
  Real om(start = 0);
equation
  der(z) = vz;
  m*der(vz) = F - m*g;
  der(th) = om;
  J*der(om) = l*F*sin(th);
  annotation(inverse(inputs = {F}, outputs = {z}));
end Hover;
"""
STEP = 1e-6


def _linearisation(fwd, x: np.ndarray, u: np.ndarray):
    """A, B, C, D of the forward model at (x, u) by central differences."""
    def f(xx, uu):
        return np.asarray(fwd.rhs(0.0, xx, uu), dtype=float)

    def h(xx, uu):
        return np.asarray(fwd.outputs(0.0, xx, uu), dtype=float)[:1]

    n, q = len(x), len(u)
    A, B = np.zeros((n, n)), np.zeros((n, q))
    C, D = np.zeros((1, n)), np.zeros((1, q))
    for j in range(n):
        e = np.zeros(n)
        e[j] = STEP
        A[:, j] = (f(x + e, u) - f(x - e, u)) / (2 * STEP)
        C[:, j] = (h(x + e, u) - h(x - e, u)) / (2 * STEP)
    for j in range(q):
        e = np.zeros(q)
        e[j] = STEP
        B[:, j] = (f(x, u + e) - f(x, u - e)) / (2 * STEP)
        D[:, j] = (h(x, u + e) - h(x, u - e)) / (2 * STEP)
    return A, B, C, D


def test_trim_gives_the_unstable_class_of_the_hovering_vehicle(tmp_path):
    path = write(tmp_path, "Hover", HOVER)
    inv, fwd = module(path, "inverse"), module(path, "forward")
    op = inv.OPERATING_POINT
    assert abs(op["F"] - 9.81) < 1e-9                # m g
    assert abs(op["vz"]) < 1e-12 and abs(op["th"]) < 1e-12 and abs(op["om"]) < 1e-12 and op["z"] == 0.0
    assert inv.OPERATING_POINT_SOURCE.startswith("trim")
    assert inv.ZD_CLASS == "unstable"
    x = np.array([op[n] for n in fwd.STATES])
    u = np.array([op[n] for n in fwd.INPUTS])
    zeros = np.sort_complex(control.ss(*_linearisation(fwd, x, u)).zeros())
    np.testing.assert_allclose(zeros.real, [-np.sqrt(98.1), np.sqrt(98.1)], rtol=1e-6)
    np.testing.assert_allclose(np.sort(inv.ZD_EIGENVALUES.real), zeros.real, rtol=1e-6)
    # at the start values (F = 0) the same model is marginal: what the class was before the trim
    at_start = module(path, "inverse", at=(("F", 0.0),))
    assert at_start.ZD_CLASS == "marginal" and np.allclose(at_start.ZD_EIGENVALUES, 0.0)


def test_info_says_which_point_was_used(tmp_path, cli):
    path = write(tmp_path, "Hover", HOVER)
    rc, out, _ = cli("info", path)
    assert rc == 0
    assert "unstable, eigenvalues 9.905, -9.905 at the operating point (trim: z=0" in out


TURN = """
model Turn "zero dynamics x2' = (y - 2) x2 + y: stable where y < 2, unstable where y > 2"
  input Real u(start = 0);
  output Real y;
  Real x1(start = 0);
  Real x2(start = 0);
equation
  der(x1) = u;
  der(x2) = (x1 - 2)*x2 + x1;
  y = x1;
  annotation(inverse(inputs = {u}, outputs = {y}));
end Turn;
"""


def test_class_change_along_the_trajectory_takes_the_non_causal_method(tmp_path):
    """Stable at the trim (y = 0: eigenvalue -2), unstable around the peak y = 2.5 (+0.5): the run
    takes the Picard iteration and reports the eigenvalues seen; method='causal' forces BDF2. Both
    agree with scipy's solve_ivp of x2' = (y - 2) x2 + y from the run's x2(0)."""
    from scipy.integrate import solve_ivp

    inv = module(write(tmp_path, "Turn", TURN), "inverse")
    assert inv.ZD_CLASS == "stable" and np.allclose(inv.ZD_EIGENVALUES, -2.0)
    t = np.linspace(0.0, 6.0, 6001)
    g = np.exp(-((t - 3) / 0.3) ** 2)
    Y = {"y": np.array([2.5 * g, 2.5 * g * (-2 * (t - 3) / 0.09)])}
    res = inv.simulate(t, Y)
    assert res.stats["method"].startswith("Picard")
    low, high = res.stats["zd_eigenvalues_along"]
    assert low == -2.0 and 0.3 < high <= 0.5
    forced = inv.simulate(t, Y, method="causal")
    assert forced.stats["method"].startswith("BDF2")

    def rhs(s, z):
        y = 2.5 * np.exp(-((s - 3) / 0.3) ** 2)
        return [(y - 2) * z[0] + y]

    for run in (res, forced):
        ref = solve_ivp(rhs, (0.0, 6.0), [run.eta[0, 0]], t_eval=t, rtol=1e-10, atol=1e-12).y[0]
        assert np.max(np.abs(run.eta[0] - ref)) < 1e-5 * np.max(np.abs(ref)) + 1e-6


TURN_HIGH = TURN.replace("Real x1(start = 0);", "Real x1(start = 3);")


def test_operating_point_is_the_trim_of_the_trajectory_start(tmp_path):
    """Compiled with y's start value 3 (trim eigenvalue y - 2 = +1: unstable), run on a trajectory
    from Y(t0) = 0.5 that stays below 2: the run linearises at the trim of Y(t0) (eigenvalue -1.5,
    python-control's transmission zero of the forward model linearised there) and integrates
    causally; before, the compile's class sent it to the Picard iteration, which diverged. eta
    against scipy's solve_ivp of x2' = (y - 2) x2 + y from the run's x2(0), which is on the slow
    manifold: x2(0) = -y/(y - 2) at y = 0.5."""
    from scipy.integrate import solve_ivp

    path = write(tmp_path, "Turn", TURN_HIGH)
    inv, fwd = module(path, "inverse"), module(path, "forward")
    assert inv.ZD_CLASS == "unstable" and np.allclose(inv.ZD_EIGENVALUES, 1.0)
    t = np.linspace(0.0, 6.0, 6001)
    y = 0.5 + 0.8 * np.sin(t)
    res = inv.simulate(t, {"y": np.array([y, 0.8 * np.cos(t)])})
    assert res.stats["method"].startswith("BDF2")
    assert "trim at Y(t0): y=0.5" in res.stats["zero_dynamics"]
    x_trim, u_trim = np.array([0.5, -0.5 / (0.5 - 2)]), np.array([0.0])
    zeros = control.ss(*_linearisation(fwd, x_trim, u_trim)).zeros()
    np.testing.assert_allclose(zeros.real, [-1.5], rtol=1e-6)
    np.testing.assert_allclose(res.stats["zd_eigenvalues"].real, zeros.real, rtol=1e-9)
    low, high = res.stats["zd_eigenvalues_along"]
    assert abs(low - (0.5 - 0.8 - 2)) < 0.01 and abs(high - (0.5 + 0.8 - 2)) < 0.01
    assert abs(res.eta[0, 0] - 0.5 / 1.5) < 1e-9

    def rhs(s, z):
        yy = 0.5 + 0.8 * np.sin(s)
        return [(yy - 2) * z[0] + yy]

    ref = solve_ivp(rhs, (0.0, 6.0), [res.eta[0, 0]], t_eval=t, rtol=1e-11, atol=1e-13).y[0]
    assert np.max(np.abs(res.eta[0] - ref)) < 1e-5


def test_unstable_trim_of_the_trajectory_start_takes_picard(tmp_path):
    """Compiled stable (y starts at 0: eigenvalue -2), run from Y(t0) = 3 where the trim's
    eigenvalue is +1: Picard from the run's trim, the bounded solution. Reference: scipy's
    solve_ivp backwards from the run's eta(T) (the error of the end value decays backwards as
    exp(-(T - t)), so over the first half it is below 1e-6 of it)."""
    from scipy.integrate import solve_ivp

    inv = module(write(tmp_path, "Turn", TURN), "inverse")
    assert inv.ZD_CLASS == "stable"
    t = np.linspace(0.0, 30.0, 6001)
    y = 3.0 + 0.5 * np.sin(t)
    res = inv.simulate(t, {"y": np.array([y, 0.5 * np.cos(t)])})
    assert res.stats["method"].startswith("Picard")
    np.testing.assert_allclose(res.stats["zd_eigenvalues"].real, [1.0], rtol=1e-9)
    assert "unstable at the operating point (trim at Y(t0): y=3" in res.stats["zero_dynamics"]

    def rhs(s, z):
        yy = 3.0 + 0.5 * np.sin(s)
        return [(yy - 2) * z[0] + yy]

    ref = solve_ivp(rhs, (30.0, 0.0), [res.eta[0, -1]], t_eval=t[::-1], rtol=1e-11, atol=1e-13).y[0][::-1]
    half = t <= 15.0
    assert np.max(np.abs(res.eta[0, half] - ref[half])) < 1e-5
