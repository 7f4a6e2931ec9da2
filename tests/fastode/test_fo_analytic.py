"""The compiled integrator on ODEs with exact solutions: accuracy, events, stiffness.

Every method of the kernel is checked (RODAS4, DOPRI5, and DOPRI5 switching to RODAS4), through
the public path ``module.simulate(t, u, method=...)`` of modules compiled from .mdl files.
"""
import math

import numpy as np
import pytest

pytest.importorskip("numba")

from fo_helpers import mdl_model  # noqa: E402

#: the numba kernels' first compile takes minutes in a fresh clone (README: the slow tests)
pytestmark = pytest.mark.slow
from mdlsim.stdlib.runtime import SimulationError  # noqa: E402

METHODS = ["compiled", "compiled:rodas4", "compiled:dopri5"]
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


@pytest.mark.parametrize("method", METHODS)
def test_exponential_decay(method):
    t = np.linspace(0.0, 10.0, 101)
    res = mdl_model("Decay").simulate(t, None, method=method, **TIGHT)
    assert res.stats["method"].startswith("compiled")
    assert np.max(np.abs(res.x[0] - 2.0 * np.exp(-0.7 * t))) < 1e-8
    # a parameter override reaches the compiled code
    res = mdl_model("Decay").simulate(t, None, p={"k": 0.2}, x0=[3.0], method=method, **TIGHT)
    assert np.max(np.abs(res.x[0] - 3.0 * np.exp(-0.2 * t))) < 1e-8


def _oscillator_exact(t, w=2.0, zeta=0.1, F=1.0, W=3.0):
    M = np.array([[w * w - W * W, 2 * zeta * w * W], [-2 * zeta * w * W, w * w - W * W]])
    A, B = np.linalg.solve(M, [F, 0.0])
    wd = w * math.sqrt(1 - zeta * zeta)
    C1 = -A
    C2 = (zeta * w * C1 - W * B) / wd
    decay = np.exp(-zeta * w * t)
    x = A * np.cos(W * t) + B * np.sin(W * t) + decay * (C1 * np.cos(wd * t) + C2 * np.sin(wd * t))
    v = (-A * W * np.sin(W * t) + B * W * np.cos(W * t)
         + decay * ((-zeta * w * C1 + wd * C2) * np.cos(wd * t) + (-zeta * w * C2 - wd * C1) * np.sin(wd * t)))
    return x, v


@pytest.mark.parametrize("method", METHODS)
def test_forced_oscillator(method):
    t = np.linspace(0.0, 20.0, 401)
    res = mdl_model("Oscillator").simulate(t, None, method=method, **TIGHT)
    x, v = _oscillator_exact(t)
    assert np.max(np.abs(res.x[0] - x)) < 1e-8
    assert np.max(np.abs(res.x[1] - v)) < 1e-8
    assert np.allclose(res.y[0], res.x[0])          # the output on the grid is the state x


@pytest.mark.parametrize("method", METHODS)
def test_switch_at_an_exactly_known_time(method):
    # x' = 1 until x passes 1 (t = 1), then 2: x = t, then 1 + 2 (t − 1); any error of the
    # located switching time shows in x after it (twice the error's slope difference)
    t = np.linspace(0.0, 3.0, 31)
    res = mdl_model("Switch").simulate(t, None, method=method, **TIGHT)
    assert res.stats["events"] == 1
    exact = np.where(t <= 1.0, t, 1.0 + 2.0 * (t - 1.0))
    assert np.max(np.abs(res.x[0] - exact)) < 1e-10
    # the switching time itself: x(3) = 1 + 2 (3 − t_s) → t_s = 3 − (x(3) − 1)/2
    assert abs((3.0 - (res.x[0, -1] - 1.0) / 2.0) - 1.0) < 1e-10


@pytest.mark.parametrize("method", METHODS)
def test_switch_in_a_nonlinear_state_with_a_tabulated_input(method):
    # x' = −x until x < 1/2 (t = ln 2), then x' = −a with a = 1 given on the grid
    t = np.linspace(0.0, 2.0, 41)
    res = mdl_model("Halving").simulate(t, np.ones(t.size), method=method, **TIGHT)
    assert res.stats["events"] == 1
    ln2 = math.log(2.0)
    exact = np.where(t <= ln2, np.exp(-t), 0.5 - (t - ln2))
    assert np.max(np.abs(res.x[0] - exact)) < 1e-9
    assert np.array_equal(res.u[0], np.ones(t.size))


