"""The compiled (numba) flavours of inverse models against the NumPy passes.

``_inverse_n`` (algebraic models) evaluates the same expressions as ``_states``/``_inputs`` point
by point; ``_zd_point_n`` with the kernel of ``mdlsim.stdlib.runtime.zero_dynamics_kernel`` solves stable zero dynamics
by BDF2 step by step, where the NumPy solver takes all steps at once: the same discrete equations,
so the same solution to the tolerance. Both are switched on per module
(``use_compiled_inverse``): by sweeps of many sets and by ``CycleObjective``; a plain
``simulate`` keeps the NumPy passes. The errors of a run (beta singular) are the same either way.
"""
from __future__ import annotations


import numpy as np
import pytest

pytest.importorskip("numba")

from mdlsim.compiler.pipeline import load  # noqa: E402
from mdlsim.stdlib.runtime import inverse_compiled  # noqa: E402
from mdlsim.stdlib.sweep import run as sweep_run  # noqa: E402
from mdlsim.stdlib.runtime import SimulationError, ZeroDynamicsError  # noqa: E402
from mdlsim.stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid  # noqa: E402

from fo_helpers import MDL, ROOT  # noqa: E402

#: the numba kernels' first compile takes minutes in a fresh clone (README: the slow tests)
pytestmark = pytest.mark.slow


def _module(name, on):
    mod = load(ROOT / "models" / f"{name}.mdl", "inverse")
    inverse_compiled.use_compiled_inverse(mod, on)
    return mod


def _nedc(mod, dt=0.1):
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, dt, None)
    return t, reference(mod, cyc, t, _driver("smooth:a=2", "inverse")), known_inputs(mod, cyc, t, None, "auto")


@pytest.mark.parametrize("name", ["BasicPowertrain", "BasicPowertrainFlat"])
def test_compiled_loop_equals_the_numpy_passes_on_nedc(name):
    mod = _module(name, False)
    assert mod.NUMBA_INVERSE
    t, Y, w = _nedc(mod)
    ref = mod.simulate(t, Y, w=w)
    assert "vectorised" in ref.stats["method"]             # off: the NumPy passes
    inverse_compiled.use_compiled_inverse(mod, True)
    try:
        res = mod.simulate(t, Y, w=w)
        assert "compiled loop" in res.stats["method"]
        assert "vectorised" in mod.simulate(t, Y, w=w, method="numpy").stats["method"]
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)
    for got, want in ((res.x, ref.x), (res.u, ref.u), (res.y, ref.y)):
        assert got.shape == want.shape
        scale = np.max(np.abs(want), axis=-1, keepdims=True)
        assert np.max(np.abs(got - want) / scale) < 1e-12


def test_a_batch_of_parameter_sets_runs_the_compiled_loop_set_by_set():
    """A batch (a sweep's chunk of several sets) on the compiled loop: each set's rows are those of
    its own single run to the bit, and the NumPy passes' batch to 1e-12."""
    mod = _module("BasicPowertrainFlat", True)
    masses = np.array([1500.0, 1700.0, 2100.0])
    try:
        t, Y, w = _nedc(mod, dt=1.0)
        res = mod.simulate(t, Y, w=w, p={"m": masses})
        assert "compiled loop" in res.stats["method"] and res.u.shape == (1, 3, t.size)
        numpy = mod.simulate(t, Y, w=w, p={"m": masses}, method="numpy")
        assert "vectorised" in numpy.stats["method"]
        for k, m in enumerate(masses):
            single = mod.simulate(t, Y, w=w, p={"m": m})
            assert "compiled loop" in single.stats["method"]
            for got, want in ((res.x[:, k], single.x), (res.u[:, k], single.u), (res.y[:, k], single.y)):
                np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(res.feasible[k], single.feasible)
        for got, want in ((res.x, numpy.x), (res.u, numpy.u), (res.y, numpy.y)):
            scale = np.max(np.abs(want), axis=-1, keepdims=True)
            assert np.max(np.abs(got - want) / scale) < 1e-12
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)


def test_models_with_zero_dynamics_have_no_compiled_algebraic_loop():
    assert load(ROOT / "models" / "FlexPowertrain.mdl", "inverse").NUMBA_INVERSE is False


