"""A drive-cycle run's wall time is the run's, not numba's: the first run of a process imports
numba and compiles (or loads from numba's cache) the model's functions, also inside the forward
driver's tuning runs, and its summary used to report that as the run's wall time (and the
comparison of inverse and forward a speed-up against it). Every numba import, compile and cache
load of the runtime sits in a :func:`jit.announced` block, which :func:`jit.compile_seconds`
counts; the test makes such a block slow."""
from __future__ import annotations

import time
from pathlib import Path

import pytest

from mdlsim.compiler.pipeline import load
from mdlsim.stdlib import simulation
from mdlsim.stdlib.runtime import jit

MDL = Path(__file__).resolve().parent / "mdl"
#: the compile time the test adds to each run (s): far above a 20-s run of a one-state model
SLOW_COMPILE = 0.3


@pytest.fixture(scope="module")
def modules():
    return load(MDL / "GearLoad.mdl", "forward"), load(MDL / "GearLoad.mdl", "inverse")


@pytest.mark.parametrize("mode", [0, 1], ids=["forward", "inverse"])
def test_the_summary_wall_time_leaves_out_the_compile(monkeypatch, modules, mode):
    module = modules[mode]
    fast = simulation.run_cycle(module, "NEDC", t_end=20.0, method="LSODA" if mode == 0 else None)
    real = simulation.simulate_forward if mode == 0 else module.simulate

    def compiling_first(*args, **kwargs):
        with jit.announced("a test's slow compile"):
            time.sleep(SLOW_COMPILE)
        return real(*args, **kwargs)

    if mode == 0:
        monkeypatch.setattr(simulation, "simulate_forward", compiling_first)
    else:
        monkeypatch.setattr(module, "simulate", compiling_first)
    before = jit.compile_seconds()
    started = time.perf_counter()
    run = simulation.run_cycle(module, "NEDC", t_end=20.0, method="LSODA" if mode == 0 else None)
    whole = time.perf_counter() - started
    assert jit.compile_seconds() - before >= SLOW_COMPILE
    assert whole > SLOW_COMPILE
    assert 0.0 < run.summary.wall_time < whole - SLOW_COMPILE + 1e-3
    assert run.summary.fuel_l_per_100km == fast.summary.fuel_l_per_100km
