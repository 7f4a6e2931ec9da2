"""Each composed model reduces to the state space of its flat version, and the diesel model to the
independent numpy implementation docs/diesel/reference_model.py: the generated rhs and outputs
agree to 1e-10 relative at random points of a physical range, in every gear (SI models) and in all
three branches of the EGR flow function (6.35) (diesel)."""
from __future__ import annotations

import numpy as np
import pytest

from .helpers import compiled, diesel_reference, forward, max_relative_error, model, uniform

RTOL = 1e-10
N_POINTS = 40
GEARS = (0, 1, 2, 3, 4, 5)


# ---------------------------------------------------------------- units and descriptions

@pytest.mark.parametrize("name", ["BasicPowertrain", "FlexPowertrain", "FlexPowertrainFlat", "DieselEGRVGT"])
def test_every_real_of_the_models_has_a_unit_and_a_description(name):
    flat = compiled(model(name)).flat
    assert not [v.name for v in flat.variables if v.type == "Real" and v.attr("unit") is None]
    assert not [v.name for v in flat.variables if not v.description.strip()]


# ---------------------------------------------------------------- structure found by the compiler

def test_basic_powertrain_is_index_two_and_keeps_v_and_p_i():
    c = compiled(model("BasicPowertrain"))
    st, ss = c.structured, c.statespace
    assert ss.states == ("v", "p_i")
    assert st.reduction.index == 2
    assert st.reduction.dummy_derivatives == ("omega_e",)   # the engine speed is demoted
    assert ss.f is not None                                   # explicit: no Newton block left
    assert ss.inputs == ("A_eff",) and ss.known == ("gear",)
    assert ss.outputs == ("v",) and ss.extra_outputs == ("W_f",)
    flat = compiled(model("BasicPowertrainFlat"))
    assert flat.statespace.states == ss.states and flat.structured.reduction.index == 2


def test_flexible_powertrain_has_the_thesis_four_states():
    for name in ("FlexPowertrain", "FlexPowertrainFlat"):
        c = compiled(model(name))
        assert c.statespace.states == ("v", "omega_e", "theta_d", "p_i")
        assert c.structured.reduction.index == 1
        assert c.statespace.f is not None
        assert c.statespace.inputs == ("A_eff",) and c.statespace.known == ("gear",)
        assert c.statespace.outputs == ("v",) and c.statespace.extra_outputs == ("W_f",)


def test_diesel_states_inputs_outputs():
    for name in ("DieselEGRVGT", "DieselEGRVGTFlat"):
        ss = compiled(model(name)).statespace
        assert ss.states == ("p_i", "p_e", "omega_t", "A_egr")
        assert ss.inputs == ("u_egr", "A_vgt") and ss.known == ()
        assert ss.outputs == ("lambda", "x_egr")


@pytest.mark.parametrize("composed, flat", [("BasicPowertrain", "BasicPowertrainFlat"),
                                            ("FlexPowertrain", "FlexPowertrainFlat"),
                                            ("DieselEGRVGT", "DieselEGRVGTFlat")])
def test_same_interface_parameters_and_start_values(composed, flat):
    a, b = forward(model(composed)), forward(model(flat))
    assert a.STATES == b.STATES and a.INPUTS == b.INPUTS and a.KNOWN == b.KNOWN
    assert a.OUTPUTS == b.OUTPUTS and a.EXTRA_OUTPUTS == b.EXTRA_OUTPUTS
    # every component parameter is bound to a top-level one: the same free parameters
    assert a.PARAMETERS == b.PARAMETERS
    assert np.allclose(a.initial_state(None), b.initial_state(None), rtol=1e-12)
    assert np.allclose(a.INPUT_START, b.INPUT_START, rtol=1e-12)


# ---------------------------------------------------------------- random points

def _compare(a, b, x, u, w):
    n = x.shape[1]
    t = np.zeros(n)
    with np.errstate(invalid="ignore", divide="ignore"):
        fa, fb = a.rhs(t, x, u, None, w), b.rhs(t, x, u, None, w)
        ya, yb = a.outputs(t, x, u, None, w), b.outputs(t, x, u, None, w)
    assert np.all(np.isfinite(fb)) and np.all(np.isfinite(yb))
    return max_relative_error(fa, fb), max_relative_error(ya, yb)


