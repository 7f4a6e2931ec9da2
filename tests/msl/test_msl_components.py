"""Models written as MSL users write them, from the shipped Modelica subset's electrical,
rotational, translational, thermal and block classes, each against an independent reference: the
analytic solution, or scipy's solve_ivp (tight tolerances, split at the sources' switching
instants) on the hand-flattened equations; to 1e-6 relative to each variable's magnitude."""
from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from mdlsim.compiler.pipeline import Options, generate, import_text

MODELS = Path(__file__).resolve().parent / "models"
RTOL = 1e-6
#: the integrator's tolerances for the runs compared with references
SOLVER_TOL = 1e-11


@functools.lru_cache(maxsize=None)
def _module(name: str):
    source, _ = generate(str(MODELS / f"{name}.mdl"), "forward", Options())
    return import_text(source, f"mdlsim_msl_{name}")


def simulate(name: str, t_end: float, n: int):
    mod = _module(name)
    t = np.linspace(0.0, t_end, n)
    return mod.simulate(t, np.zeros((len(mod.INPUTS), n)), rtol=SOLVER_TOL, atol=SOLVER_TOL)


def relative_error(ours, reference) -> float:
    ours, reference = np.asarray(ours, dtype=float), np.asarray(reference, dtype=float)
    return float(np.max(np.abs(ours - reference)) / max(np.max(np.abs(reference)), 1e-12))


def piecewise_ivp(rhs, x0, t, cuts):
    """solve_ivp of ``rhs`` from ``x0`` over the grid ``t``, restarted at each of ``cuts`` (the
    instants where the right-hand side jumps), with tight tolerances; the states on the grid."""
    bounds = [t[0]] + [c for c in cuts if t[0] < c < t[-1]] + [t[-1]]
    out = np.empty((len(x0), len(t)))
    x = np.asarray(x0, dtype=float)
    for a, b in zip(bounds[:-1], bounds[1:]):
        inside = (t >= a) & ((t < b) if b < t[-1] else (t <= b))
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-12, atol=1e-14, dense_output=True)
        if inside.any():                  # an interval between close cuts may hold no grid time
            out[:, inside] = sol.sol(t[inside])
        x = sol.y[:, -1]
    return out


def test_rc_circuit_with_a_sine_voltage():
    res = simulate("RCSine", 0.5, 51)

    def source(t):
        return 1 + (0 if t < 0.1 else 10*math.sin(2*math.pi*5*(t - 0.1)))

    v = piecewise_ivp(lambda t, x: [(source(t) - x[0])/(100*1e-3)], [0.0], res.t, [0.1])[0]
    vs = np.array([source(t) for t in res.t])
    assert relative_error(res["capacitor.v"], v) < RTOL
    assert relative_error(res["source.v"], vs) < RTOL
    assert relative_error(res["ammeter.i"], (vs - v)/100) < RTOL
    assert relative_error(res["resistor.LossPower"], (vs - v)**2/100) < RTOL
    assert relative_error(res["resistor.R_actual"], np.full_like(v, 100)) < 1e-12


def test_rl_circuit_with_a_step_voltage_closed_form():
    res = simulate("RLStep", 1.0, 50)             # the grid does not hit the step at 0.2 s
    t = res.t
    on = t >= 0.2
    i = np.where(on, 3*(1 - np.exp(-8*(t - 0.2))), 0.0)
    assert relative_error(res["L.i"], i) < RTOL
    assert relative_error(res["vL.v"], np.where(on, 12*np.exp(-8*(t - 0.2)), 0.0)) < RTOL
    assert relative_error(res["G.i"], np.where(on, 3.0, 0.0)) < RTOL
    assert relative_error(res["step.i"], -(i + np.where(on, 3.0, 0.0))) < RTOL


