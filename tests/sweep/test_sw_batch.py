"""Batch runs equal the same parameter sets run one at a time: through simulate (1e-12 relative) and
through the metrics (the sweep's rows against run_cycle's summaries); chunking, threads, failures,
the gear schedule of the shift strategy, forward sweeps."""
from __future__ import annotations

import numpy as np
import pytest

from mdlsim.stdlib.simulation import as_cycle, known_inputs, reference, run_cycle, time_grid
from mdlsim.stdlib.drivers import parse_driver
from mdlsim.stdlib.sweep import METRICS, sweep

from .conftest import BASIC, FLEX, fresh, load, summary_metrics

RTOL = 1e-12
COMPARED = [m for m in METRICS if m != "wall_time_s"]


def _close(a, b, rtol=RTOL):
    """|a - b| <= rtol * max(|a|, |b|) elementwise, or <= rtol * max |b| for the entries of a
    trajectory that are zero up to roundoff (an engine speed of 1e-18 rad/s at standstill)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.abs(a), np.abs(b))
    floor = np.max(np.abs(b), axis=-1, keepdims=True) if b.ndim else 0.0
    ok = np.abs(a - b) <= rtol * np.maximum(scale, floor) + 1e-300
    return bool(np.all(ok)) and np.array_equal(np.isfinite(a), np.isfinite(b))


@pytest.mark.parametrize("path, n", [(BASIC, 6), pytest.param(FLEX, 3, marks=pytest.mark.slow)])
def test_simulate_batch_equals_single_runs(path, n):
    """One vectorised pass (basic) / one batched BDF2 solve (flex) against n separate runs."""
    cyc = as_cycle("NEDC")
    t = time_grid(cyc, 0.1)
    Y = reference(load(path), cyc, t, parse_driver("smooth:a=2"))
    w = known_inputs(load(path), cyc, t)
    i1 = np.linspace(12.0, 14.0, n)
    m = np.linspace(1400.0, 1700.0, n)
    batch = fresh(path).simulate(t, Y, p={"i[1]": i1, "m": m}, w=w)
    assert batch.x.shape[1] == n
    for k in range(n):
        single = fresh(path).simulate(t, Y, p={"i[1]": i1[k], "m": m[k]}, w=w)
        for field in ("x", "u", "y"):
            assert _close(getattr(batch, field)[:, k], getattr(single, field)), (field, k)


@pytest.mark.parametrize("path, chunk", [(BASIC, 2), pytest.param(FLEX, 1, marks=pytest.mark.slow)])
def test_sweep_rows_equal_run_cycle(path, chunk):
    """Every row's metrics are the summary of run_cycle on the same parameters (a fresh module)."""
    res = sweep(load(path), "NEDC", ["i[1]=12:14:2", "i[2]=6.0,7.0"], driver="smooth:a=2", chunk=chunk,
                progress=False, base_params={"c_r": 0.011})
    assert len(res) == 4 and not res.errors
    for k in range(len(res)):
        p = {"c_r": 0.011, **{n: float(res[n][k]) for n in res.names}}
        ref = summary_metrics(run_cycle(fresh(path), "NEDC", "smooth:a=2", p=p).summary)
        for name in COMPARED:
            assert _close(res[name][k], ref[name]), (name, k, res[name][k], ref[name])


def test_batched_zero_dynamics_metrics_equal_run_cycle():
    """Flex in chunks of 2 (one batched BDF2 solve each): the continuous metrics agree to 1e-12.
    The stretch counts are not compared: the batch's Newton solves stop on the batch's largest
    step, so the throttle area differs at the roundoff level (1e-18 m^2), and where it is zero
    (standstill, coasting) the strict test A_eff < 0 of the summary flips on that noise."""
    res = sweep(load(FLEX), "NEDC", ["i[1]=12,14", "i[2]=6.0,7.0"], driver="smooth:a=2", chunk=2, progress=False)
    for k in range(len(res)):
        p = {n: float(res[n][k]) for n in res.names}
        ref = summary_metrics(run_cycle(fresh(FLEX), "NEDC", "smooth:a=2", p=p).summary)
        for name in ("fuel_l_per_100km", "distance_km", "tracking_rms_kmh", "tracking_max_kmh", "outside_band_pct"):
            assert _close(res[name][k], ref[name]), (name, k, res[name][k], ref[name])


