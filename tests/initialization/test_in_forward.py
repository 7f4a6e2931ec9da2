"""The initial system of a forward model (Modelica 8.6): the model's equations, its initial
equations and the start values with fixed = true, solved at t0; each against a closed form."""
from __future__ import annotations

import numpy as np
import pytest

from tests.compiler.helpers import module, write

TIGHT = dict(rtol=1e-10, atol=1e-12)


def rel(actual, expected) -> float:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    return float(np.max(np.abs(actual - expected)) / np.max(np.abs(expected)))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("initialization")


STEADY = """
    model SteadyStart "tau x' = k u - x, in steady state at t0: x(t0) = k u(t0)"
      parameter Real tau = 0.5;
      parameter Real k = 2;
      input Real u(start = 3);
      output Real y;
      Real x(start = 0);
    initial equation
      der(x) = 0;
    equation
      tau*der(x) = k*u - x;
      y = x;
    end SteadyStart;
"""


def test_steady_state_start_follows_the_input_and_the_parameters(folder):
    mod = module(write(folder, "SteadyStart", STEADY))
    assert mod.initial_state() == pytest.approx([6.0], rel=1e-15)              # u at its start value 3
    assert mod.initial_state(p={"k": 3.0}) == pytest.approx([9.0], rel=1e-15)
    assert mod.initial_state(u=[4.0]) == pytest.approx([8.0], rel=1e-15)
    # u = 3 + t: x = k (3 + t) - k tau + k tau exp(-t / tau), x(0) = k u(0) = 6
    t = np.linspace(0.0, 3.0, 61)
    res = mod.simulate(t, (3.0 + t)[None, :], **TIGHT)
    exact = 2.0 * (3.0 + t) - 1.0 + np.exp(-2.0 * t)
    assert rel(res["x"], exact) < 1e-8
    # u = 4 + t: the run starts in steady state at its own u(t0) = 4, x(0) = 8
    res = mod.simulate(t, (4.0 + t)[None, :], **TIGHT)
    assert rel(res["x"], 2.0 * (4.0 + t) - 1.0 + np.exp(-2.0 * t)) < 1e-8


def test_nonlinear_steady_state_by_newton(folder):
    """der(x) = a - x^3 = 0 is not solved in closed form by the compiler: Newton from the start value."""
    mod = module(write(folder, "CubicSteady", """
        model CubicSteady
          parameter Real a = 8;
          Real x(start = 1);
        initial equation
          der(x) = 0;
        equation
          der(x) = a - x^3;
        end CubicSteady;
    """))
    assert mod.initial_state() == pytest.approx([2.0], rel=1e-12)
    assert mod.initial_state(p={"a": 27.0}) == pytest.approx([3.0], rel=1e-12)
    res = mod.simulate(np.linspace(0.0, 1.0, 11), None, **TIGHT)
    assert np.max(np.abs(res["x"] - 2.0)) < 1e-10                              # it stays there


NONLINEAR = """
    model NonlinearStart "x^3 + x = 10 (x = 2) and an output y = z^2 = 4 (z = 2 near its guess 1)"
      parameter Real a = 0.7;
      parameter Real b = 0.3;
      output Real y;
      Real x(start = 1);
      Real z(start = 1);
    initial equation
      x^3 + x = 10;
      y = 4;
    equation
      der(x) = -a*x;
      der(z) = -b*z;
      y = z^2;
    end NonlinearStart;
"""


def test_nonlinear_initial_equations(folder):
    mod = module(write(folder, "NonlinearStart", NONLINEAR))
    x0 = dict(zip(mod.STATES, mod.initial_state()))
    assert x0["x"] == pytest.approx(2.0, rel=1e-12) and x0["z"] == pytest.approx(2.0, rel=1e-12)
    t = np.linspace(0.0, 4.0, 41)
    res = mod.simulate(t, None, **TIGHT)
    assert rel(res["x"], 2.0 * np.exp(-0.7 * t)) < 1e-8
    assert rel(res["y"], 4.0 * np.exp(-0.6 * t)) < 1e-8


def test_a_start_value_with_fixed_false_is_a_guess(folder):
    """z(start = -1, fixed = false): the initial equation y = 4 decides, Newton starts at -1 and
    finds the root near it (z = -2)."""
    text = NONLINEAR.replace("Real z(start = 1);", "Real z(start = -1, fixed = false);") \
        .replace("NonlinearStart", "GuessStart")
    mod = module(write(folder, "GuessStart", text))
    x0 = dict(zip(mod.STATES, mod.initial_state()))
    assert x0["z"] == pytest.approx(-2.0, rel=1e-12)