def test_rotational_inertias_spring_damper_gear_closed_form():
    """J1 on a spring (c) and a damper (d), a constant torque, and behind the gear (ratio r) J2 on
    a spring-damper (c2, d2): (J1 + J2/r^2) phi'' + (d + d2/r^2) phi' + (c + c2/r^2) phi = tau."""
    res = simulate("RotationalOscillator", 5.0, 101)
    J, d, c, tau = 2 + 0.5/4, 0.4 + 0.2/4, 8 + 3/4, 0.5
    phi_eq, x0 = tau/c, 1 - tau/c
    alpha = d/(2*J)
    wd = math.sqrt(c/J - alpha**2)
    t = res.t
    x = np.exp(-alpha*t)*(x0*np.cos(wd*t) + alpha*x0/wd*np.sin(wd*t))
    w = np.exp(-alpha*t)*(-(alpha**2/wd + wd)*x0*np.sin(wd*t))
    phi = phi_eq + x
    assert relative_error(res["J1.phi"], phi) < RTOL
    assert relative_error(res["J1.w"], w) < RTOL
    assert relative_error(res["J2.phi"], phi/2) < RTOL
    assert relative_error(res["J2.w"], w/2) < RTOL
    assert relative_error(res["torque.w"], w) < RTOL
    assert relative_error(res["spring.tau"], 8*(phi - 0)) < RTOL
    assert relative_error(res["damper.lossPower"], 0.4*w**2) < RTOL
    assert relative_error(res["springDamper.tau"], 3*(0 - phi/2) + 0.2*(0 - w/2)) < RTOL
    a = (tau - c*phi - d*w)/J
    assert relative_error(res["gear.flange_b.tau"], -2*res["gear.flange_a.tau"]) < 1e-9
    assert relative_error(res["J2.a"], a/2) < RTOL


def test_mass_spring_damper_with_a_sine_force():
    res = simulate("MassSpringDamper", 6.0, 121)

    def rhs(t, x):
        s, v = x
        return [v, (-8*(s - 0.1 - 0.1) - 0.4*v + 2*math.sin(2*math.pi*0.5*t))/2]

    s, v = piecewise_ivp(rhs, [0.5, 0.0], res.t, [])
    assert relative_error(res["mass.s"], s) < RTOL
    assert relative_error(res["mass.v"], v) < RTOL
    assert relative_error(res["spring.f"], 8*(s - 0.2)) < RTOL
    assert relative_error(res["damper.lossPower"], 0.4*v**2) < RTOL
    assert relative_error(res["force.f"], 2*np.sin(np.pi*res.t)) < RTOL


def test_two_heat_capacitors_with_conductors_and_heat_flows():
    res = simulate("TwoMasses", 6.0, 121)

    def ramp(t):
        return 0.0 if t < 1 else 1.5*(t - 1) if t < 3 else 3.0

    def rhs(t, x):
        t1, t2 = x
        return [(5 - 2*(t1 - t2))/10, (2*(t1 - t2) - (t2 - 293.15)/1 + ramp(t))/20]

    t1, t2 = piecewise_ivp(rhs, [350.0, 300.0], res.t, [1.0, 3.0])
    assert relative_error(res["C1.T"], t1) < RTOL
    assert relative_error(res["C2.T"], t2) < RTOL
    assert relative_error(res["G12.Q_flow"], 2*(t1 - t2)) < RTOL
    assert relative_error(res["R2a.Q_flow"], t2 - 293.15) < RTOL
    assert relative_error(res["C1.der_T"], (5 - 2*(t1 - t2))/10) < RTOL
    assert relative_error(res["T1.T"], t1) < RTOL
    assert relative_error(res["dT.T_rel"], t1 - t2) < RTOL
    assert relative_error(res["toAmbient.Q_flow"], t2 - 293.15) < RTOL