def test_chunking_and_threads_do_not_change_an_algebraic_model(basic):
    params = ["i[1]=12:14:3", "i[2]=6.0,7.0", "m=1500,1700"]
    ref = sweep(basic, "NEDC", params, driver="smooth:a=2", chunk=1, workers=1, progress=False)
    for chunk, workers in ((5, 1), (12, 1), (2, 2), (None, 2)):
        res = sweep(basic, "NEDC", params, driver="smooth:a=2", chunk=chunk, workers=workers, progress=False)
        assert res.info["chunk"] == (chunk or res.info["chunk"])
        for name in COMPARED:
            assert _close(res[name], ref[name]), (name, chunk, workers)


def test_same_chunking_is_bit_identical_across_threads_and_history(flex):
    """Chunks start from pristine Newton values: order, threads and earlier calls do not matter."""
    params = ["i[1]=12,13", "i[2]=6.0,7.0"]
    a = sweep(flex, "NEDC", params, driver="smooth:a=2", chunk=1, workers=1, progress=False)
    run_cycle(flex, "NEDC", "smooth:a=2", p={"i[1]": 13.5})        # dirties the shared module's guesses
    b = sweep(flex, "NEDC", params, driver="smooth:a=2", chunk=1, workers=2, progress=False)
    for name in COMPARED:
        assert np.array_equal(a[name], b[name]), name


def test_forked_processes_give_the_serial_rows(basic):
    """processes=True: the same chunks on two forked workers, rows bit-identical and in order."""
    params = ["i[1]=12:14:3", "i[2]=6.0,7.0", "V_d=0,0.0023"]      # V_d = 0: a failing set too
    ref = sweep(basic, "NEDC", params, driver="smooth:a=2", chunk=1, workers=1, progress=False)
    res = sweep(basic, "NEDC", params, driver="smooth:a=2", chunk=1, workers=2, processes=True,
                progress=False)
    assert res.info["workers"] == 2 and res.info["backend"] == "local (processes)"
    assert len(res) == len(ref) == 12
    for name in COMPARED:
        assert np.array_equal(res[name], ref[name], equal_nan=True), name
    assert set(res.errors) == set(ref.errors) and len(res.errors) == 6


def test_a_failing_set_fails_alone(basic):
    res = sweep(basic, "NEDC", ["V_d=0,0.0023"], driver="smooth:a=2", chunk=2, progress=False)
    assert set(res.errors) == {0} and "psi^-1" in res.errors[0]
    assert np.isnan(res["fuel_l_per_100km"][0]) and res["feasible"][0] == 0
    ref = summary_metrics(run_cycle(fresh(BASIC), "NEDC", "smooth:a=2", p={"V_d": 0.0023}).summary)
    assert res["fuel_l_per_100km"][1] == ref["fuel_l_per_100km"]
    assert "failed: 1 set" in res.summary()


def test_shift_strategy_schedule_follows_swept_ratios(basic):
    """Without a prescribed schedule the gear comes from the shift strategy, which reads r and
    i[1..5]: each combination gets its own schedule; 'fixed' uses the base values for all."""
    params = ["r=0.28,0.32", "m=1500,1700"]
    res = sweep(basic, "NEDC", params, driver="smooth:a=2", gear="shift", t_end=200, progress=False)
    assert res.info["n_chunks"] >= 2
    for k in range(len(res)):
        p = {n: float(res[n][k]) for n in res.names}
        ref = summary_metrics(run_cycle(fresh(BASIC), "NEDC", "smooth:a=2", p=p, gear="shift", t_end=200).summary)
        for name in COMPARED:
            assert _close(res[name][k], ref[name]), (name, k)
    fixed = sweep(basic, "NEDC", params, driver="smooth:a=2", gear="shift", t_end=200, schedule="fixed",
                  progress=False)
    p = {"r": 0.32, "m": 1700.0}
    w = known_inputs(basic, as_cycle("NEDC"), time_grid(as_cycle("NEDC"), 0.1, 200), None, "shift")
    ref = summary_metrics(run_cycle(fresh(BASIC), "NEDC", "smooth:a=2", p=p, w=w, t_end=200).summary)
    assert _close(fixed["fuel_l_per_100km"][3], ref["fuel_l_per_100km"])


