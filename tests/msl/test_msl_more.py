"""Classes the MSL's own examples use that the subset lacked: the electrical VariableResistor,
PowerSensor, PulseVoltage and TrapezoidVoltage; the rotational and translational Speed and Position
sources (filtered and exact) and MultiSensors, the translational Rod and AccSensor; the thermal
BodyRadiation and ThermalCollector. Each in a small model written as MSL users write them, against the closed form or
scipy's solve_ivp on the hand-flattened equations, to 1e-6 relative."""
from __future__ import annotations

import math

import numpy as np
from scipy.constants import Stefan_Boltzmann

from .test_msl_components import RTOL, piecewise_ivp, relative_error, simulate

#: the MSL's Bessel filter of Position: a = ((ref - x) w_c - AF v) w_c/BF
AF, BF = 1.3617, 0.6180


def _trapezoid(t):
    d = t - math.floor(t)
    return 100*d if d < 0.1 else 10.0 if d < 0.4 else 100*(0.5 - d) if d < 0.5 else 0.0


def _pulse(t):
    return 5.0 if t >= 0.1 and (t - 0.1) - 0.4*math.floor((t - 0.1)/0.4) < 0.12 else 0.0


def test_variable_resistor_power_sensor_pulse_and_trapezoid_voltages():
    res = simulate("VariableCircuit", 1.6, 150)        # the grid misses the sources' edges
    t = res.t

    def resistance(s):
        return 2 + 3*min(s, 1.0)

    def rhs(s, x):
        return [(_trapezoid(s) - x[0])/resistance(s)/0.1, (_pulse(s) - 2*x[1])/0.5]

    cuts = sorted([0.1, 0.4, 0.5, 1.0, 1.1, 1.4, 1.5] + [0.1 + 0.4*k + d for k in range(4) for d in (0, 0.12)])
    v, i = piecewise_ivp(rhs, [0.0, 0.0], t, cuts)
    vs = np.array([_trapezoid(s) for s in t])
    r = np.array([resistance(s) for s in t])
    assert relative_error(res["capacitor.v"], v) < RTOL
    assert relative_error(res["trapezoid.v"], vs) < RTOL
    assert relative_error(res["resistor.R_actual"], r) < RTOL
    assert relative_error(res["power.power"], (vs - v)**2/r) < RTOL
    assert relative_error(res["resistor.LossPower"], (vs - v)**2/r) < RTOL
    assert relative_error(res["L.i"], i) < RTOL
    assert relative_error(res["pulse.v"], [_pulse(s) for s in t]) < RTOL


def _filtered_position(ref, w_c, x0, t):
    def rhs(s, x):
        return [x[1], ((ref(s) - x[0])*w_c - AF*x[1])*(w_c/BF)]
    return piecewise_ivp(rhs, [x0, 0.0], t, [])