def _control_loop_reference(t):
    def setpoint(s):
        return 1 + (2.0 if s >= 0.5 else 0.0)

    def loop(s, x):                   # the PI's state, the plant's output
        xi, yp = x
        e = setpoint(s) - yp
        return [e/0.5, (3*2*(xi + e) - yp)/0.2]

    def limited(s):
        return min(max(3*math.sin(2*math.pi*2*s), -1.5), 1.5)

    def filt(s, x):                   # the second-order filter of the limited sine
        y, yd = x
        return [yd, 10*(10*(limited(s) - y) - 2*0.3*yd)]

    xi, yp = piecewise_ivp(loop, [0.25, 0.0], t, [0.5])
    crossings = sorted(k/2 + f for k in range(5) for f in (1/24, 5/24, 7/24, 11/24))
    y, yd = piecewise_ivp(filt, [0.0, 0.0], t, crossings)
    return xi, yp, y, yd


def test_a_block_diagram_of_sources_math_and_continuous_blocks():
    res = simulate("ControlLoop", 2.0, 81)
    t = res.t
    xi, yp, y, yd = _control_loop_reference(t)
    r = 1 + 2*(t >= 0.5)
    assert relative_error(res["controller.x"], xi) < RTOL
    assert relative_error(res["plant.y"], yp) < RTOL
    assert relative_error(res["controller.y"], 2*(xi + r - yp)) < RTOL
    assert relative_error(res["filter.y"], y) < RTOL
    assert relative_error(res["filter.yd"], yd) < RTOL
    # the approximate derivative, y(0) = 0 (InitialOutput): x = u(0) = 1, then the step of 2
    late = t >= 0.5
    assert relative_error(res["rate.y"], np.where(late, 10*np.exp(-(t - 0.5)/0.1), 0.0)) < RTOL
    assert relative_error(res["rate.x"], np.where(late, 3 - 2*np.exp(-(t - 0.5)/0.1), 1.0)) < RTOL
    assert relative_error(res["integral.y"], 1 + 2*0.7*t) < RTOL
    cosine = 0.5*np.cos(2*np.pi*t + 0.3)
    exp_sine = 2*np.exp(-0.8*t)*np.sin(2*np.pi*1.5*t)
    sine = 3*np.sin(4*np.pi*t)
    add3 = 0.7 - 2*cosine + 0.5*exp_sine
    assert relative_error(res["add3.y"], add3) < RTOL
    assert relative_error(res["product.y"], cosine*exp_sine) < RTOL
    assert relative_error(res["division.y"], exp_sine/r) < RTOL
    assert relative_error(res["add.y"], 4*add3 - 0.7) < RTOL
    assert relative_error(res["sum.y"], 0.7 + 2*cosine + 3*sine) < RTOL
    assert relative_error(res["limiter.y"], np.clip(sine, -1.5, 1.5)) < RTOL


def test_a_dc_motor_with_an_emf_sensors_and_a_load_torque():
    """L i' = V(t) - R i - k w, J w' = k i - d w + tau(t); the shaft torque k i, the speed w."""
    res = simulate("DCMotor", 0.6, 61)

    def rhs(t, x):
        i, w = x
        v = 12.0 if t >= 0.1 else 0.0
        return [(v - 0.5*i - 0.05*w)/0.01, (0.05*i - 1e-4*w - 0.01*math.sin(10*t))/1e-3]

    i, w = piecewise_ivp(rhs, [0.0, 0.0], res.t, [0.1])
    assert relative_error(res["La.i"], i) < RTOL
    assert relative_error(res["rotor.w"], w) < RTOL
    assert relative_error(res["speed.w"], w) < RTOL
    assert relative_error(res["shaftTorque.tau"], 0.05*i) < RTOL
    assert relative_error(res["emf.v"], 0.05*w) < RTOL
    assert relative_error(res["emf.tauElectrical"], 0.05*i) < RTOL


def test_a_sliding_mass_with_a_constant_force_and_sensors():
    """m s'' = -(c (s - L/2 - s_rel0) + d s') + f, the sensors at the flanges."""
    res = simulate("SlidingMass", 3.0, 61)

    def rhs(t, x):
        s, v = x
        return [v, (-(20*(s - 0.1 - 0.3) + 1.5*v) - 2)/0.8]

    s, v = piecewise_ivp(rhs, [0.4, 1.0], res.t, [])
    assert relative_error(res["mass.s"], s) < RTOL
    assert relative_error(res["mass.v"], v) < RTOL
    assert relative_error(res["position.s"], s + 0.1) < RTOL
    assert relative_error(res["speed.v"], v) < RTOL
    assert relative_error(res["forceSensor.f"], -(20*(s - 0.4) + 1.5*v)) < RTOL
    assert relative_error(res["push.v"], v) < RTOL


