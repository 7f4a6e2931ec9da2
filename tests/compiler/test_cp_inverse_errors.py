"""Bad input of issue 4: each a clear error, never a NaN."""
from __future__ import annotations

import re

import numpy as np
import pytest

from mdlsim.dsl.diagnostics import MdlError
from mdlsim.stdlib.runtime import SimulationError, feasibility
from mdlsim.stdlib.runtime import ZeroDynamicsError

from .helpers import inverse_system, module, write


def _clean(err: str) -> None:
    assert "Traceback" not in err and "internal error" not in err


TWO_OUTPUTS = """
    model TwoOutputs
      parameter Real a = 1;
      input Real u(start=0);
      input Real v(start=0);
      output Real y1;
      output Real y2;
      Real x1(start=0);
      Real x2(start=0);
    equation
      der(x1) = -a*x1 + u + v;
      der(x2) = -x2 + x1 + v;
      y1 = x1;
      y2 = x2;
      annotation(inverse(inputs={u}, outputs={y1, y2}));
    end TwoOutputs;
"""


def test_more_outputs_than_inputs(tmp_path, cli):
    path = write(tmp_path, "TwoOutputs", TWO_OUTPUTS)
    rc, out, err = cli("compile", path, "--mode", "inverse", "-o", tmp_path / "inv.py")
    assert rc == 1
    _clean(err)
    assert f"{path}: error: inverse problem is not well posed: 2 outputs prescribed, 1 input to solve for" in err
    assert "prescribed outputs: y1, y2" in err and "inputs solved for: u" in err
    assert not (tmp_path / "inv.py").exists()


def test_fewer_outputs_than_inputs(tmp_path, cli):
    path = write(tmp_path, "TwoOutputs", TWO_OUTPUTS)
    rc, out, err = cli("compile", path, "--mode", "inverse", "--inputs", "u,v", "--outputs", "y1")
    assert rc == 1
    _clean(err)
    assert "inverse problem is not well posed: 1 output prescribed, 2 inputs to solve for" in err
    # the same choice that is well posed compiles
    rc, out, err = cli("compile", path, "--mode", "inverse", "--inputs", "u,v", "--outputs", "y1,y2",
                       "-o", tmp_path / "inv.py")
    assert rc == 0 and (tmp_path / "inv.py").is_file()


def test_output_that_no_input_reaches(tmp_path, cli):
    path = write(tmp_path, "NoPath", """
        model NoPath
          parameter Real a = 1;
          input Real u(start=0);
          output Real y;
          Real x1(start=0);
          Real x2(start=1);
        equation
          der(x1) = -a*x1 + u;
          der(x2) = -x2 + sin(x2);
          y = x2;
        end NoPath;
    """)
    rc, out, err = cli("compile", path, "--mode", "inverse")
    assert rc == 1
    _clean(err)
    assert "output 'y' does not depend on any input: its relative degree is infinite" in err


def test_singular_decoupling_matrix(tmp_path, cli):
    path = write(tmp_path, "SingularBeta", """
        model SingularBeta "both outputs see only u + v"
          parameter Real a = 1;
          input Real u(start=0);
          input Real v(start=0);
          output Real y1;
          output Real y2;
          Real x1(start=0);
          Real x2(start=0);
        equation
          der(x1) = -a*x1 + u + v;
          der(x2) = -x2 + 2*u + 2*v;
          y1 = x1;
          y2 = x2;
        end SingularBeta;
    """)
    rc, out, err = cli("compile", path, "--mode", "inverse")
    assert rc == 1
    _clean(err)
    assert "relative degree of outputs 'y1', 'y2' is undefined at the operating point" in err
    assert "decoupling matrix is singular" in err
    assert re.search(r"\[\[1\.? +1\.?\]\s*\[2\.? +2\.?\]\]", err)