def _errors_both_ways(mod, error, t, Y, **options) -> list[str]:
    """The messages of the error ``simulate`` raises on the NumPy passes and on the compiled
    flavour."""
    messages = []
    try:
        for on in (False, True):
            inverse_compiled.use_compiled_inverse(mod, on)
            with pytest.raises(error) as err:
                mod.simulate(t, Y, **options)
            messages.append(str(err.value))
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)
    return messages


def _runs_both_ways(mod, t, Y, **options) -> list:
    """The results of ``simulate`` on the NumPy passes and on the compiled flavour."""
    runs = []
    try:
        for on in (False, True):
            inverse_compiled.use_compiled_inverse(mod, on)
            runs.append(mod.simulate(t, Y, **options))
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)
    return runs


def test_beta_singular_is_reported_the_same_from_the_compiled_loop():
    """A 9 t vehicle cannot follow NEDC's accelerations (p_i > p_a would be needed, where the
    throttle has no authority and beta = 0): the same error, with the same times, from both."""
    mod = _module("BasicPowertrainFlat", False)
    t, Y, w = _nedc(mod)
    messages = _errors_both_ways(mod, SimulationError, t, Y, w=w, p={"m": 9000.0}, strict=True)
    assert "beta" in messages[0] and messages[0] == messages[1]
    assert inverse_compiled._INVERSE[mod]["fn"] is not None
    # without strict both run through, with the same points infeasible and the same inputs
    runs = _runs_both_ways(mod, t, Y, w=w, p={"m": 9000.0})
    assert "compiled" in runs[1].stats["method"] and runs[0].stats["infeasible_points"] > 0
    np.testing.assert_array_equal(runs[0].infeasible_reason, runs[1].infeasible_reason)
    np.testing.assert_allclose(runs[0].u, runs[1].u, rtol=1e-9, atol=1e-15)


def _relative_error(got, want):
    assert got.shape == want.shape
    return np.max(np.abs(got - want) / np.max(np.abs(want), axis=-1, keepdims=True))


@pytest.mark.parametrize("eta0", [None, [9000.0]])
def test_compiled_bdf2_of_the_flexible_powertrain_equals_the_numpy_solver(eta0):
    """NEDC on the 0.1-s grid, 45 gear changes (BDF2 restarts): from the slow manifold (eta0
    None: the quasi-static start, by each solver's own Newton) and from a given p_i(0)."""
    mod = _module("FlexPowertrain", False)
    assert mod.NUMBA_ZERO_DYNAMICS and mod.ZD_CLASS == "stable"
    t, Y, w = _nedc(mod)
    ref = mod.simulate(t, Y, w=w, eta0=eta0)
    assert ref.stats["method"] == "BDF2 on the grid (all steps at once)"
    inverse_compiled.use_compiled_inverse(mod, True)
    try:
        res = mod.simulate(t, Y, w=w, eta0=eta0)
        assert "step by step, one compiled loop" in res.stats["method"]
        assert res.stats["iterations"] >= t.size - 1 and res.stats["jacobians"] >= 1
        assert "all steps at once" in mod.simulate(t, Y, w=w, eta0=eta0, method="numpy").stats["method"]
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)
    if eta0 is not None:
        assert res.eta[0, 0] == ref.eta[0, 0] == 9000.0
    for got, want in ((res.eta, ref.eta), (res.x, ref.x), (res.u, ref.u), (res.y, ref.y)):
        assert _relative_error(got, want) < 1e-9