def _pulse(s: float) -> float:
    k = math.floor((s - 0.2)/0.5)
    return 0.5 + (2.0 if s >= 0.2 and k < 3 and s < 0.2 + 0.5*k + 0.15 else 0.0)


def _trapezoid(s: float) -> float:
    d = s - 0.1 - 0.6*math.floor((s - 0.1)/0.6)
    if s < 0.1 or d >= 0.45:
        return 0.0
    return 3*d/0.1 if d < 0.1 else 3.0 if d < 0.3 else 3*(0.45 - d)/0.15


def test_pulse_and_trapezoid_sources_and_their_integrals():
    """The MSL's Pulse (nperiod = 3, then the offset) and Trapezoid, on a grid that misses their
    edges (a grid time at an event holds the value before it), and their integrals."""
    from scipy.integrate import quad
    res = simulate("PulseTrapezoid", 3.0, 257)
    t = res.t
    assert relative_error(res["pulse.y"], [_pulse(s) for s in t]) < RTOL
    assert relative_error(res["trapezoid.y"], [_trapezoid(s) for s in t]) < RTOL
    edges_p = [0.2 + 0.5*k + d for k in range(6) for d in (0, 0.15)]
    edges_t = [0.1 + 0.6*k + d for k in range(5) for d in (0, 0.1, 0.3, 0.45)]
    ip = [quad(_pulse, 0, s, points=[e for e in edges_p if e < s] or None, limit=200)[0] for s in t]
    it = [quad(_trapezoid, 0, s, points=[e for e in edges_t if e < s] or None, limit=200)[0] for s in t]
    assert relative_error(res["pulseIntegral.y"], ip) < RTOL
    assert relative_error(res["trapezoidIntegral.y"], it) < RTOL


def _limpid(with_d: bool):
    """The LimPID (k = 2, Ti = 0.4, Td = 0.05, Nd = 10, Ni = 0.9, wp = 1, wd = 0, |y| <= 1.5) on
    a first-order plant (T = 0.3): the integrator with its anti-windup term, the derivative's
    state, the plant."""
    k, ti, td, ni, y_max = 2, 0.4, 0.05, 0.9, 1.5
    t_d = td/10

    def rhs(s, x):
        integral, xd, yp = x
        ref = 1.0 if s >= 0.1 else 0.0
        derivative = (td/t_d)*(-yp - xd) if with_d else 0.0
        v = k*((ref - yp) + derivative + integral)
        y = min(max(v, -y_max), y_max)
        return [(ref - yp + (y - v)/(k*ni))/ti, (-yp - xd)/t_d if with_d else 0.0, (y - yp)/0.3]
    return rhs


def test_limited_pid_and_pi_controllers_with_anti_windup():
    res = simulate("LimitedPID", 3.0, 301)
    assert np.max(np.abs(res["pid.y"])) == pytest.approx(1.5, rel=1e-9)       # the limit is reached
    for name, plant, with_d in (("pid", "plant", True), ("pi", "plant2", False)):
        integral, xd, yp = piecewise_ivp(_limpid(with_d), [0.0, 0.0, 0.0], res.t, [0.1])
        assert relative_error(res[f"{name}.I.y"], integral) < RTOL, name
        assert relative_error(res[f"{plant}.y"], yp) < RTOL, name
        if with_d:
            assert relative_error(res[f"{name}.D.x"], xd) < RTOL