def test_relative_degree_fails_where_beta_vanishes(tmp_path):
    """beta = x2 vanishes at x2 = 0 (the start value): undefined there, and said where."""
    path = write(tmp_path, "Vanishing", """
        model Vanishing
          parameter Real a = 1;
          input Real u(start=0);
          output Real y;
          Real x1(start=0);
          Real x2(start=0);
        equation
          der(x1) = -a*x1 + x2*u;
          der(x2) = 1 - x2;
          y = x1;
        end Vanishing;
    """)
    with pytest.raises(MdlError) as err:
        inverse_system(path, at=(("x2", 0.0),))
    text = err.value.render()
    assert "relative degree of output 'y' is undefined at the operating point" in text
    assert "x2=0" in text
    # elsewhere it is defined (r = 1, no zero dynamics... x2 is eta)
    inv = inverse_system(path, at=(("x2", 0.5),))
    assert inv.relative_degree == (1,) and inv.eta == ("x2",)


NO_ETA = """
    model NoEta "y' has switches on x2 and on x3; eta can hold only one of them"
      parameter Real a = 1;
      input Real u(start=0);
      output Real y;
      Real x1(start=0);
      Real x2(start=1);
      Real x3(start=1);
    equation
      der(x1) = (if x2 > 0 then x2 else 0.5*x2) + (if x3 > 0 then x3 else 0.5*x3);
      der(x2) = -x2 + u;
      der(x3) = -2*x3 + u;
      y = x1;
    end NoEta;
"""


def test_no_admissible_eta(tmp_path, cli):
    path = write(tmp_path, "NoEta", NO_ETA)
    rc, out, err = cli("compile", path, "--mode", "inverse")
    assert rc == 1
    _clean(err)
    assert "no admissible choice of" in err
    # it says which if-expression prevents each choice
    assert "eta = (x2): the if-expression condition 'x3 > 0'" in err
    assert re.search(r"eta = \(x3\): the if-expression condition 'x2 > 0'", err)


def test_eta_given_that_is_not_admissible(tmp_path, cli):
    path = write(tmp_path, "NoEta",
                 NO_ETA.replace("der(x1) = (if x2 > 0 then x2 else 0.5*x2) + (if x3 > 0 then x3 else 0.5*x3);",
                                "der(x1) = (if x2 > 0 then x2 else 0.5*x2) + x3;"))
    rc, out, err = cli("compile", path, "--mode", "inverse", "--eta", "x3")
    assert rc == 1
    _clean(err)
    assert "eta = (x3) from the command line is not admissible" in err and "'x2 > 0'" in err
    rc, out, err = cli("compile", path, "--mode", "inverse", "--eta", "x2", "-o", tmp_path / "inv.py")
    assert rc == 0


def test_singular_psi_inverse_during_a_run(tmp_path):
    """y = exp(x): psi^-1 is x = log(y), undefined once the prescribed y reaches 0 (t = 2 pi/3)."""
    mod = module(write(tmp_path, "Exp", """
        model Exp
          parameter Real a = 1;
          input Real u(start=0);
          output Real y;
          Real x(start=0);
        equation
          der(x) = -a*x + u;
          y = exp(x);
        end Exp;
    """), "inverse")
    t = np.linspace(0.0, 4.0, 41)
    Y = {"y": np.array([np.cos(t) + 0.5, -np.sin(t)])}
    with pytest.raises(SimulationError) as err:
        mod.simulate(t, Y, strict=True)
    message = str(err.value)
    assert "inverse coordinate change psi^-1 is singular or undefined at t = 2.1, 2.2, 2.3 s" in message
    # before that point, the inverse is finite and exact
    ok = t < 2.0
    res = mod.simulate(t[ok], {"y": Y["y"][:, ok]})
    np.testing.assert_allclose(res.u[0], -np.sin(t[ok]) / Y["y"][0, ok] + np.log(Y["y"][0, ok]), rtol=1e-12)
    # without strict the run goes on: y = cos t + 1/2 <= 0 on 2.1 <= t <= 4.1 - 2.1 = 4.18 (here 2.1..4.0)
    res = mod.simulate(t, Y)
    bad = Y["y"][0] <= 0
    np.testing.assert_array_equal(res.feasible, ~bad)
    np.testing.assert_array_equal(res.infeasible_reason[bad], feasibility.PSI_UNSOLVABLE)
    last = np.nonzero(~bad)[0][-1]
    np.testing.assert_array_equal(res.x[0, bad], res.x[0, last])         # held at the last solution
    np.testing.assert_array_equal(res.u[0, bad], res.u[0, last])
    (stretch,) = res.stats["infeasible"]
    assert (stretch.t_start, stretch.t_end) == (t[bad][0], t[bad][-1])
    assert "no states produce the prescribed y" in stretch.describe()