def test_compiled_bdf2_holds_eta_where_the_numpy_solver_does():
    """A 9 t flexible powertrain cannot follow NEDC: from t = 11.9 s the prescribed acceleration
    needs p_i at or above p_a, where the throttle has no authority. Both solvers hold p_i there
    (its value of the point before), report the same points with beta singular as the cause, and
    agree elsewhere; with strict=True both stop with the same message naming 11.9 s."""
    mod = _module("FlexPowertrain", False)
    t, Y, w = _nedc(mod)
    messages = _errors_both_ways(mod, ZeroDynamicsError, t, Y, w=w, p={"m": 9000.0}, strict=True)
    assert messages[0] == messages[1] and "no solution at t = 11.9" in messages[0], messages
    assert "beta is singular" in messages[0]
    runs = _runs_both_ways(mod, t, Y, w=w, p={"m": 9000.0})
    numpy_run, compiled_run = runs
    assert "compiled" in compiled_run.stats["method"] and "points held" in numpy_run.stats["method"]
    held = numpy_run.infeasible_reason == 2
    np.testing.assert_array_equal(held, compiled_run.infeasible_reason == 2)
    assert not np.any(np.isin(numpy_run.infeasible_reason, (1, 4)))
    first = int(np.argmax(held))
    assert t[first] == pytest.approx(11.9) and held.sum() > 10
    p_i = numpy_run["p_i"]
    assert p_i[first] == p_i[first - 1] < 1e5          # held at the last feasible value, below p_a
    assert numpy_run.stats["infeasible"][0].describe().startswith("A_eff has no effect on v at t = 11.9-")
    assert _relative_error(compiled_run.eta, numpy_run.eta) < 1e-6


def test_compiled_bdf2_that_does_not_converge_holds_and_names_the_cause():
    """One Newton iteration per step is not enough from the extrapolated guess: both solvers go
    on with p_i held where a step does not converge, say so from t = 9.1 s on (the cause: the
    BDF2 step's Newton iteration), never a NaN; with strict=True both stop naming that time."""
    mod = _module("FlexPowertrain", False)
    t, Y, w = _nedc(mod)
    messages = _errors_both_ways(mod, ZeroDynamicsError, t, Y, w=w, max_iterations=1, strict=True)
    assert all(m.startswith("the zero dynamics have no solution at t = 9.1, 9.2, 9.3 s") for m in messages)
    assert all("its Newton iteration does not converge" in m for m in messages), messages
    try:
        for on in (False, True):
            inverse_compiled.use_compiled_inverse(mod, on)
            res = mod.simulate(t, Y, w=w, max_iterations=1)
            first = res.stats["infeasible"][0]
            assert (first.t_start, first.reason) == (pytest.approx(9.1), 4)
            assert "BDF2 step does not converge" in first.describe()
            assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)


def _mdl_inverse(name, on):
    mod = load(MDL / f"{name}.mdl", "inverse")
    inverse_compiled.use_compiled_inverse(mod, on)
    return mod


def test_compiled_bdf2_of_a_two_input_model_against_a_scipy_reference():
    """u from a 2x2 beta (the point function's elimination) and eta' = -3 eta - eta^3 + y1 + y2:
    the compiled BDF2 equals the NumPy solver's to the tolerance and, on a 1-ms grid, a tight
    Radau solution of the same ODE to BDF2's order (h^2)."""
    from scipy.integrate import solve_ivp
    t = np.linspace(0.0, 5.0, 5001)
    y1, y2 = np.sin(t), 0.5 * np.cos(2 * t)
    Y = {"y1": np.array([y1, np.cos(t)]), "y2": np.array([y2, -np.sin(2 * t)])}
    mod = _mdl_inverse("StableZeroDynamicsMimo", False)
    ref = mod.simulate(t, Y, eta0=[0.4])
    inverse_compiled.use_compiled_inverse(mod, True)
    try:
        res = mod.simulate(t, Y, eta0=[0.4])
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)
    assert "compiled loop" in res.stats["method"] and "all steps at once" in ref.stats["method"]
    for got, want in ((res.eta, ref.eta), (res.x, ref.x), (res.u, ref.u)):
        assert _relative_error(got, want) < 1e-9
    exact = solve_ivp(lambda tau, e: -3 * e - e ** 3 + np.sin(tau) + 0.5 * np.cos(2 * tau), (0.0, 5.0), [0.4],
                      method="Radau", t_eval=t, rtol=1e-12, atol=1e-14).y[0]
    assert np.max(np.abs(res.eta[0] - exact)) < 1e-5
    # u = beta^-1 (y' - alpha): beta = [[1, 0.5], [0.3, 1]], alpha = (-x1, -x2)
    du = np.linalg.solve([[1.0, 0.5], [0.3, 1.0]], np.array([np.cos(t) + y1, -np.sin(2 * t) + y2]))
    np.testing.assert_allclose(res.u, du, rtol=1e-12, atol=1e-12)