def test_transfer_functions_against_their_step_responses():
    """(2s + 1)/(s^2 + 3s + 2) = 1/(s + 1) + 1/(s + 2) from rest: y = 1/2 + e^-t - 3/2 e^-2t;
    3/(0.5 s + 1) on a step at 0.5 s from steady state; (s^2 + 2s + 5)/(s^2 + 4s + 3) from
    y(0) = 1 (InitialOutput) = 5/3 - 2 e^-t + 4/3 e^-3t; the gain 4/2."""
    res = simulate("TransferFunctions", 4.0, 257)
    t = res.t
    late = t >= 0.5
    assert relative_error(res["tf.y"], 0.5 + np.exp(-t) - 1.5*np.exp(-2*t)) < RTOL
    assert relative_error(res["lag.y"], np.where(late, 3*(1 - np.exp(-(t - 0.5)/0.5)), 0.0)) < RTOL
    assert relative_error(res["lead.y"], 5/3 - 2*np.exp(-t) + 4/3*np.exp(-3*t)) < RTOL
    assert relative_error(res["gain.y"], np.where(late, 2.0, 0.0)) < RTOL
    # x: the states of the controller canonical form, x2' = x1, x1' = u - 3 x1 - 2 x2 (a = {1, 3, 2})
    assert relative_error(res["tf.x[2]"], 0.5 - np.exp(-t) + 0.5*np.exp(-2*t)) < RTOL


def test_the_inverse_of_a_model_of_msl_components():
    """y = FirstOrder(T = 0.2) of the capacitor voltage v of an RC (R C = 0.1) fed by u: for
    y = 1 - cos(pi t), v = 0.2 y' + y and u = 0.1 v' + v (relative degree 2)."""
    source, _ = generate(str(MODELS / "InverseRC.mdl"), "inverse", Options())
    inverse = import_text(source, "mdlsim_msl_inverse_rc")
    t = np.linspace(0.0, 2.0, 201)
    w = math.pi
    res = inverse.simulate(t, {"y": np.vstack([1 - np.cos(w*t), w*np.sin(w*t), w*w*np.cos(w*t)])})
    v = 0.2*w*np.sin(w*t) + 1 - np.cos(w*t)
    dv = 0.2*w*w*np.cos(w*t) + w*np.sin(w*t)
    assert relative_error(res["u"], 0.1*dv + v) < 1e-12
    assert relative_error(res["C.v"], v) < 1e-12


#: HeatedResistor.mdl: V, R at T_ref, T_ref, alpha, the fixed T without the heat port, C, the mass's C, T(0), G, T_amb
HR = dict(V=10, R=2, T_ref=300, alpha=0.01, T=320, C=0.5, C_th=3, T0=310, G=0.4, T_amb=300)


def test_a_resistor_with_its_conditional_heat_port_on():
    """MSL 4.0's Resistor(useHeatPort = true): the loss power heats the mass through heatPort,
    R_actual follows the mass's temperature; against scipy on the hand-flattened equations."""
    res = simulate("HeatedResistor", 2.0, 101)

    def rhs(_, y):
        r = HR["R"] * (1 + HR["alpha"] * (y[1] - HR["T_ref"]))
        i = (HR["V"] - y[0]) / r
        return [i / HR["C"], (i * i * r - HR["G"] * (y[1] - HR["T_amb"])) / HR["C_th"]]

    v, temp = piecewise_ivp(rhs, [0.0, HR["T0"]], res.t, [])
    r = HR["R"] * (1 + HR["alpha"] * (temp - HR["T_ref"]))
    assert relative_error(res["capacitor.v"], v) < RTOL
    assert relative_error(res["mass.T"], temp) < RTOL
    assert relative_error(res["resistor.heatPort.T"], temp) < RTOL
    assert relative_error(res["resistor.LossPower"], (HR["V"] - v) ** 2 / r) < RTOL
    assert relative_error(res["resistor.heatPort.Q_flow"], -(HR["V"] - v) ** 2 / r) < RTOL


