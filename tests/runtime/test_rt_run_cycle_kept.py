"""What run_cycle keeps per cycle and grid (:mod:`mdlsim.stdlib.oncycle`: the grid, the cycle on it,
the time weights, the tolerance band, the smoothed references, the shift strategy's gears) and
the summary computed from them, against what they replace: every measure by its own function of
:mod:`mdlsim.stdlib.metrics` on random traces, and whole runs against the run computed step by
step without anything kept (bit for bit)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib.cycles import Cycle, load_cycle
from mdlsim.stdlib.drivers import LowpassDriver, SmoothDriver
from mdlsim.stdlib.metrics import (FuelModel, distance, fuel_consumption, infeasible_stretches, on_grid, summarize,
                                   time_outside_band, tracking_error)
from mdlsim.stdlib.oncycle import prepared
from mdlsim.stdlib.runtime import Result
from mdlsim.stdlib.simulation import known_inputs, run_cycle, time_grid

MDL = Path(__file__).resolve().parent / "mdl"


@pytest.fixture(scope="module", autouse=True)
def _private_cache(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("MDLSIM_CACHE", str(tmp_path_factory.mktemp("kept-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="module")
def geared():
    return load(MDL / "GearLoad.mdl", "inverse")


def _random_run(seed: int):
    """A random piecewise-linear cycle, a uniform grid and a run near it: speed, fuel flow, an input."""
    rng = np.random.default_rng(seed)
    tk = np.cumsum(np.concatenate([[0.0], rng.integers(1, 6, 60).astype(float)]))
    vk = np.maximum(0.0, np.cumsum(rng.normal(0.0, 1.5, tk.size)))
    cyc = Cycle(f"random {seed}", t=tk, v=vk)
    t = time_grid(cyc, 0.1 if seed % 2 else 0.5)
    v = np.interp(t, tk, vk) + rng.normal(0.0, 0.4, t.size)
    flow = rng.uniform(-1e-4, 2e-3, t.size)
    u = rng.normal(0.5, 0.4, t.size)
    res = Result(t=t, x=v[None], u=u[None], y=np.vstack([v, flow]), states=("v",), inputs=("A_eff",),
                 outputs=("v", "fuel"), stats={"steps": 1, "wall_time": 0.0}, mode="inverse", model="random")
    return cyc, t, v, flow, u, res


@pytest.mark.parametrize("seed", range(6))
def test_summary_on_the_kept_grid_equals_each_measure(seed):
    cyc, t, v, flow, u, res = _random_run(seed)
    fuel = FuelModel(idle_flow=2e-4, density=0.75)
    s = summarize(res, on_grid(t, cyc), fuel_flow="fuel", input_limits={"A_eff": (0.0, 1.0)}, fuel=fuel)
    te = tracking_error(t, v, cyc)
    d = distance(t, v)
    assert (s.tracking_rms, s.tracking_max, s.tracking_t_max) == (te.rms, te.max, te.t_max)
    assert s.outside_band == time_outside_band(t, v, cyc) and 0 < s.outside_band < 1
    assert s.distance_m == d and s.cycle_distance_m == cyc.distance
    assert s.fuel_l_per_100km == fuel_consumption(t, flow, d, 2e-4, 0.75)
    assert s.stretches == infeasible_stretches(t, u, "A_eff", 0.0, 1.0) and s.stretches
    assert s.to_dict() == summarize(res, cyc, fuel_flow="fuel", input_limits={"A_eff": (0.0, 1.0)},
                                    fuel=fuel).to_dict()


def test_a_grid_that_is_not_the_runs_is_not_used():
    cyc, t, v, flow, u, res = _random_run(1)
    other = on_grid(t[:-1], cyc)
    assert summarize(res, other).to_dict() == summarize(res, cyc).to_dict()


def _step_by_step(module, cycle, driver, dt):
    """run_cycle's run with nothing kept: the grid, the gears, the reference, the run, the summary."""
    t = time_grid(cycle, dt)
    known = known_inputs(module, cycle, t)
    Y = {"speed": driver.reference(cycle, t, 1)}
    result = module.simulate(t, Y, w=known)
    return result, known, summarize(result, cycle, speed="speed", input_limits=dict(module.INPUT_LIMITS),
                                    driver=driver.spec())