def test_basic_composed_equals_flat():
    a, b = forward(model("BasicPowertrain")), forward(model("BasicPowertrainFlat"))
    rng = np.random.default_rng(61)
    x = uniform(rng, [0.2, 1.5e4], [45.0, 9.8e4], N_POINTS)          # v, p_i
    u = uniform(rng, [0.0], [5e-3], N_POINTS)                         # A_eff
    idle = 0
    for gear in GEARS:
        ratio = a.PARAMETERS[f"i[{max(gear, 1)}]"]
        idle += int(np.sum(ratio * x[0] / a.PARAMETERS["r"] < a.PARAMETERS["omega_idle"]))
        ef, ey = _compare(a, b, x, u, {"gear": np.full(N_POINTS, gear)})
        assert ef < RTOL and ey < RTOL, (gear, ef, ey)
    assert 0 < idle < len(GEARS) * N_POINTS      # both modes of the launch clutch were compared


def test_flexible_composed_equals_flat():
    a, b = forward(model("FlexPowertrain")), forward(model("FlexPowertrainFlat"))
    rng = np.random.default_rng(62)
    # v, omega_e, theta_d, p_i
    x = uniform(rng, [0.2, 20.0, -0.02, 1.5e4], [45.0, 650.0, 0.05, 9.8e4], N_POINTS)
    u = uniform(rng, [0.0], [5e-3], N_POINTS)
    for gear in GEARS:
        ef, ey = _compare(a, b, x, u, {"gear": np.full(N_POINTS, gear)})
        assert ef < RTOL and ey < RTOL, (gear, ef, ey)


def _diesel_points(n, seed):
    rng = np.random.default_rng(seed)
    # p_i, p_e, omega_t, A_egr; u_egr, A_vgt (p_e > p_a: the turbine law (6.42) needs it)
    x = uniform(rng, [1.2e5, 1.3e5, 3e3, 0.0], [3.0e5, 3.5e5, 1.2e4, 4e-4], n)
    u = uniform(rng, [0.0, 1e-5], [4e-4, 8e-5], n)
    return x, u


def test_diesel_composed_equals_flat_and_reference():
    a, b = forward(model("DieselEGRVGT")), forward(model("DieselEGRVGTFlat"))
    ref = diesel_reference()
    x, u = _diesel_points(3 * N_POINTS, 63)
    ratio = x[0] / x[1]
    crit = (2 / (ref.PARAMETERS["gamma_e"] + 1)) ** (ref.PARAMETERS["gamma_e"] / (ref.PARAMETERS["gamma_e"] - 1))
    # all three branches of (6.35): choked, subsonic, no reverse flow
    assert np.any(ratio < crit) and np.any((ratio > crit) & (ratio < 1)) and np.any(ratio > 1)
    ef, ey = _compare(a, b, x, u, {})
    assert ef < RTOL and ey < RTOL, (ef, ey)
    t = np.zeros(x.shape[1])
    with np.errstate(invalid="ignore", divide="ignore"):
        fa, ya = a.rhs(t, x, u), a.outputs(t, x, u)
    assert max_relative_error(fa, ref.rhs(x, u)) < RTOL
    assert max_relative_error(ya, ref.outputs(x, u)) < RTOL
    assert set(a.PARAMETERS) == set(ref.PARAMETERS)
    assert all(a.PARAMETERS[k] == ref.PARAMETERS[k] for k in ref.PARAMETERS)


def test_diesel_composed_is_stationary_at_the_thesis_operating_point():
    a, ref = forward(model("DieselEGRVGT")), diesel_reference()
    x0 = np.asarray(a.initial_state(None), dtype=float)
    assert np.allclose(x0, ref.X0, rtol=1e-12)
    f = a.rhs(0.0, x0, np.asarray(ref.U0))
    # one flow term of dp_i/dt is ~1.3e6 Pa/s; the parameters at 12 digits leave ~3e-6
    assert np.all(np.abs(f[:2]) < 1e-4) and abs(f[2]) < 1e-5 and f[3] == 0
    assert np.allclose(a.outputs(0.0, x0, np.asarray(ref.U0)), ref.Y0, rtol=1e-9)


def test_basic_composed_and_flat_simulate_alike():
    # events of the if-expressions (launch clutch, gear, throttle flow) in a forward run
    a, b = forward(model("BasicPowertrain")), forward(model("BasicPowertrainFlat"))
    t = np.linspace(0.0, 12.0, 121)
    u = (2e-4 + 1e-4 * np.sin(t))[None, :]
    gear = np.where(t < 6.0, 1, 2)
    ra = a.simulate(t, u, w={"gear": gear}, rtol=1e-9, atol=1e-9)
    rb = b.simulate(t, u, w={"gear": gear}, rtol=1e-9, atol=1e-9)
    assert ra.stats["events"] > 0
    assert np.allclose(ra.x, rb.x, rtol=1e-6, atol=1e-6 * np.max(np.abs(rb.x), axis=1, keepdims=True))
    assert np.allclose(ra.y, rb.y, rtol=1e-6, atol=1e-9)
    assert ra.x[0, -1] > 5.0                       # the vehicle launched
