"""The friction brake and the drive/brake split (issue 19): the components against their closed-form
response, and the braked basic powertrain's inverse run on NEDC (one requested traction force split
into throttle and brake, a deceleration fuel cut-off) against the thesis' basic powertrain (which
has no brake): no input or state beyond its limits, the same fuel flow wherever the brake is
released, and the fuel flow of the cut-off by hand."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.metrics import time_outside_band
from mdlsim.stdlib.simulation import run_cycle
from .helpers import forward, mdl_file, model

BRAKE_RELEASED = 1e-6       # N.m: the brake torque below which the brake counts as released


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


@pytest.mark.slow          # the braked model's inverse compiles in about 40 s
def test_the_braked_basic_powertrain_follows_nedc():
    thesis, braked = _nedc("BasicPowertrain"), _nedc("BasicPowertrainBraked")
    # without a brake the throttle area has to go negative to slow down (18 stretches), and the
    # shut throttle's manifold empties below vacuum (the affine air charge (6.8) draws air down to
    # p_i = y_i/s_i < 0: 18 stretches of p_i below its minimum of 0 Pa)
    throttle = [s for s in thesis.summary.stretches if s.input == "A_eff"]
    assert len(throttle) == 18 and all(s.kind == "below min" for s in throttle)
    thesis_p_i = [s for s in thesis.summary.stretches if s.input == "p_i"]
    assert len(thesis_p_i) == 18 and all(s.kind == "below min" for s in thesis_p_i)
    # one requested traction force split into engine and brake: no stretch, no infeasible point,
    # the manifold above vacuum and the throttle open
    assert not braked.summary.stretches and braked.result.stats["infeasible_points"] == 0
    r0, r1 = thesis.result, braked.result
    assert np.array_equal(r0.t, r1.t)
    assert np.min(r1["p_i"]) > 0.0 and np.min(r0["p_i"]) < -9e3
    assert np.min(r1["A_eff"]) > 0.0
    assert np.max(r1["T_brake_w"]) > 100.0          # it does brake
    released = np.abs(r1["T_brake_w"]) < BRAKE_RELEASED
    assert released.mean() > 0.25
    # where the brake is released both models are the same vehicle: the same throttle area and fuel
    # flow as the thesis' model, sample by sample
    scale = np.max(np.abs(r0["W_f"]))
    assert np.max(np.abs(r1["W_f"][released] - r0["W_f"][released])) < 1e-8 * scale
    assert np.max(np.abs(r1["A_eff"][released] - r0["A_eff"][released])) < 1e-9 * np.max(r1["A_eff"])
    assert np.all(r1["fuel_on"][released] == 1.0)


@pytest.mark.slow
def test_the_braked_model_cuts_the_fuel_while_it_brakes():
    """The fuel flow is the cylinders' air over AF_s times the share of cycles fired, by hand
    (omega/(4 pi) (s_i p_i - y_i) V_d/(R T_i)/AF_s, the parameters of the model); the share is
    below 1 where the brake acts above 1000 rpm and 1 at idle."""
    r = _nedc("BasicPowertrainBraked").result
    s_i, y_i, V_d, R, T, af, w_idle = 0.95, -0.09e5, 2.3e-3, 286.0, 293.0, 14.8, 83.78
    air = r["omega_e"] / (4 * np.pi) * (s_i * r["p_i"] - y_i) * V_d / (R * T)
    assert np.max(np.abs(r["W_f"] - r["fuel_on"] * air / af)) < 1e-12 * np.max(air / af)
    cut = (r["T_brake_w"] > 100.0) & (r["omega_e"] > 104.72)
    assert cut.mean() > 0.05 and np.all(r["fuel_on"][cut] < 1.0)
    assert np.all(r["fuel_on"][np.abs(r["omega_e"] - w_idle) < 1e-9] == 1.0)


@pytest.mark.slow
def test_the_braked_model_names_where_its_relative_degree_is_undefined():
    # beta is the sum of the throttle's path (no flow once p_i reaches p_a) and the brake's (zero
    # while the brake is released): a factor of several states, searched along each; it vanishes
    # on the interval p_i >= p_a, reported once by its start (the WLTC and US06 full-load points)
    from mdlsim.compiler.inversion import invert
    from .helpers import compiled
    inv = invert(compiled(model("BasicPowertrainBraked")).statespace, {})
    assert tuple(inv.singular_where) == ("p_i = p_a (100000)",)


@pytest.mark.slow          # the braked model's forward functions compile with numba, a minute or more
def test_the_braked_model_forward_follows_nedc_and_brakes():
    # the README's main job, forward side: the PI driver works the requested traction force, the
    # split sends its negative part to the friction brake; the regulation's band (±2 km/h, ±1 s)
    # and the cycle's own distance are the references
    run = run_cycle(load(model("BasicPowertrainBraked"), "forward"), "NEDC", "auto")
    r = run.result
    assert not run.summary.stretches
    assert time_outside_band(r.t, r["v"], run.cycle) < 0.005
    v_cycle = np.interp(r.t, run.cycle.t, run.cycle.v)
    assert abs(_distance(r.t, r["v"]) / _distance(r.t, v_cycle) - 1.0) < 1e-3
    force, brake = r["F_req"], r["T_brake_w"]
    assert np.min(force) < -2000.0 and np.max(brake) > 500.0      # the 120 km/h stop at the end
    assert np.all(brake[force < -1000.0] > 100.0)                 # a strong request brakes
    assert np.max(brake[force > 0.0]) < 0.05 * np.max(brake)      # a pull releases it (after the lag)


def _distance(t, v) -> float:
    """The trapezoidal integral of the speed (numpy 1.24 has no np.trapezoid)."""
    return float(np.sum(np.diff(t) * (v[1:] + v[:-1]) / 2.0))