def test_singular_beta_during_a_run(tmp_path):
    """x' = -a x + x u, y = x: beta = y vanishes where the prescribed y crosses 0 (t = 1 on the grid)."""
    mod = module(write(tmp_path, "BetaZero", """
        model BetaZero
          parameter Real a = 1;
          input Real u(start=1);
          output Real y;
          Real x(start=1);
        equation
          der(x) = -a*x + x*u;
          y = x;
        end BetaZero;
    """), "inverse")
    t = np.arange(31) / 10.0
    Y = {"y": np.array([t - 1.0, np.ones_like(t)])}
    with pytest.raises(SimulationError, match=r"decoupling matrix beta is singular at t = 1 s \(the input cannot"):
        mod.simulate(t, Y, strict=True)
    # without strict: u = (y' + a y) / y = 1 + 1/(t - 1) everywhere but t = 1, held there
    res = mod.simulate(t, Y)
    at = np.isclose(t, 1.0)
    np.testing.assert_array_equal(res.feasible, ~at)
    assert res.infeasible_reason[at] == feasibility.BETA_SINGULAR and res.stats["infeasible_points"] == 1
    np.testing.assert_allclose(res.u[0, ~at], 1 + 1 / (t[~at] - 1), rtol=1e-12)
    assert res.u[0, at] == res.u[0, np.nonzero(at)[0] - 1]
    (stretch,) = res.stats["infeasible"]
    assert stretch.describe().startswith("u has no effect on y at t = 1.0-1.0 s")


PICARD = """
    model Hardening "unstable, strongly nonlinear zero dynamics: eta' = 2 eta + eta^3 + y"
      parameter Real a = 1;
      input Real u(start=0);
      output Real y;
      Real x1(start=0);
      Real x2(start=0);
    equation
      der(x1) = -a*x1 + u;
      der(x2) = 2*x2 + x2^3 + x1;
      y = x1;
    end Hardening;
"""


def _bvp_reference(t, y):
    """The bounded solution of eta' = 2 eta + eta^3 + y(t) by scipy's collocation BVP solver (a second
    method), with the quasi-static end value as the boundary condition, like the iteration."""
    from scipy.integrate import solve_bvp
    from scipy.interpolate import CubicSpline
    ys = CubicSpline(t, y)
    end = np.roots([1, 0, 2, y[-1]])
    end = float(np.real(end[np.abs(np.imag(end)) < 1e-12][0]))
    sol = solve_bvp(lambda s, e: np.vstack([2 * e[0] + e[0] ** 3 + ys(s)]), lambda a, b: np.array([b[0] - end]),
                    t, np.zeros((1, t.size)), tol=1e-10, max_nodes=100000)
    assert sol.success
    return sol.sol(t)[0]


def test_nonlinear_unstable_zero_dynamics_by_picard(tmp_path):
    """A small drive: the Picard iteration converges (eta_op = 0) to the bounded solution."""
    mod = module(write(tmp_path, "Hardening", PICARD), "inverse")
    assert mod.ETA == ("x2",) and mod.ZD_CLASS == "unstable" and not mod.ZD_LINEAR
    t = np.linspace(0.0, 4.0, 4001)
    y = 0.3 * np.sin(2 * t) ** 2
    res = mod.simulate(t, {"y": np.array([y, 0.6 * np.sin(4 * t)])})
    assert res.stats["iterations"] > 2 and res.stats["changes"][-1] < 1e-9
    assert relative_error_inside(res["x2"], _bvp_reference(t, y), t) < 1e-5


