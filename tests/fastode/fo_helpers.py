"""Shared pieces of the compiled-integrator tests: test models, powertrain traces (cached)."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from mdlsim.compiler.pipeline import load

ROOT = Path(__file__).resolve().parents[2]
MDL = Path(__file__).resolve().parent / "mdl"


@functools.lru_cache(maxsize=None)
def mdl_model(name: str):
    """A forward module of tests/fastode/mdl/NAME.mdl (through the cache: numba caches it too)."""
    return load(MDL / f"{name}.mdl", "forward")


@functools.lru_cache(maxsize=None)
def powertrain(name: str):
    return load(ROOT / "models" / f"{name}.mdl", "forward")


@functools.lru_cache(maxsize=None)
def throttle_trace(name: str, t_end: float):
    """The grid, the inverse run's throttle clipped to the input limits, the gear schedule and the
    inverse run's start state over the first t_end seconds of NEDC (the brief's given input)."""
    from mdlsim.stdlib.simulation import run_cycle
    inv = load(ROOT / "models" / f"{name}.mdl", "inverse")
    fw = powertrain(name)
    run = run_cycle(inv, "NEDC", "smooth:a=5", t_end=t_end)
    lo, hi = fw.INPUT_LIMITS["A_eff"]
    u = np.clip(run.result.u, lo, hi)
    return run.result.t, u, run.known, run.result.x[:, 0].copy()


def pid_setup(name: str, t_end: float):
    """The PID driver of the forward runs (kp=8e-5, ki=1e-6) on NEDC, from rest."""
    from mdlsim.stdlib.cycles import load_cycle
    from mdlsim.stdlib.drivers import PIDDriver
    from mdlsim.stdlib.simulation import known_inputs, time_grid
    fw = powertrain(name)
    cyc = load_cycle("NEDC")
    t = time_grid(cyc, 0.1, t_end)
    x0 = np.array(fw.initial_state(), dtype=float)
    x0[fw.STATES.index("v")] = cyc.speed(t[0])
    return t, PIDDriver(8e-5, 1e-6, cycle=cyc), known_inputs(fw, cyc, t), x0


def rel_diff(a, b) -> np.ndarray:
    """Per row: max |a − b| over the grid, relative to max |b| (the row's scale)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return np.max(np.abs(a - b), axis=1) / np.maximum(np.max(np.abs(b), axis=1), 1e-300)
