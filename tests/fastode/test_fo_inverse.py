"""The compiled (numba) loop of an algebraic inverse model against the NumPy passes.

``_inverse_n`` evaluates the same expressions as ``_states``/``_inputs`` point by point; the
runtime switches to it after ``COMPILE_AFTER_CALLS`` calls of a module (a sweep, an optimisation
loop), and the errors of a run (beta singular) are the same either way.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from compiler.pipeline import load  # noqa: E402
from stdlib import fastode  # noqa: E402
from stdlib.runtime import SimulationError  # noqa: E402
from stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid  # noqa: E402

from fo_helpers import ROOT  # noqa: E402


def _fresh(name):
    mod = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fastode._INVERSE.pop(mod, None)          # count the calls from zero
    return mod


def _nedc(mod, dt=0.1):
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, dt, None)
    return t, reference(mod, cyc, t, _driver("smooth:a=2", "inverse")), known_inputs(mod, cyc, t, None, "auto")


@pytest.mark.parametrize("name", ["BasicPowertrain", "BasicPowertrainFlat"])
def test_compiled_loop_equals_the_numpy_passes_on_nedc(name):
    mod = _fresh(name)
    assert mod.NUMBA_INVERSE
    t, Y, w = _nedc(mod)
    ref = mod.simulate(t, Y, w=w, method="numpy")
    methods = []
    for _ in range(fastode.COMPILE_AFTER_CALLS + 2):
        res = mod.simulate(t, Y, w=w)
        methods.append(res.stats["method"])
    assert all("vectorised" in m for m in methods[:fastode.COMPILE_AFTER_CALLS])
    assert all("compiled loop" in m for m in methods[fastode.COMPILE_AFTER_CALLS:])
    for got, want in ((res.x, ref.x), (res.u, ref.u), (res.y, ref.y)):
        assert got.shape == want.shape
        scale = np.max(np.abs(want), axis=-1, keepdims=True)
        assert np.max(np.abs(got - want) / scale) < 1e-12


def test_a_batch_of_parameter_sets_stays_on_the_numpy_path():
    mod = _fresh("BasicPowertrainFlat")
    t, Y, w = _nedc(mod, dt=1.0)
    for _ in range(fastode.COMPILE_AFTER_CALLS + 1):
        mod.simulate(t, Y, w=w)
    res = mod.simulate(t, Y, w=w, p={"m": np.array([1500.0, 1700.0])})
    assert "vectorised" in res.stats["method"] and res.u.shape == (1, 2, t.size)
    single = mod.simulate(t, Y, w=w, p={"m": 1500.0})
    assert "compiled loop" in single.stats["method"]
    np.testing.assert_allclose(res.u[:, 0], single.u, rtol=1e-12, atol=1e-18)


def test_models_with_zero_dynamics_have_no_compiled_loop():
    assert load(ROOT / "models" / "FlexPowertrain.mdl", "inverse").NUMBA_INVERSE is False


def test_beta_singular_is_reported_the_same_from_the_compiled_loop():
    """A 9 t vehicle cannot follow NEDC's accelerations (p_i > p_a would be needed, where the
    throttle has no authority and beta = 0): the same error, with the same times, from both."""
    mod = _fresh("BasicPowertrainFlat")
    t, Y, w = _nedc(mod)
    for _ in range(fastode.COMPILE_AFTER_CALLS):
        mod.simulate(t, Y, w=w)
    messages = []
    for method in ("numpy", None):          # the second call is the one that compiles the loop
        with pytest.raises(SimulationError) as err:
            mod.simulate(t, Y, w=w, p={"m": 9000.0}, method=method)
        messages.append(str(err.value))
    assert "beta" in messages[0] and messages[0] == messages[1]
    assert fastode._INVERSE[mod]["fn"] is not None


def test_a_sweep_runs_every_row_on_the_compiled_loop():
    """Sweep instances compile eagerly: the first row already comes from the compiled loop, so a
    sweep's rows do not depend on how many runs the process made before (threads, processes)."""
    from stdlib.sweep import _instance, sweep
    mod = _fresh("BasicPowertrainFlat")
    res = sweep(mod, "NEDC", ["i[1]=12.5"], driver="smooth:a=2", dt=1.0, progress=False)
    assert len(res) == 1 and np.isfinite(res["fuel_l_per_100km"][0])
    inst = _instance(mod).module
    assert fastode._INVERSE[inst]["fn"] is not None