def test_initial_value_of_a_parameter_dependent_fixed_start(folder):
    mod = module(write(folder, "FixedParameterStart", """
        model FixedParameterStart
          parameter Real x_0 = 1.5;
          Real x(start = x_0, fixed = true);
        equation
          der(x) = -x;
        end FixedParameterStart;
    """))
    assert mod.initial_state() == pytest.approx([1.5])
    assert mod.initial_state(p={"x_0": -4.0}) == pytest.approx([-4.0])
    t = np.linspace(0.0, 2.0, 21)
    res = mod.simulate(t, None, p={"x_0": -4.0}, **TIGHT)
    assert rel(res["x"], -4.0 * np.exp(-t)) < 1e-8


def test_initial_operator_is_true_only_during_initialization(folder):
    """y = if initial() then 2 else 7 + t: the initial equation x = y gives x(0) = 2, while y = 7 + t
    afterwards."""
    mod = module(write(folder, "InitialOperator", """
        model InitialOperator
          Real x;
          Real y;
        initial equation
          x = y;
        equation
          der(x) = 0;
          y = if initial() then 2 else 7 + time;
        end InitialOperator;
    """))
    t = np.linspace(0.0, 1.0, 11)
    res = mod.simulate(t, None, **TIGHT)
    assert np.all(res["x"] == 2.0)
    assert np.all(res["y"][1:] == 7.0 + t[1:])


# ---------------------------------------------------------------------------- a connector model

FLANGE = """
    connector Flange "A rotational flange: angle and torque"
      Real phi;
      flow Real tau;
    end Flange;
"""
INERTIA = """
    model Inertia
      parameter Real J = 1;
      Flange flange_a;
      Flange flange_b;
      Real phi;
      Real w;
    equation
      phi = flange_a.phi;
      phi = flange_b.phi;
      w = der(phi);
      J*der(w) = flange_a.tau + flange_b.tau;
    end Inertia;
"""
SPRING_DAMPER = """
    model SpringDamper "The relative angle phi_rel is not a state (it is the difference of two)"
      parameter Real c = 100;
      parameter Real d = 2;
      Flange flange_a;
      Flange flange_b;
      Real phi_rel;
      Real w_rel;
      Real tau;
    equation
      phi_rel = flange_b.phi - flange_a.phi;
      w_rel = der(phi_rel);
      tau = c*phi_rel + d*w_rel;
      flange_b.tau = tau;
      flange_a.tau = -tau;
    end SpringDamper;
"""
SYSTEM = """
    model TwoInertias "Two inertias coupled by a spring-damper whose relative angle starts at -1"
      Inertia i1(J = 1, phi(start = 0, fixed = true), w(start = 0, fixed = true));
      Inertia i2(J = 2, w(start = 0, fixed = true));
      SpringDamper sd(c = 100, d = 2, phi_rel(start = -1, fixed = true));
    equation
      connect(i1.flange_b, sd.flange_a);
      connect(sd.flange_b, i2.flange_a);
    end TwoInertias;
"""


def _two_inertias_exact(t, J1=1.0, J2=2.0, c=100.0, d=2.0, q0=-1.0):
    """q = phi2 - phi1: q'' = -(1/J1 + 1/J2)(c q + d q'), q(0) = q0, q'(0) = 0; the momentum is zero."""
    mu = 1.0 / J1 + 1.0 / J2
    w0, zeta = np.sqrt(c * mu), d * mu / (2.0 * np.sqrt(c * mu))
    wd = w0 * np.sqrt(1.0 - zeta ** 2)
    q = q0 * np.exp(-zeta * w0 * t) * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))
    centre = J2 * q0 / (J1 + J2)             # J1 phi1 + J2 phi2 = J2 q0 for all t
    return centre - J2 * q / (J1 + J2), centre + J1 * q / (J1 + J2)