def test_unstable_zero_dynamics_stay_on_the_picard_iteration_when_switched_on():
    mod = _mdl_inverse("UnstableZeroDynamics", True)
    try:
        t = np.linspace(0.0, 4.0, 401)
        y = 0.3 * np.sin(2 * t) ** 2
        res = mod.simulate(t, {"y": np.array([y, 0.6 * np.sin(4 * t)])})
        assert mod.NUMBA_ZERO_DYNAMICS and mod.ZD_CLASS == "unstable"
        assert "Picard" in res.stats["method"], res.stats["method"]
    finally:
        inverse_compiled.use_compiled_inverse(mod, False)


def test_large_sweeps_run_every_row_on_the_compiled_loop_small_ones_on_numpy(monkeypatch):
    """The choice is per sweep: a sweep of COMPILED_SETS sets or more runs its rows (a chunk's sets
    one by one in the compiled loop) on the compiled loop, a smaller one on the NumPy passes,
    whatever ran in the process before; the module's own switch stays as the user set it."""
    from mdlsim.stdlib.sweep import sweep
    mod = _module("BasicPowertrainFlat", False)
    monkeypatch.setattr(sweep_run, "COMPILED_SETS", 3)
    ran = []
    original = inverse_compiled.algebraic_inverse

    def recording(*args, **kwargs):
        out = original(*args, **kwargs)
        ran.append(out is not None)
        return out

    monkeypatch.setattr(inverse_compiled, "algebraic_inverse", recording)
    big = sweep(mod, "NEDC", ["i[1]=12.5,13,13.5"], driver="smooth:a=2", dt=1.0, chunk=1, progress=False)
    assert ran == [True, True, True]
    assert not inverse_compiled._INVERSE[mod]["on"] and inverse_compiled._INVERSE[mod]["fn"] is not None
    ran.clear()
    small = sweep(mod, "NEDC", ["i[1]=12.5,13"], driver="smooth:a=2", dt=1.0, chunk=1, progress=False)
    assert ran == []                                          # method="numpy": not even asked
    np.testing.assert_allclose(small["fuel_l_per_100km"], big["fuel_l_per_100km"][:2], rtol=1e-12)


def test_method_compiled_runs_the_compiled_flavour_for_one_call():
    """``simulate(..., method="compiled")`` without the module switch: the algebraic loop or the
    step-by-step BDF2 for that call only, the same rows; where none applies, the NumPy passes
    with the reason in the method."""
    for name, word in (("BasicPowertrainFlat", "compiled loop"), ("FlexPowertrain", "step by step")):
        mod = _module(name, False)
        t, Y, w = _nedc(mod, dt=1.0)
        ref = mod.simulate(t, Y, w=w)
        res = mod.simulate(t, Y, w=w, method="compiled")
        assert word in res.stats["method"] and "compiled" not in ref.stats["method"]
        assert not inverse_compiled._INVERSE[mod]["on"]                 # the switch stays off
        for got, want in ((res.x, ref.x), (res.u, ref.u), (res.y, ref.y)):
            assert _relative_error(got, want) < 1e-9
    mod = _mdl_inverse("UnstableZeroDynamics", False)
    t = np.linspace(0.0, 4.0, 401)
    res = mod.simulate(t, {"y": np.array([0.3 * np.sin(2 * t) ** 2, 0.6 * np.sin(4 * t)])}, method="compiled")
    assert "Picard" in res.stats["method"] and "not compiled: the zero dynamics are unstable" in res.stats["method"]


def test_the_command_line_solver_compiled_for_an_inverse_run(capsys):
    """``mdlc simulate --mode inverse --solver compiled`` (it used to hand 'compiled' to scipy)."""
    import json

    from mdlsim.compiler.cli import main
    fuel = {}
    for solver in ("bdf2", "compiled"):
        rc = main(["simulate", str(ROOT / "models" / "FlexPowertrain.mdl"), "--cycle", "NEDC", "--mode", "inverse",
                   "--solver", solver, "--json"])
        out, err = capsys.readouterr()
        assert rc == 0, err
        fuel[solver] = json.loads(out)["inverse"]["fuel_l_per_100km"]
    assert fuel["compiled"] == pytest.approx(fuel["bdf2"], rel=1e-9)