@pytest.mark.parametrize("name, dt, driver", [("UDDS", 1.0, SmoothDriver(2.0)), ("HWFET", 0.5, SmoothDriver(5.0)),
                                              ("UDDS", 0.5, LowpassDriver(1.5))])
def test_kept_run_equals_the_run_step_by_step(geared, name, dt, driver):
    cyc = load_cycle(name)
    result, known, summary = _step_by_step(geared, cyc, driver, dt)
    assert summary.stretches                      # (the force limits are reached: stretches to compare)
    for _ in range(2):                            # computed, then kept
        run = run_cycle(geared, name, driver.spec(), dt=dt)
        for field in ("t", "x", "u", "y"):
            assert np.array_equal(getattr(run.result, field), getattr(result, field)), field
        assert np.array_equal(run.known["gear"], known["gear"])
        assert np.array_equal(run.result.cycle, cyc.speed(result.t))
        got, want = run.summary.to_dict(), summary.to_dict()
        got.pop("wall_time"), want.pop("wall_time")
        assert got == want


def test_given_gears_are_used_as_given(geared):
    cyc = load_cycle("UDDS")
    t = time_grid(cyc, 1.0)
    gears = np.where(cyc.speed(t) > 10.0, 3.0, 1.0)
    run = run_cycle(geared, cyc, "smooth:a=2", dt=1.0, w={"gear": gears})
    ref = geared.simulate(t, {"speed": SmoothDriver(2.0).reference(cyc, t, 1)}, w={"gear": gears})
    assert np.array_equal(run.result.u, ref.u) and np.array_equal(run.known["gear"], gears)


def test_what_is_kept_is_read_only_and_a_result_is_the_callers(geared):
    run = run_cycle(geared, "UDDS", "smooth:a=2", dt=1.0)
    on = prepared(load_cycle("UDDS"), 1.0)
    kept = (on.t, on.measures.vc, on.measures.weights, *on.measures.band, on.reference(SmoothDriver(2.0), 1),
            on.schedule(next(iter(on._schedules))))
    for a in kept:
        with pytest.raises(ValueError):
            a[0] = 1.0
    run.result.t[0] = -5.0                        # the caller's arrays: changing them changes nothing kept
    run.result.cycle[:] = 0.0
    again = run_cycle(geared, "UDDS", "smooth:a=2", dt=1.0)
    assert again.result.t[0] == 0.0 and again.summary.to_dict()["distance_m"] == run.summary.distance_m
    assert np.array_equal(again.result.cycle, load_cycle("UDDS").speed(again.result.t))


def test_a_cycles_prescribed_gears_are_kept_read_only(geared):
    """NEDC prescribes its gears: run_cycle takes them from the cycle on the grid (computed once,
    read-only), the same as Cycle.gear_at and the run step by step, bit for bit."""
    cyc = load_cycle("NEDC")
    result, known, summary = _step_by_step(geared, cyc, SmoothDriver(2.0), 0.5)
    for _ in range(2):                            # computed, then kept
        run = run_cycle(geared, "NEDC", "smooth:a=2", dt=0.5)
        assert np.array_equal(run.known["gear"], cyc.gear_at(result.t)) and known["gear"].max() == 5
        assert np.array_equal(run.result.u, result.u)
        got, want = run.summary.to_dict(), summary.to_dict()
        got.pop("wall_time"), want.pop("wall_time")
        assert got == want
    kept = prepared(cyc, 0.5).prescribed_gears()
    assert kept is prepared(cyc, 0.5).prescribed_gears()
    with pytest.raises(ValueError):
        kept[0] = 2.0