@pytest.mark.parametrize("method", METHODS + ["LSODA"])
def test_a_sliding_switch_is_reported_as_chattering(method):
    # x' = if x > 1 then −2 else 1 reaches x = 1 at t = 1 and then slides along it: every step
    # past the surface comes straight back. Both paths stop with the same diagnosis.
    t = np.linspace(0.0, 3.0, 31)
    with pytest.raises(SimulationError, match=r"chattering at t = 1 s: the condition 'x > 1'"):
        mdl_model("Chatter").simulate(t, None, method=method, rtol=1e-6)


def test_stiff_problem_where_an_explicit_method_needs_tiny_steps():
    # Prothero-Robinson, x' = −L (x − cos t) − sin t with L = 1e4: the solution cos t is smooth,
    # but DOPRI5 is stable only for h < 3.3/L: ≥ 30,000 steps over 10 s whatever the tolerance
    t = np.linspace(0.0, 10.0, 101)
    mod = mdl_model("StiffTrack")
    runs = {m: mod.simulate(t, None, method=m, rtol=1e-6, atol=1e-9) for m in METHODS}
    for m, res in runs.items():
        assert np.max(np.abs(res.x[0] - np.cos(t))) < 5e-5, m
    explicit = runs["compiled:dopri5"].stats["steps"]
    assert explicit > 30000
    assert runs["compiled:rodas4"].stats["steps"] * 20 < explicit
    # the switching method finds the stiffness and leaves most of the work to RODAS4
    auto = runs["compiled"].stats
    assert auto["implicit_steps"] > 0.5 * auto["steps"] and auto["steps"] * 10 < explicit


def test_the_basic_powertrain_is_stiff_at_a_steady_throttle():
    # the intake manifold (eigenvalue ≈ −270 s⁻¹ at 58 m/s in 3rd gear) against the vehicle's
    # slow speed: RODAS4 covers 200 s in a few dozen steps; DOPRI5 is held at its stability limit
    from fo_helpers import powertrain
    fw = powertrain("BasicPowertrainFlat")
    t = np.linspace(0.0, 200.0, 2001)
    u = np.full((1, t.size), 1e-3)
    kw = dict(x0=[10.0, 5e4], w={"gear": 3.0}, rtol=1e-6)
    rodas = fw.simulate(t, u, method="compiled:rodas4", **kw)
    dopri = fw.simulate(t, u, method="compiled:dopri5", **kw)
    auto = fw.simulate(t, u, method="compiled", **kw)
    assert rodas.stats["steps"] < 200 < 10000 < dopri.stats["steps"]
    assert auto.stats["steps"] < 300
    for res in (dopri, auto):
        assert np.max(np.abs(res.x[0] - rodas.x[0])) < 1e-4 * np.max(np.abs(rodas.x[0]))
        assert np.max(np.abs(res.x[1] - rodas.x[1])) < 1e-4 * np.max(np.abs(rodas.x[1]))


def test_statistics_and_grid():
    t = np.linspace(0.0, 3.0, 31)
    res = mdl_model("Switch").simulate(t, None, method="compiled:rodas4", rtol=1e-8)
    st = res.stats
    for key in ("steps", "rejected_steps", "rhs_evaluations", "jacobian_evaluations", "events", "segments",
                "wall_time", "compile_time", "integration_time"):
        assert key in st, key
    assert st["jacobian_evaluations"] >= st["steps"] > 0 and st["rhs_evaluations"] > 5 * st["steps"]
    assert st["compile_time"] >= 0.0 and st["integration_time"] <= st["wall_time"]
    assert np.array_equal(res.t, t) and res.x.shape == (1, t.size)
    # max_step is honoured
    short = mdl_model("Switch").simulate(t, None, method="compiled:rodas4", rtol=1e-8, max_step=0.01)
    assert short.stats["steps"] >= 300


def test_unknown_compiled_method():
    with pytest.raises(ValueError, match="unknown compiled method"):
        mdl_model("Decay").simulate(np.linspace(0, 1, 3), None, method="compiled:euler")