def relative_error_inside(a, b, t, margin=1.0):
    inside = t <= t[-1] - margin
    return float(np.max(np.abs(a[inside] - b[inside])) / np.max(np.abs(b[inside])))


def test_picard_iteration_that_does_not_converge(tmp_path):
    mod = module(write(tmp_path, "Hardening", PICARD), "inverse")
    t = np.linspace(0.0, 4.0, 401)
    Y = {"y": np.array([5 * np.sin(t) ** 2, 10 * np.sin(t) * np.cos(t)])}
    with pytest.raises(ZeroDynamicsError) as err:
        mod.simulate(t, Y)
    message = str(err.value)
    assert "Picard iteration (3.13)-(3.14) does not converge" in message
    assert "Lipschitz condition (3.15)-(3.16)" in message
    assert re.search(r"largest deviation of eta from the operating point: [0-9.e+]+", message)
    assert "nan" not in message.lower()


def test_zero_dynamics_failure_through_the_command_line(tmp_path, cli):
    path = write(tmp_path, "Hardening", PICARD)
    t = np.linspace(0.0, 4.0, 401)
    table = np.column_stack([t, 5 * np.sin(t) ** 2, 10 * np.sin(t) * np.cos(t)])
    csv = tmp_path / "Y.csv"
    np.savetxt(csv, table, delimiter=",", header="t,y,der(y)", comments="")
    rc, out, err = cli("simulate", path, "--mode", "inverse", "--Y", csv)
    _clean(err)
    assert rc == 1 and "does not converge" in err


FOLD = """
model Fold "a sensor whose reading has a minimum: readings below it have no state"
  input Real u(start = 0) "Rate";
  Real x(start = 1, fixed = true) "State";
  output Real y "Reading";
equation
  der(x) = u;
  y = x^2 + 1 + 0.1*sin(x);
end Fold;
"""


def test_torn_block_without_solution_at_some_points_is_reported_as_infeasible(tmp_path):
    """psi^-1 of Fold is a torn block (Newton on x^2 + 1 + 0.1 sin x = y). Where the prescribed
    y = 1.5 + cos t is below the reading's minimum (scipy's minimize_scalar) there is no x: those
    points, and only those, are infeasible, with the block named as the cause; elsewhere x solves
    the equation. Before, one such point stopped the run (the Newton solve does not converge)."""
    from scipy.optimize import minimize_scalar
    mod = module(write(tmp_path, "Fold", FOLD), "inverse")
    assert mod.PSI_INVERSE == "numeric (Newton)"
    t = np.linspace(0.0, 4.0, 41)
    y = 1.5 + np.cos(t)
    res = mod.simulate(t, {"y": np.vstack([y, -np.sin(t)])})
    lowest = minimize_scalar(lambda x: x ** 2 + 1 + 0.1 * np.sin(x), bracket=(-1.0, 1.0), tol=1e-12).fun
    np.testing.assert_array_equal(~res.feasible, y < lowest)
    x = res["x"][res.feasible]
    np.testing.assert_allclose(x ** 2 + 1 + 0.1 * np.sin(x), y[res.feasible], rtol=0, atol=1e-9)
    (stretch,) = res.stats["infeasible"]
    assert (stretch.t_start, stretch.t_end) == (pytest.approx(2.1), pytest.approx(4.0))
    assert stretch.describe() == ("no states produce the prescribed y at t = 2.1-4.0 s: the Newton solve of "
                                  "psi0 (unknowns x) does not converge there")
    with pytest.raises(SimulationError, match=r"psi\^-1 is singular or undefined at t = 2\.1, 2\.2, 2\.3 s"):
        mod.simulate(t, {"y": np.vstack([y, -np.sin(t)])}, strict=True)


