"""The friction brake and the drive/brake split (issue 19): the components against their closed-form
response, and the braked basic powertrain's inverse run on NEDC against the thesis' basic
powertrain (which has no brake): no input beyond its limits, and the same fuel flow wherever the brake
is released."""
from __future__ import annotations

import functools

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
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


def test_the_braked_basic_powertrain_follows_nedc():
    thesis, braked = _nedc("BasicPowertrain"), _nedc("BasicPowertrainBraked")
    # without a brake the throttle area has to go negative to slow down (18 stretches);
    # with the brake the pedal stays within [-1, 1]: no input leaves its limits
    throttle = [s for s in thesis.summary.stretches if s.input == "A_eff"]
    assert len(throttle) == 18 and all(s.kind == "below min" for s in throttle)
    # in both, the intake manifold's pressure falls below its minimum of 0 Pa where the throttle
    # is shut (the engine's fit at closed throttle, not the brake's doing): the bound is checked
    thesis_p_i = [s for s in thesis.summary.stretches if s.input == "p_i"]
    braked_p_i = [s for s in braked.summary.stretches if s.input == "p_i"]
    assert {s.input for s in braked.summary.stretches} == {"p_i"}
    assert len(thesis_p_i) == len(braked_p_i) == 18
    assert all(s.kind == "below min" for s in thesis_p_i + braked_p_i)
    r0, r1 = thesis.result, braked.result
    assert np.array_equal(r0.t, r1.t)
    assert np.min(r1["pedal"]) > -1 and np.max(r1["pedal"]) < 1
    assert np.min(r1["pedal"]) < -0.05          # it does brake
    released = np.abs(r1["T_brake_w"]) < BRAKE_RELEASED
    assert released.mean() > 0.8
    # where the brake is released both models are the same vehicle: the same throttle area and fuel
    # flow as the thesis' model, sample by sample
    scale = np.max(np.abs(r0["W_f"]))
    assert np.max(np.abs(r1["W_f"][released] - r0["W_f"][released])) < 1e-8 * scale
    assert np.max(np.abs(r1["A_eff"][released] - r0["A_eff"][released])) < 1e-12
    # where the brake acts the engine's throttle is shut (the split never does both)
    braking = r1["T_brake_w"] > 1.0
    assert np.all(r1["A_eff"][braking & (r1["pedal"] < 0)] == 0.0)
    assert braked.summary.fuel_l_per_100km == pytest.approx(thesis.summary.fuel_l_per_100km, rel=2e-3)


def test_the_braked_model_names_where_its_relative_degree_is_undefined_once():
    # beta vanishes on the whole interval p_i >= p_a (the throttle's flow is 0 there): the
    # interval is reported by its start, not by every grid point of it
    from mdlsim.compiler.inversion import invert
    from .helpers import compiled
    inv = invert(compiled(model("BasicPowertrainBraked")).statespace, {})
    assert tuple(inv.singular_where) == ("p_i = p_a (100000)",)