def test_fixed_start_of_a_variable_that_is_not_a_state(folder):
    for name, text in (("Flange", FLANGE), ("Inertia", INERTIA), ("SpringDamper", SPRING_DAMPER),
                       ("TwoInertias", SYSTEM)):
        write(folder, name, text)
    mod = module(folder / "TwoInertias.mdl")
    assert "sd.phi_rel" not in mod.STATES                                      # a dummy derivative
    x0 = dict(zip(mod.STATES, mod.initial_state()))
    assert x0["i1.phi"] == 0.0 and x0["i2.phi"] == pytest.approx(-1.0, rel=1e-15)
    t = np.linspace(0.0, 2.0, 201)
    res = mod.simulate(t, None, **TIGHT)
    phi1, phi2 = _two_inertias_exact(t)
    assert rel(res["i1.phi"], phi1) < 1e-7 and rel(res["i2.phi"], phi2) < 1e-7
    assert rel(res["sd.phi_rel"], phi2 - phi1) < 1e-7


LOTKA_VOLTERRA = """
    model {name} "Lotka-Volterra in steady state at t0 (Modelica by Example's quiescent model)"
      parameter Real alpha = 0.1;
      parameter Real beta = 0.02;
      parameter Real gamma = 0.4;
      parameter Real delta = 0.02;
      Real x{start};
      Real y{start};
    initial equation
      der(x) = 0;
      der(y) = 0;
    equation
      der(x) = x*(alpha - beta*y);
      der(y) = y*(delta*x - gamma);
    end {name};
"""


@pytest.mark.parametrize("name, start", [("Quiescent", ""), ("QuiescentFromTen", "(start = 10)")])
def test_a_steady_state_with_two_solutions_is_the_one_the_start_values_lead_to(folder, name, start):
    """Two steady states, (0, 0) and (gamma/delta, alpha/beta) = (20, 5): Newton from the start
    values (0, the default; or 10) finds (0, 0), resp. (20, 5), and so does rumoca. Solving the
    first equation for y (y = alpha/beta, dividing by x) would always give (20, 5)."""
    import rumoca

    text = LOTKA_VOLTERRA.format(name=name, start=start)
    mod = module(write(folder, name, text))
    ours = mod.simulate(np.linspace(0.0, 1.0, 3), None, **TIGHT)
    mo = folder / "mo"
    mo.mkdir(exist_ok=True)
    (mo / f"{name}.mo").write_text(text)
    theirs = rumoca.Session(roots=[str(mo)]).load(str(mo / f"{name}.mo"), model=name).simulate(
        t=1.0, dt=0.5, config=rumoca.SimConfig(rtol=1e-10, atol=1e-10)).to_dict()["data"]
    expected = (0.0, 0.0) if not start else (20.0, 5.0)
    for var, value in zip(("x", "y"), expected):
        assert np.allclose(theirs[var], value, atol=1e-9)
        assert np.allclose(ours[var], theirs[var], rtol=1e-9, atol=1e-9), (var, ours[var], theirs[var])


COMPLEX = """
    model ComplexInitialization "nonlinear initial equations (Modelica by Example)"
      parameter Real alpha = 0.1;
      parameter Real beta = 0.02;
      parameter Real gamma = 0.4;
      parameter Real delta = 0.02;
      Real x(start = 1);
      Real y(start = 1);
    initial equation
      der(x) = 2*y;
      x/2 + y^2 = 5;
    equation
      der(x) = x*(alpha - beta*y);
      der(y) = -y*(gamma - delta*x);
    end ComplexInitialization;
"""


def test_nonlinear_initial_equations_match_rumoca(folder):
    """x(alpha - beta y) = 2y and x/2 + y^2 = 5 from the start (1, 1), then the trajectory."""
    import rumoca

    mod = module(write(folder, "ComplexInitialization", COMPLEX))
    t = np.linspace(0.0, 1.0, 3)
    ours = mod.simulate(t, None, **TIGHT)
    mo = folder / "mo"
    mo.mkdir(exist_ok=True)
    (mo / "ComplexInitialization.mo").write_text(COMPLEX)
    theirs = rumoca.Session(roots=[str(mo)]).load(str(mo / "ComplexInitialization.mo"), model="ComplexInitialization") \
        .simulate(t=1.0, dt=0.5, config=rumoca.SimConfig(rtol=1e-10, atol=1e-10)).to_dict()["data"]
    x0, y0 = ours["x"][0], ours["y"][0]
    assert x0 * (0.1 - 0.02 * y0) == pytest.approx(2 * y0, rel=1e-10)
    assert x0 / 2 + y0**2 == pytest.approx(5.0, rel=1e-10)
    for var in ("x", "y"):
        assert rel(ours[var], theirs[var]) < 1e-6, (var, ours[var], theirs[var])
