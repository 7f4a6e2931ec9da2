"""Index reduction (Pantelides + dummy derivatives) on models without components (issue 3)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from .helpers import analyse_file, module, write

TIGHT = dict(rtol=1e-10, atol=1e-12)

GEAR = """
    model RigidGear "two inertias and a rigid gear w1 = i w2: index 2, one state"
      parameter Real J1(unit="kg.m2") = 0.2 "input inertia";
      parameter Real J2(unit="kg.m2") = 3 "output inertia";
      parameter Real i = 4 "gear ratio";
      parameter Real d(unit="N.m.s/rad") = 0.5 "viscous loss at the output";
      input Real T(unit="N.m", start=1) "input torque";
      output Real w2(unit="rad/s", start=1) "output speed";
      Real w1(unit="rad/s") "input speed";
      Real Tg(unit="N.m") "torque on the gear";
    equation
      J1*der(w1) = T - Tg;
      J2*der(w2) = i*Tg - d*w2;
      w1 = i*w2;
    end RigidGear;
"""


def test_rigid_gear_reduces_to_one_state(tmp_path):
    path = write(tmp_path, "RigidGear", GEAR)
    compiled = analyse_file(path)
    ss = compiled.statespace
    assert ss.states == ("w2",)
    assert ss.reduction.index == 2
    assert ss.reduction.dummy_derivatives == ("w1",)
    assert any("w1 = i*w2" in d for d in ss.reduction.differentiated)
    # the reduced right-hand side is (i T - d w2) / (J2 + i^2 J1)
    mod = module(path)
    rng = np.random.default_rng(5)
    w2, T = rng.uniform(-5, 5, 20), rng.uniform(-5, 5, 20)
    np.testing.assert_allclose(mod.rhs(0.0, w2[None], T[None])[0], (4 * T - 0.5 * w2) / (3 + 16 * 0.2), rtol=1e-13)


def test_rigid_gear_against_closed_form(tmp_path):
    mod = module(write(tmp_path, "RigidGear", GEAR))
    t = np.linspace(0.0, 20.0, 81)
    res = mod.simulate(t, np.full((1, t.size), 1.0), p={"J1": 0.5}, **TIGHT)
    J = 3 + 16 * 0.5
    w_end = 4 * 1.0 / 0.5
    exact = w_end + (1.0 - w_end) * np.exp(-0.5 * t / J)
    assert np.max(np.abs(res["w2"] - exact) / exact) < 1e-8
    assert np.max(np.abs(res["w1"] - 4 * exact) / (4 * exact)) < 1e-8
    # the torque in the gear: T - J1 w1' with w1' = i w2'
    dw2 = (1.0 - w_end) * np.exp(-0.5 * t / J) * (-0.5 / J)
    assert np.max(np.abs(res["Tg"] - (1.0 - 0.5 * 4 * dw2))) < 1e-8


PENDULUM = """
    model Pendulum "the pendulum in Cartesian coordinates: index 3"
      parameter Real m(unit="kg") = 1;
      parameter Real L(unit="m") = 1;
      parameter Real g(unit="m/s2") = 9.81;
      input Real F(unit="N", start=0) "horizontal force on the bob";
      output Real x(unit="m", start=0.6);
      Real y(unit="m", start=-0.8);
      Real vx(unit="m/s", start=0);
      Real vy(unit="m/s", start=0);
      Real lam(unit="N/m") "rod force per length";
    equation
      der(x) = vx;
      der(y) = vy;
      m*der(vx) = -lam*x + F;
      m*der(vy) = -lam*y - m*g;
      x^2 + y^2 = L^2;
    end Pendulum;
"""


def test_cartesian_pendulum_index_3(tmp_path):
    path = write(tmp_path, "Pendulum", PENDULUM)
    ss = analyse_file(path).statespace
    assert ss.reduction.index == 3
    # y and vy become dummy derivatives where the rod hangs down (|y| > |x|): states x, vx
    assert ss.states == ("x", "vx")
    assert set(ss.reduction.dummy_derivatives) == {"y", "vy"}
    mod = module(path)
    t = np.linspace(0.0, 2.0, 41)
    res = mod.simulate(t, np.zeros((1, t.size)), **TIGHT)
    # reference: theta'' = -(g/L) sin(theta), x = L sin(theta), y = -L cos(theta), by a second method
    th0 = np.arctan2(0.6, 0.8)
    ref = solve_ivp(lambda s, z: [z[1], -9.81 * np.sin(z[0])], (0.0, 2.0), [th0, 0.0], t_eval=t,
                    method="DOP853", rtol=1e-12, atol=1e-13)
    th, om = ref.y
    assert np.max(np.abs(res["x"] - np.sin(th))) < 1e-8
    assert np.max(np.abs(res["vx"] - np.cos(th) * om)) < 1e-8
    assert np.max(np.abs(res["vy"] - np.sin(th) * om)) < 1e-8
    # the rod force: m (g cos(theta) + L theta'^2)
    assert np.max(np.abs(res["lam"] - (9.81 * np.cos(th) + om ** 2))) / 9.81 < 1e-8


def test_constraint_on_an_input_is_reported(tmp_path):
    """x = u forces der(x) = der(u): index reduction would need the input's derivative."""
    path = write(tmp_path, "InputConstraint", """
        model InputConstraint
          parameter Real a = 1;
          input Real u(start=0);
          output Real x(start=0);
          Real z;
        equation
          der(x) = -a*x + z;
          x = 2*u;
        end InputConstraint;
    """)
    from mdlsim.dsl.diagnostics import MdlError
    with pytest.raises(MdlError, match=r"time derivative of the input\(s\) u"):
        analyse_file(path)