def test_speed_and_position_sources_filtered_and_exact():
    res = simulate("MotionSources", 1.5, 150)
    t = res.t

    def speed_ref(s):
        return 1 + (0.0 if s < 0.2 else 8*(s - 0.2) if s < 0.7 else 4.0)

    w_c = 2*math.pi*5
    phi, w = piecewise_ivp(lambda s, x: [x[1], (speed_ref(s) - x[1])*w_c], [0.0, 1.0], t, [0.2, 0.7])
    assert relative_error(res["wheel.phi"], phi) < RTOL
    assert relative_error(res["wheel.w"], w) < RTOL
    assert relative_error(res["speed.a"], [(speed_ref(s) - x)*w_c for s, x in zip(t, w)]) < RTOL

    phi, w = _filtered_position(lambda s: 0.5*math.sin(2*math.pi*s), 2*math.pi*3, 0.0, t)
    assert relative_error(res["arm.phi"], phi) < RTOL
    assert relative_error(res["arm.w"], w) < RTOL
    # exact: the angle is the reference, the inertia's speed and acceleration its derivatives
    assert relative_error(res["arm2.phi"], 0.5*np.sin(2*np.pi*t)) < RTOL
    assert relative_error(res["arm2.w"], np.pi*np.cos(2*np.pi*t)) < RTOL
    assert relative_error(res["exactPosition.flange.tau"], 0.5*2*np.pi**2*np.sin(2*np.pi*t)) < RTOL

    s, v = _filtered_position(lambda x: 0.1 + 0.2*math.sin(math.pi*x), 2*math.pi*2, 0.1, t)
    assert relative_error(res["slide.s"], s) < RTOL
    assert relative_error(res["carriage.s"], s + 0.5 + 0.1) < RTOL
    assert relative_error(res["carriage.v"], v) < RTOL
    a = ((0.1 + 0.2*np.sin(np.pi*t) - s)*4*np.pi - AF*v)*(4*np.pi/BF)
    assert relative_error(res["acc.a"], a) < RTOL
    assert relative_error(res["rod.flange_a.f"], 2*a) < RTOL        # it pushes the carriage (m = 2)
    # exact speed: v = the ramp 2 t (1 s), so the cart's position t^2, then 1 + 2 (t - 1)
    assert relative_error(res["cart.s"], np.where(t < 1, t**2, 1 + 2*(t - 1))) < RTOL
    assert relative_error(res["cart.v"], np.minimum(2*t, 2.0)) < RTOL
    assert relative_error(res["cart.a"], np.where(t < 1, 2.0, 0.0)) < RTOL


def test_body_radiation_and_a_thermal_collector():
    res = simulate("RadiationCollector", 20.0, 101)
    t = res.t
    body = piecewise_ivp(lambda s, x: [-0.2*Stefan_Boltzmann*(x[0]**4 - 300.0**4)/50], [600.0], t, [])[0]
    assert relative_error(res["body.T"], body) < RTOL
    assert relative_error(res["radiation.Q_flow"], 0.2*Stefan_Boltzmann*(body**4 - 300.0**4)) < RTOL

    def collected(ta, tb):
        return (2*ta + 3*tb + 4*290)/9

    def rhs(s, x):
        tc = collected(*x)
        return [-2*(x[0] - tc)/10, -3*(x[1] - tc)/20]

    ta, tb = piecewise_ivp(rhs, [350.0, 320.0], t, [])
    tc = collected(ta, tb)
    assert relative_error(res["a.T"], ta) < RTOL
    assert relative_error(res["b.T"], tb) < RTOL
    assert relative_error(res["collector.port_b.T"], tc) < RTOL
    assert relative_error(res["collector.port_a[2].Q_flow"], 3*(tb - tc)) < RTOL
    assert relative_error(res["toAmbient.Q_flow"], 4*(tc - 290)) < RTOL


def test_rotational_and_translational_multi_sensors():
    """3 sin(pi t) on an inertia (J = 1.5, w(0) = 0.2): w = 0.2 + 3/(1.5 pi) (1 - cos pi t); the
    power tau w. 2 sin(2 pi t) on a mass (0.5 kg) against a damper (0.8): solve_ivp."""
    res = simulate("MultiSensors", 2.0, 101)
    t = res.t
    w = 0.2 + 3/(1.5*np.pi)*(1 - np.cos(np.pi*t))
    tau = 3*np.sin(np.pi*t)
    assert relative_error(res["shaftSensor.w"], w) < RTOL
    assert relative_error(res["shaftSensor.tau"], tau) < RTOL
    assert relative_error(res["shaftSensor.power"], tau*w) < RTOL
    s, v = piecewise_ivp(lambda x, y: [y[1], (2*math.sin(2*math.pi*x) + 0.8*(0 - y[1]))/0.5], [0.0, 0.0], t, [])
    force = 2*np.sin(2*np.pi*t)
    assert relative_error(res["rodSensor.v"], v) < RTOL
    assert relative_error(res["mass.s"], s) < RTOL
    assert relative_error(res["rodSensor.f"], force) < RTOL
    assert relative_error(res["rodSensor.power"], force*v) < RTOL
