"""Library components against closed-form solutions, through the generated forward `simulate`."""
from __future__ import annotations

import numpy as np

from .helpers import compiled, forward, mdl_file


def test_inertia_on_a_spring_damper_is_a_damped_oscillator():
    # J theta'' + c theta' + k theta = T, theta = spring torsion, w = theta'
    mod = forward(mdl_file("DampedRotor"))
    assert mod.STATES == ("w", "theta")
    J, k, c = (mod.PARAMETERS[n] for n in ("J", "k", "c"))
    T0, w0, th0 = 1.6, 2.0, 0.1
    t = np.linspace(0.0, 5.0, 201)
    r = mod.simulate(t, np.full((1, t.size), T0), rtol=1e-11, atol=1e-12)
    a = c / (2 * J)
    wd = np.sqrt(k / J - a * a)
    e0 = th0 - T0 / k
    theta = T0 / k + np.exp(-a * t) * (e0 * np.cos(wd * t) + (w0 + a * e0) / wd * np.sin(wd * t))
    w = np.exp(-a * t) * (w0 * np.cos(wd * t) - (a * w0 + (wd**2 + a**2) * e0) / wd * np.sin(wd * t))
    assert np.max(np.abs(r.x[1] - theta)) < 1e-8
    assert np.max(np.abs(r.x[0] - w)) < 1e-8


def test_vehicle_coast_down_follows_the_tangent_law():
    # m v' = -a v^2 - b for v > 0: v = sqrt(b/a) tan(atan(v0 sqrt(a/b)) - sqrt(a b) t/m)
    mod = forward(mdl_file("CoastDown"))
    p = mod.PARAMETERS
    m = p["m"]
    a = 0.5 * p["chassis.rho"] * p["chassis.c_d"] * p["chassis.A"]
    b = m * p["chassis.g"] * p["chassis.c_r"]
    t = np.linspace(0.0, 60.0, 121)
    r = mod.simulate(t, np.zeros((1, t.size)), rtol=1e-11, atol=1e-12)
    v = np.sqrt(b / a) * np.tan(np.arctan(30.0 * np.sqrt(a / b)) - np.sqrt(a * b) * t / m)
    assert v[-1] > 10.0
    assert np.max(np.abs(r.x[0] - v)) < 1e-8


def test_rigid_driveline_is_index_two_with_the_reflected_inertia():
    # torque -> inertia J -> ideal gear (i, eta) -> wheel r -> mass m, no road load:
    # (m + J i^2 eta/r^2) v' = T i eta/r
    c = compiled(mdl_file("RigidDriveline"))
    assert c.statespace.states == ("v",)
    assert c.structured.reduction.index == 2
    assert c.structured.reduction.dummy_derivatives == ("inertia.w",)
    mod = forward(mdl_file("RigidDriveline"))
    p = mod.PARAMETERS
    J, i, eta, r, m = p["J"], p["ratio"], p["eta"], p["r"], p["m"]
    T = 100.0
    t = np.linspace(0.0, 5.0, 11)
    res = mod.simulate(t, np.full((1, t.size), T), rtol=1e-11, atol=1e-12)
    acc = T * i * eta / r / (m + J * i**2 * eta / r**2)
    assert np.max(np.abs(res.x[0] - (5.0 + acc * t))) < 1e-9