def test_forward_sweep_equals_run_cycle():
    fwd = load(BASIC, "forward")
    pid = "pid:kp=8e-5,ki=1e-6,kd=0"     # (the default driver is derived once, at the base values)
    res = sweep(fwd, "NEDC", ["m=1500,1700"], driver=pid, t_end=40, progress=False)
    assert res.info["chunk"] == 1
    for k, m in enumerate((1500.0, 1700.0)):
        ref = summary_metrics(run_cycle(fresh(BASIC, "forward"), "NEDC", pid, p={"m": m}, t_end=40).summary)
        for name in COMPARED:
            assert _close(res[name][k], ref[name]), (name, k)


def test_a_path_is_refused_with_what_to_pass():
    """sweep() takes a generated module: a model file's path is a TypeError that says how to load it."""
    with pytest.raises(TypeError, match=r"takes a generated module.*pipeline\.load"):
        sweep(BASIC, "NEDC", ["r=0.3"], progress=False)
    with pytest.raises(TypeError, match="no mode="):
        sweep(load(BASIC), "NEDC", ["r=0.3"], mode="inverse", progress=False)


def test_workers_import_the_module_from_its_source():
    """A dask worker gets the module's source text (pickled) and imports it under the client's name,
    with the client's file where that file holds the same text (numba's cache is keyed by both)."""
    import pickle

    from mdlsim.stdlib.sweep.context import ModuleSource, _LOADED
    module = load(BASIC)
    source = pickle.loads(pickle.dumps(ModuleSource.of(module)))
    _LOADED.pop(source.sha256, None)
    copy = source.load()
    assert copy is not module and copy.__name__ == module.__name__ and copy.__file__ == module.__file__
    assert copy.PARAMETERS == module.PARAMETERS and source.load() is copy
    other = ModuleSource(source.text + "\n# edited\n", module.__name__, module.__file__)
    assert not hasattr(other.load(), "__file__") or other.load().__file__ != module.__file__


def test_only_the_metrics_asked_for():
    """metrics=...: those columns (and the wall time), each equal to the whole sweep's; an unknown
    name is refused with the list of metrics."""
    from mdlsim.stdlib.sweep import SweepError
    mod = load(BASIC)
    params = ["i[1]=12.0:14.0:3", "i[2]=6.5,7.0"]
    full = sweep(mod, "NEDC", params, driver="smooth:a=2", progress=False)
    for asked in (("fuel_l_per_100km",), ("outside_band_pct", "feasible"), ("tracking_max_kmh", "infeasible_s")):
        part = sweep(mod, "NEDC", params, driver="smooth:a=2", metrics=asked, progress=False)
        assert part.metric_names == tuple(m for m in METRICS if m in asked) + ("wall_time_s",)
        for name in asked:
            assert np.array_equal(part[name], full[name])
    with pytest.raises(SweepError, match="unknown metric 'fuel'.*fuel_l_per_100km"):
        sweep(mod, "NEDC", params, driver="smooth:a=2", metrics=("fuel",), progress=False)


def test_compiled_chunks_equal_run_cycle(monkeypatch):
    """A sweep large enough for the compiled loop (COMPILED_SETS, lowered here) runs its chunks of
    COMPILED_CHUNK sets set by set in the loop: the rows are those of one set per chunk to the bit
    (a failing set too) and run_cycle's summaries on the NumPy passes to 1e-12."""
    pytest.importorskip("numba")
    from mdlsim.stdlib.sweep import plan as sweep_plan, run as sweep_run
    monkeypatch.setattr(sweep_run, "COMPILED_SETS", 1)
    params = ["i[1]=12:14:3", "i[2]=6.0,7.0", "V_d=0,0.0023"]      # V_d = 0: failing sets
    res = sweep(load(BASIC), "NEDC", params, driver="smooth:a=2", progress=False)
    assert res.info["chunk"] == sweep_plan.COMPILED_CHUNK < len(res) == 12
    one = sweep(load(BASIC), "NEDC", params, driver="smooth:a=2", chunk=1, progress=False)
    for name in COMPARED:
        assert np.array_equal(res[name], one[name], equal_nan=True), name
    assert res.errors == one.errors and len(res.errors) == 6
    for k in np.nonzero(res["V_d"] > 0)[0]:
        p = {n: float(res[n][k]) for n in res.names}
        ref = summary_metrics(run_cycle(fresh(BASIC), "NEDC", "smooth:a=2", p=p).summary)
        for name in COMPARED:
            assert _close(res[name][k], ref[name]), (name, k, res[name][k], ref[name])
