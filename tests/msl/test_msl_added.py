"""The classes the published models of the corpus needed: Blocks.Continuous.PID (its four
initializations), Thermal.HeatTransfer.Celsius (sources, sensor, converters), the translational and
rotational Sources.Accelerate, and the MSL 3's Electrical.Analog.Basic.HeatingResistor. Each in a
small model written as MSL users write them, or in the MSL's own example as published, against the
closed form or scipy's solve_ivp on the hand-flattened equations, to 1e-6 relative."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from .test_msl_components import RTOL, piecewise_ivp, relative_error, simulate
from .test_msl_examples import _run

EXAMPLES = Path(__file__).resolve().parent / "examples/Modelica"
ZERO_C = 273.15


def _pid(k, ti, td, nd, u):
    """The PID's integrator and derivative states: xi' = u/Ti, xd' = (u - xd)/(Td/Nd); and its
    output k (u + xi + Nd (u - xd))."""
    t_d = td/nd

    def rhs(t, x):
        return [u(t)/ti, (u(t) - x[1])/t_d]

    def output(t, xi, xd):
        return k*(u(t) + xi + (td/t_d)*(u(t) - xd))
    return rhs, output


def test_pid_in_a_loop_and_its_initializations():
    res = simulate("PIDControllers", 1.5, 151)
    t = res.t

    def loop(s, x):               # the PID's states (InitialState: xi_start, xd_start), the plant's
        xi, xd, yp = x
        e = 0.5 + (1.0 if s >= 0.2 else 0.0) - yp
        y = 2*(e + xi + 10*(e - xd))
        return [e/0.5, (e - xd)/0.01, (y - yp)/0.3]

    xi, xd, yp = piecewise_ivp(loop, [0.3, 0.2, 0.0], t, [0.2])
    assert relative_error(res["PID.I.y"], xi) < RTOL
    assert relative_error(res["PID.D.x"], xd) < RTOL
    assert relative_error(res["plant.y"], yp) < RTOL
    e = 0.5 + (t >= 0.2) - yp
    assert relative_error(res["PID.y"], 2*(e + xi + 10*(e - xd))) < RTOL

    def sine(s):
        return 0.5 + np.sin(np.pi*s)
    # InitialOutput: y(0) = y_start = 1.6, the derivative at steady state (xd(0) = u(0) = 0.5), so
    # xi(0) = 1.6/2 - 0.5; NoInit: the start values xi_start = -1, xd_start = 0.4
    for name, (k, ti, td, nd), x0 in (("outputPID", (2, 0.4, 0.05, 5), [0.3, 0.5]),
                                      ("freePID", (0.5, 2, 0.2, 10), [-1.0, 0.4])):
        rhs, output = _pid(k, ti, td, nd, sine)
        xi, xd = piecewise_ivp(rhs, x0, t, [])
        assert relative_error(res[f"{name}.I.y"], x0[0] + (0.5*t + (1 - np.cos(np.pi*t))/np.pi)/ti) < RTOL, name
        assert relative_error(res[f"{name}.D.x"], xd) < RTOL, name
        assert relative_error(res[f"{name}.y"], output(t, xi, xd)) < RTOL, name
    assert res["outputPID.y"][0] == pytest.approx(1.6, rel=1e-9)


def test_celsius_sources_sensor_and_converters():
    res = simulate("CelsiusParts", 4.0, 161)
    t = res.t
    hot = ZERO_C + 20 + 60*np.exp(-4*t/20)

    def bath(s):
        return ZERO_C + 10 + (0.0 if s < 0.5 else 15*(s - 0.5) if s < 2.5 else 30.0)

    cold = piecewise_ivp(lambda s, x: [6*(bath(s) - x[0])/12], [ZERO_C + 10], t, [0.5, 2.5])[0]
    assert relative_error(res["hot.T"], hot) < RTOL
    assert relative_error(res["thermometer.T"], hot - ZERO_C) < RTOL
    assert relative_error(res["toKelvin.Kelvin"], hot) < RTOL
    assert relative_error(res["room.port.Q_flow"], 4*(hot - ZERO_C - 20)) < RTOL
    assert relative_error(res["cold.T"], cold) < RTOL
    assert relative_error(res["bath.port.T"], [bath(s) for s in t]) < RTOL
    assert relative_error(res["fromKelvin.Celsius"], cold - ZERO_C) < RTOL
    assert np.max(np.abs(res["thermometer.port.Q_flow"])) == 0


def test_accelerate_sources_translational_and_rotational():
    """a = 2 sin(pi t) moves the mass: v = 2/pi (1 - cos pi t), s = 2/pi (t - sin(pi t)/pi); the
    rotational one (1.5 rad/s2) between a rotor (J = 2) and a free housing (J = 6): 1.125 and
    -0.375 rad/s2."""
    res = simulate("Accelerations", 2.0, 101)
    t = res.t
    w = math.pi
    s = 2/w*(t - np.sin(w*t)/w)
    assert relative_error(res["push.s"], s) < RTOL
    assert relative_error(res["push.v"], 2/w*(1 - np.cos(w*t))) < RTOL
    assert relative_error(res["mass.s"], s + 0.2) < RTOL
    assert relative_error(res["mass.v"], 2/w*(1 - np.cos(w*t))) < RTOL
    assert relative_error(res["push.flange.f"], -3*2*np.sin(w*t)) < RTOL
    assert relative_error(res["spin.phi"], 0.75*t**2) < RTOL
    assert relative_error(res["rotor.w"], 1.125*t) < RTOL
    assert relative_error(res["housing.w"], -0.375*t) < RTOL
    assert relative_error(res["spin.support.tau"], np.full_like(t, 2*1.125)) < RTOL


def test_the_msl_accelerate_example():
    res = _run(EXAMPLES / "Mechanics/Translational/Examples/Accelerate.mdl")
    t = res.t
    assert relative_error(res["mass.s"], 0.5*t**2 + 0.5) < RTOL
    assert relative_error(res["mass.v"], t) < RTOL
    assert relative_error(res["accelerate.flange.f"], np.full_like(t, -1.0)) < RTOL


def test_the_msl3_heating_resistor_example():
    """No states: the resistor's temperature rise d above 20 degC solves 50 d = v^2/R, R = 100 (1 +
    1e-3 d), that is 5 d^2 + 5000 d - v^2 = 0, at each instant of v = 220 sin(2 pi t)."""
    res = _run(EXAMPLES / "Electrical/Analog/Examples/HeatingResistor.mdl")
    t = res.t
    v = 220*np.sin(2*np.pi*t)
    d = (-5000 + np.sqrt(5000**2 + 20*v**2))/10
    r = 100*(1 + 1e-3*d)
    assert relative_error(res["heatingResistor.T_heatPort"], 293.15 + d) < RTOL
    assert relative_error(res["heatingResistor.R"], r) < RTOL
    assert relative_error(res["heatingResistor.i"], v/r) < RTOL
    assert relative_error(res["heatingResistor.LossPower"], v**2/r) < RTOL
    assert relative_error(res["thermalConductor.Q_flow"], 50*d) < RTOL
