"""The drive/brake allocation of one requested traction force (Vehicle.TractionSplit), the engine
control's steady torque -> manifold pressure -> throttle area (Engine.TorqueControl) and the
deceleration fuel cut-off (Engine.FuelCutoff) against a hand computation: the thesis' cylinder
equations (6.2)-(6.8) solved by scipy for the torque at a manifold pressure, and the throttle's
flow (6.10)-(6.11) at the area found."""
from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from .helpers import forward, mdl_file

# the thesis' engine (MeanValueTorque's defaults)
V_D, B, S, Q_HV, ETA_TH, XI, AF, S_I, Y_I, R, T, P_A, GAMMA = (
    2.3e-3, 0.09, 0.09, 44.651e6, 0.3604, 1.34, 14.8, 0.95, -0.09e5, 286.0, 293.0, 1e5, 1.4)
P_MIN, K, DF = 2e3, 40.0, 20.0


def _torque(p: float, w: float) -> float:
    """T_cr of (6.2)-(6.8) at manifold pressure p and speed w: BMEP = IMEP_g - FMEP - PMEP with
    FMEP's load term, solved for the torque by brentq (not the closed form the library uses)."""
    imep = (S_I * p - Y_I) * V_D / (R * T) / AF * Q_HV * ETA_TH / V_D

    def balance(tq):
        bmep = 4 * np.pi * tq / V_D
        fmep = ((0.464 + 0.0072 * (S * w / np.pi) ** 1.8) * 1e5 + 0.0215 * bmep) * XI * np.sqrt(0.075 / B)
        return bmep - (imep - fmep - (1e5 - p))
    return brentq(balance, -500.0, 500.0, xtol=1e-12)


def _psi(pr: float) -> float:
    pr = max(pr, (2 / (GAMMA + 1)) ** (GAMMA / (GAMMA - 1)))
    return np.sqrt(2 * GAMMA / (GAMMA - 1) * (pr ** (2 / GAMMA) - pr ** ((GAMMA + 1) / GAMMA)))


def _run(f_req: float, tau: float):
    mod = forward(mdl_file("TractionControlPoint"))
    t = np.array([0.0, np.log(300.0 / 150.0)])                     # w = 300, then 150 rad/s
    u = np.array([[f_req, f_req], [tau, tau]])
    return t, mod.simulate(t, u, rtol=1e-12, atol=1e-12)


def test_the_engine_takes_the_request_and_its_throttle_area_holds_the_manifold():
    t, r = _run(1500.0, 0.0)
    for k, w in enumerate(300.0 * np.exp(-t)):
        t_min = _torque(P_MIN, w)
        assert K * t_min + DF < 1500.0                              # outside the blend: exact
        p_d = brentq(lambda p, w=w: _torque(p, w) - 1500.0 / K, 1.0, 0.99 * P_A, xtol=1e-9)
        w_ac = w / (4 * np.pi) * (S_I * p_d - Y_I) * V_D / (R * T)
        area = w_ac / (P_A / np.sqrt(R * T) * _psi(p_d / P_A))
        assert abs(float(r["A"][k]) - area) < 1e-9 * area
        assert abs(float(r["F_brake"][k])) < 1e-9
        assert float(r["fuel_on"][k]) == 1.0


def test_the_brake_takes_what_the_engines_drag_cannot_and_the_fuel_is_cut():
    t, r = _run(-2000.0, 12.0)
    for k, w in enumerate(300.0 * np.exp(-t)):
        f_min = K * _torque(P_MIN, w)
        # below the blend: the engine at its drag (throttle holding p_min), the brake the rest
        assert abs(float(r["F_brake"][k]) - (f_min + 2000.0)) < 1e-7 * abs(f_min)
        w_ac = w / (4 * np.pi) * (S_I * P_MIN - Y_I) * V_D / (R * T)
        area = w_ac / (P_A / np.sqrt(R * T) * _psi(P_MIN / P_A))
        assert abs(float(r["A"][k]) - area) < 1e-9 * area
        assert float(r["fuel_on"][k]) == 0.0                        # above 1000 rpm, braking


def test_the_blend_and_the_cut_off_at_their_middles():
    # at F_req = F_min the engine's share is F_min + 3 dF/16 (the quartic at 0), the brake 3 dF/16
    mod = forward(mdl_file("TractionControlPoint"))
    w = 300.0
    f_min = K * _torque(P_MIN, w)
    r = mod.simulate(np.array([0.0, 1e-9]), np.array([[f_min, f_min], [5.0, 5.0]]), rtol=1e-12, atol=1e-12)
    assert abs(float(r["F_brake"][0]) - 3 * DF / 16) < 1e-9
    # tau = tau_on/2 at full speed: the quintic step 10 x^3 - 15 x^4 + 6 x^5 at x = 1/2 is 1/2
    assert abs(float(r["fuel_on"][0]) - 0.5) < 1e-15
