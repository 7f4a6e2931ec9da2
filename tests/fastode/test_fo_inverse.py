"""The compiled (numba) loop of an algebraic inverse model against the NumPy passes.

``_inverse_n`` evaluates the same expressions as ``_states``/``_inputs`` point by point. It is
switched on per module (``fastode.use_compiled_inverse``): by sweeps of many sets and by
``CycleObjective``; a plain ``simulate`` keeps the NumPy passes. The errors of a run (beta
singular) are the same either way.
"""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")

from compiler.pipeline import load  # noqa: E402
from stdlib import fastode  # noqa: E402
from stdlib import sweep as sweep_module  # noqa: E402
from stdlib.runtime import SimulationError  # noqa: E402
from stdlib.simulation import _driver, as_cycle, known_inputs, reference, time_grid  # noqa: E402

from fo_helpers import ROOT  # noqa: E402


def _module(name, on):
    mod = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fastode.use_compiled_inverse(mod, on)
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
    fastode.use_compiled_inverse(mod, True)
    try:
        res = mod.simulate(t, Y, w=w)
        assert "compiled loop" in res.stats["method"]
        assert "vectorised" in mod.simulate(t, Y, w=w, method="numpy").stats["method"]
    finally:
        fastode.use_compiled_inverse(mod, False)
    for got, want in ((res.x, ref.x), (res.u, ref.u), (res.y, ref.y)):
        assert got.shape == want.shape
        scale = np.max(np.abs(want), axis=-1, keepdims=True)
        assert np.max(np.abs(got - want) / scale) < 1e-12


def test_a_batch_of_parameter_sets_stays_on_the_numpy_path():
    mod = _module("BasicPowertrainFlat", True)
    try:
        t, Y, w = _nedc(mod, dt=1.0)
        res = mod.simulate(t, Y, w=w, p={"m": np.array([1500.0, 1700.0])})
        assert "vectorised" in res.stats["method"] and res.u.shape == (1, 2, t.size)
        single = mod.simulate(t, Y, w=w, p={"m": 1500.0})
        assert "compiled loop" in single.stats["method"]
        np.testing.assert_allclose(res.u[:, 0], single.u, rtol=1e-12, atol=1e-18)
    finally:
        fastode.use_compiled_inverse(mod, False)


def test_models_with_zero_dynamics_have_no_compiled_loop():
    assert load(ROOT / "models" / "FlexPowertrain.mdl", "inverse").NUMBA_INVERSE is False


def test_beta_singular_is_reported_the_same_from_the_compiled_loop():
    """A 9 t vehicle cannot follow NEDC's accelerations (p_i > p_a would be needed, where the
    throttle has no authority and beta = 0): the same error, with the same times, from both."""
    mod = _module("BasicPowertrainFlat", False)
    t, Y, w = _nedc(mod)
    messages = []
    for on in (False, True):
        fastode.use_compiled_inverse(mod, on)
        with pytest.raises(SimulationError) as err:
            mod.simulate(t, Y, w=w, p={"m": 9000.0})
        messages.append(str(err.value))
    fastode.use_compiled_inverse(mod, False)
    assert "beta" in messages[0] and messages[0] == messages[1]
    assert fastode._INVERSE[mod]["fn"] is not None


def test_large_sweeps_run_every_row_on_the_compiled_loop_small_ones_on_numpy(monkeypatch):
    """The switch is per sweep: a sweep of COMPILED_SETS sets or more runs its rows (one set per
    call; batched chunks are NumPy passes) on the compiled loop, a smaller one on the NumPy passes,
    whatever ran in the process before."""
    from stdlib.sweep import _instance, sweep
    mod = _module("BasicPowertrainFlat", False)
    monkeypatch.setattr(sweep_module, "COMPILED_SETS", 3)
    big = sweep(mod, "NEDC", ["i[1]=12.5,13,13.5"], driver="smooth:a=2", dt=1.0, chunk=1, progress=False)
    inst = _instance(mod).module
    assert fastode._INVERSE[inst]["on"] and fastode._INVERSE[inst]["fn"] is not None
    small = sweep(mod, "NEDC", ["i[1]=12.5,13"], driver="smooth:a=2", dt=1.0, chunk=1, progress=False)
    assert not fastode._INVERSE[inst]["on"]
    np.testing.assert_allclose(small["fuel_l_per_100km"], big["fuel_l_per_100km"][:2], rtol=1e-12)