def test_a_resistor_with_its_conditional_heat_port_off():
    """The same circuit, useHeatPort = false: the heat port and its connect() are removed, the
    resistor at its fixed T; the mass only cools; closed forms."""
    res = simulate("UnheatedResistor", 2.0, 101)
    t = res.t
    r = HR["R"] * (1 + HR["alpha"] * (HR["T"] - HR["T_ref"]))
    assert relative_error(res["capacitor.v"], HR["V"] * (1 - np.exp(-t / (r * HR["C"])))) < RTOL
    assert relative_error(res["mass.T"], HR["T_amb"] + (HR["T0"] - HR["T_amb"]) * np.exp(-HR["G"] * t / HR["C_th"])) \
        < RTOL
    assert relative_error(res["resistor.T_heatPort"], np.full_like(t, HR["T"])) < 1e-12
    assert "resistor.T_heatPort" in res.variables
    assert not any(name.startswith("resistor.heatPort") for name in res.variables)


def test_rotational_support_flanges_on():
    """MSL's useSupport = true: a ConstantTorque (2 N.m) between a shaft (J = 1) and a free housing
    (J = 4) turns them opposite ways; an IdealGear (ratio 2) whose support is connected to a Fixed
    passes the reaction torque -flange_a.tau - flange_b.tau to it. Closed forms (all accelerations
    constant, from rest)."""
    res = simulate("SupportedTorque", 1.0, 11)
    t = res.t
    a_a = 1 / (1 + 2 / 2**2)                    # drive 1 N.m on A (J = 1) through the gear to B (J = 2)
    assert relative_error(res["shaft.w"], 2 * t) < RTOL
    assert relative_error(res["housing.w"], -2 * t / 4) < RTOL
    assert relative_error(res["torque.w"], 2 * t * (1 + 1 / 4)) < RTOL        # relative to the support
    assert relative_error(res["A.w"], a_a * t) < RTOL
    assert relative_error(res["B.w"], a_a * t / 2) < RTOL
    tau_a = 2 * (a_a / 2) / 2                   # gear.flange_a.tau = J_B a_B / ratio
    assert relative_error(res["gear.support.tau"], np.full_like(t, -tau_a + 2 * tau_a)) < RTOL
    assert relative_error(res["fixed.flange.tau"], np.full_like(t, tau_a - 2 * tau_a)) < RTOL


def test_rotational_support_flanges_off():
    """useSupport = false: the supports and their connect() equations are removed, the supports fixed."""
    res = simulate("UnsupportedTorque", 1.0, 11)
    t = res.t
    assert relative_error(res["shaft.w"], 2 * t) < RTOL
    assert relative_error(res["torque.w"], 2 * t) < RTOL
    assert np.max(np.abs(res["housing.w"])) == 0 and np.max(np.abs(res["fixed.flange.tau"])) == 0
    assert relative_error(res["A.w"], t / (1 + 2 / 2**2)) < RTOL
    assert "gear.phi_support" in res.variables and not any(".support." in name for name in res.variables)


def test_a_translational_support_flange_on_and_off():
    """ConstantForce (3 N) with useSupport = true between a mass (1 kg) and a free housing (2 kg):
    they slide apart, s = 1.5 t^2 and -0.75 t^2, the force's s relative to the support; off: the
    housing's connect() is removed, it stays at rest. Closed forms."""
    on, off = simulate("SupportedForce", 1.0, 11), simulate("UnsupportedForce", 1.0, 11)
    t = on.t
    assert relative_error(on["mass.s"], 1.5 * t**2) < RTOL
    assert relative_error(on["housing.s"], -0.75 * t**2) < RTOL
    assert relative_error(on["force.s"], 2.25 * t**2) < RTOL
    assert relative_error(on["force.support.f"], np.full_like(t, 3.0)) < RTOL
    assert relative_error(off["mass.s"], 1.5 * t**2) < RTOL and relative_error(off["force.s"], 1.5 * t**2) < RTOL
    assert np.max(np.abs(off["housing.s"])) == 0
    assert "force.s_support" in off.variables and not any(".support." in name for name in off.variables)