SPLIT = """
model SplitAtFullLoad "a requested force split into a drive through a supply flow and a brake with a lag"
  parameter Real p_a = 1 "Supply pressure: no flow beyond it";
  parameter Real T_b = 0.1 "Brake lag";
  parameter Real dF = 0.05 "Half-width of the drive/brake blend";
  parameter Real c = 0.1 "Linear drag";
  input Real F(start = 0.5) "Requested force";
  output Real v(start = 0) "Speed";
  Real p(start = 0.5) "Pressure driving the vehicle";
  Real tau(start = 0) "Brake force";
  Real F_min "Least drive (the drag grows with the speed)";
  Real F_eng "Drive's share";
  Real F_brake "Brake's share";
equation
  F_min = -0.2 - 0.1*v;
  F_eng = F_min + dF*Powertrain.Functions.smoothPositive((F - F_min)/dF);
  F_brake = F_eng - F;
  der(v) = p - tau - c*v;
  der(p) = (F_eng - F_min)*(if p >= p_a then 0 else sqrt(1 - p/p_a)) - p;
  T_b*der(tau) = F_brake - tau;
  annotation(inverse(inputs={F}, outputs={v}, eta={tau}));
end SplitAtFullLoad;
"""


def _split_rhs(F):
    """SplitAtFullLoad's right-hand side by hand, the force F(t) given."""
    def positive(x):
        return 0.0 if x <= -1 else (x if x >= 1 else (x + 1) ** 3 * (3 - x) / 16)

    def rhs(t, s):
        v, p, tau = s
        f_min = -0.2 - 0.1 * v
        f_eng = f_min + 0.05 * positive((F(t) - f_min) / 0.05)
        flow = 0.0 if p >= 1 else np.sqrt(1 - p)
        return [p - tau - 0.1 * v, (f_eng - f_min) * flow - p, (f_eng - F(t) - tau) / 0.1]
    return rhs


def test_a_limit_hit_inside_a_drive_brake_split_is_infeasible_not_an_error(tmp_path):
    """beta is the sum of the drive's path (its flow stops at p = p_a) and the brake's (zero while
    the brake is released), a factor of two states (p, and v through the drag): where the prescribed
    speed needs p >= p_a (p = v' + c v + tau, by hand) and the brake is released, the input has no
    effect. Those points, and only those, are infeasible, with beta's zero named (the compiler
    searches a factor of several states along each); the run goes on and brakes afterwards, and a
    forward run of the hand-written equations (solve_ivp) with the force found follows the speed.
    Before, the one-point Newton solve of the zero dynamics' step stopped the run there."""
    from scipy.integrate import solve_ivp
    from scipy.interpolate import CubicSpline

    from .helpers import smooth_step
    mod = module(write(tmp_path, "SplitAtFullLoad", SPLIT), "inverse")
    assert mod.SINGULAR_WHERE == ("p = p_a (1)",)
    t = np.linspace(0.0, 10.0, 1001)
    Y = smooth_step(t, 0.0, 4.0, 0.0, 8.0, 2) + smooth_step(t, 6.0, 8.0, 0.0, -8.0, 2)
    res = mod.simulate(t, {"v": Y})
    full_load = Y[1] + 0.1 * Y[0] + res["tau"] >= 1.0
    assert 200 < full_load.sum() < 400
    np.testing.assert_array_equal(~res.feasible, full_load)
    (stretch,) = res.stats["infeasible"]
    assert stretch.describe() == ("F has no effect on v at t = 0.8-3.6 s: the decoupling matrix beta is "
                                  "singular (it vanishes where p = p_a (1))")
    assert np.max(res["tau"]) > 5.0                       # it brakes from t = 6 s
    after = t >= 4.0
    F = CubicSpline(t[after], res["F"][after])
    k = int(np.argmax(after))
    sol = solve_ivp(_split_rhs(F), (4.0, 10.0), [res["v"][k], res["p"][k], res["tau"][k]], t_eval=t[after],
                    method="LSODA", rtol=1e-10, atol=1e-10)
    # (the inverse's brake force is BDF2's on the 0.01-s grid, against the brake lag of 0.1 s)
    np.testing.assert_allclose(sol.y[0], Y[0][after], rtol=0, atol=1e-3)
