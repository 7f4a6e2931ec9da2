"""The friction brake and the drive/brake split (issue 19): the components against their closed-form
response, and the braked basic powertrain's inverse run on NEDC against the thesis' basic
powertrain (which has no brake): no input or state beyond its limits, the same fuel flow wherever
the brake is released, and the idle operating point at rest by hand."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.simulation import run_cycle
from .helpers import forward, mdl_file, model

BRAKE_RELEASED = 1e-6       # N.m: the brake torque below which the brake counts as released
A_IDLE = 4e-5               # m2: the idle-air area of models/BasicPowertrainBraked.mdl


def test_brake_and_split_on_an_inertia():
    # J w' = -tau, T_b tau' = c tau_max - tau with c = max(-pedal, 0), tau(0) = 0:
    # tau = c tau_max (1 - e^(-t/T_b)), w = w0 - c tau_max/J (t - T_b (1 - e^(-t/T_b)))
    mod = forward(mdl_file("BrakedRotor"))
    p = mod.PARAMETERS
    J, tau_max, T_b, A_max = p["J"], p["brake.tau_max"], p["brake.T_b"], p["split.A_max"]
    t = np.linspace(0.0, 2.0, 81)
    for pedal in (-0.6, -1.0):
        r = mod.simulate(t, np.full((1, t.size), pedal), rtol=1e-11, atol=1e-12)
        c = -pedal
        lag = 1.0 - np.exp(-t / T_b)
        assert np.max(np.abs(r["tau"] - c * tau_max * lag)) < 1e-7
        assert np.max(np.abs(r["w"] - (50.0 - c * tau_max / J * (t - T_b * lag)))) < 1e-7
        assert np.all(r["A"] == 0.0)
    # accelerator: the throttle area is pedal * A_max and the brake stays released
    r = mod.simulate(t, np.full((1, t.size), 0.35), rtol=1e-11, atol=1e-12)
    assert np.allclose(r["A"], 0.35 * A_max, rtol=1e-14, atol=0.0)
    assert np.max(np.abs(r["tau"])) < 1e-12 and np.max(np.abs(r["w"] - 50.0)) < 1e-9


@functools.lru_cache(maxsize=None)
def _nedc(name: str):
    return run_cycle(load(model(name), "inverse"), "NEDC", "smooth:a=2")


def test_the_braked_basic_powertrain_follows_nedc():
    thesis, braked = _nedc("BasicPowertrain"), _nedc("BasicPowertrainBraked")
    # without a brake the throttle area has to go negative to slow down (18 stretches), and the
    # shut throttle's manifold empties below vacuum (the affine air charge (6.8) draws air down to
    # p_i = y_i/s_i < 0: 18 stretches of p_i below its minimum of 0 Pa)
    throttle = [s for s in thesis.summary.stretches if s.input == "A_eff"]
    assert len(throttle) == 18 and all(s.kind == "below min" for s in throttle)
    thesis_p_i = [s for s in thesis.summary.stretches if s.input == "p_i"]
    assert len(thesis_p_i) == 18 and all(s.kind == "below min" for s in thesis_p_i)
    # with the brake and the idle-air area of the shut throttle: no stretch at all, p_i > 0
    assert not braked.summary.stretches
    r0, r1 = thesis.result, braked.result
    assert np.array_equal(r0.t, r1.t)
    assert np.min(r1["p_i"]) > 0.0 and np.min(r0["p_i"]) < -9e3
    assert np.min(r1["pedal"]) > -1 and np.max(r1["pedal"]) < 1
    assert np.min(r1["pedal"]) < -0.05          # it does brake
    released = np.abs(r1["T_brake_w"]) < BRAKE_RELEASED
    assert released.mean() > 0.25
    # where the brake is released both models are the same vehicle: the same throttle area and fuel
    # flow as the thesis' model, sample by sample
    scale = np.max(np.abs(r0["W_f"]))
    assert np.max(np.abs(r1["W_f"][released] - r0["W_f"][released])) < 1e-8 * scale
    assert np.max(np.abs(r1["A_eff"][released] - r0["A_eff"][released])) < 1e-12
    # where the brake acts the throttle is at its idle area (the split never opens it further)
    braking = r1["T_brake_w"] > 1.0
    assert np.allclose(r1["A_eff"][braking & (r1["pedal"] < 0)], A_IDLE, rtol=1e-12, atol=0.0)


def test_the_braked_model_idles_at_the_hand_computed_operating_point():
    """At rest (t = 5 s on NEDC) the brake holds the car, the throttle is at its idle area and
    the engine at idle speed: the manifold pressure is where the throttle's choked flow
    A_idle p_a/sqrt(R T_a) Psi* equals the cylinders' flow omega/(4 pi) (s_i p_i - y_i) V_d/(R T_i),
    and the fuel flow that air over AF_s (the parameters of models/BasicPowertrainBraked.mdl)."""
    from scipy.optimize import brentq
    r = _nedc("BasicPowertrainBraked").result
    a_idle, p_a, R, T, gamma, w = A_IDLE, 1e5, 286.0, 293.0, 1.4, 83.78
    s_i, y_i, V_d, af = 0.95, -0.09e5, 2.3e-3, 14.8

    def psi(pr):
        crit = (2 / (gamma + 1)) ** (gamma / (gamma - 1))
        pr = max(pr, crit)
        return np.sqrt(2 * gamma / (gamma - 1) * (pr ** (2 / gamma) - pr ** ((gamma + 1) / gamma)))

    def balance(p):
        return a_idle * p_a / np.sqrt(R * T) * psi(p / p_a) - w / (4 * np.pi) * (s_i * p - y_i) * V_d / (R * T)
    p_idle = brentq(balance, 1.0, 0.99 * p_a, xtol=1e-9)
    k = np.searchsorted(r.t, 5.0)
    assert float(r["v"][k]) == pytest.approx(0.0, abs=1e-9) and float(r["T_brake_w"][k]) > 1.0
    assert float(r["omega_e"][k]) == pytest.approx(w, rel=1e-9)
    assert float(r["p_i"][k]) == pytest.approx(p_idle, rel=1e-6)
    w_f = w / (4 * np.pi) * (s_i * p_idle - y_i) * V_d / (R * T) / af
    assert float(r["W_f"][k]) == pytest.approx(w_f, rel=1e-6)


def test_the_braked_model_names_where_its_relative_degree_is_undefined_once():
    # beta vanishes on the whole interval p_i >= p_a (the throttle's flow is 0 there): the
    # interval is reported by its start, not by every grid point of it
    from mdlsim.compiler.inversion import invert
    from .helpers import compiled
    inv = invert(compiled(model("BasicPowertrainBraked")).statespace, {})
    assert tuple(inv.singular_where) == ("p_i = p_a (100000)",)
