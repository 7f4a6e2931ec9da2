"""Saturation chains min(max(min(x, b0), b1), b2)... nested 20 deep in an equation differentiated
for the relative degree. Each min/max was a Piecewise whose condition held the one inside it, and
sympy folded such conditions into one per combination of branches: depth 8 took 10 s and ended in
an internal error (TypeError inside sympy), depth 10 two minutes, depth 6 with parameter bounds
160 s. A chain is now one clamp of its innermost argument (compiler.minmax); the compile of depth
20 is bounded (in a subprocess, with a time limit), and the inverse's input and the forward
right-hand side agree with a hand-written NumPy chain applied level by level.

The model: der(x) = chain(x) + v, der(v) = u - 0.5 v, y = x; so for a prescribed y,
v = y' - chain(y) and u = v' + 0.5 v with v' = y'' - chain'(y) y', chain' the product of the levels'
slopes (1 where the argument passes, 0 where a bound is taken).
"""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from .helpers import module, write

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
from bench_minmax_depth import chain, model  # noqa: E402  (the benchmark's model, one source)

DEPTH = 20
#: seconds the depth-20 compile may take in a fresh process (a few seconds; minutes before)
COMPILE_BOUND = 45.0
BOUNDS = [2 + k if k % 2 == 0 else -2 - k for k in range(DEPTH)]


def _reference_chain(x: np.ndarray, bounds) -> tuple[np.ndarray, np.ndarray]:
    """The chain and its slope, level by level as written (min at even levels, max at odd)."""
    value, slope = np.array(x, dtype=float), np.ones_like(x, dtype=float)
    for k, b in enumerate(bounds):
        passes = value < b if k % 2 == 0 else value > b
        value = np.where(passes, value, b)
        slope = np.where(passes, slope, 0.0)
    return value, slope


def _trajectory():
    t = np.linspace(0.0, 10.0, 2001)
    w = 0.7
    y = 9.0 * np.sin(w * t)
    return t, np.array([y, 9.0 * w * np.cos(w * t), -9.0 * w * w * np.sin(w * t)])


@pytest.mark.parametrize("kind", ["const", "param"])
def test_inverse_of_a_deep_saturation_chain_against_numpy(tmp_path, kind):
    path = write(tmp_path, "Sat", model(DEPTH, kind))
    bounds = BOUNDS
    p = {}
    if kind == "param":               # other values at run time: the chain's bounds are not folded
        bounds = [b * (1.5 if k in (7, 12) else 1.0) for k, b in enumerate(BOUNDS)]
        bounds[1], bounds[0] = -1.5, 1.0
        p = {f"b{k}": float(b) for k, b in enumerate(bounds)}
    inv = module(path, "inverse")
    t, Y = _trajectory()
    res = inv.simulate(t, {"y": Y}, p=p)
    c, slope = _reference_chain(Y[0], bounds)
    v = Y[1] - c
    u = Y[2] - slope * Y[1] + 0.5 * v
    kinks = np.zeros(t.size, dtype=bool)         # (the slope jumps at the bounds: grid points next to them)
    for b in bounds:
        kinks |= np.abs(Y[0] - b) < 1e-9
    assert np.max(np.abs(res["v"] - v)) < 1e-11
    assert np.max(np.abs(res["u"][~kinks] - u[~kinks])) < 1e-10
    assert 0.05 < np.mean(slope) < 0.95               # (the trajectory passes and saturates)
    fwd = module(path, "forward")
    rng = np.random.default_rng(1)
    for x, vv, uu in rng.uniform(-9.0, 9.0, (40, 3)):
        dx = np.asarray(fwd.rhs(0.0, np.array([x, vv]), np.array([uu]), p=p) if p else
                        fwd.rhs(0.0, np.array([x, vv]), np.array([uu])), dtype=float)
        assert abs(dx[0] - (_reference_chain(np.array([x]), bounds)[0][0] + vv)) < 1e-12
        assert abs(dx[1] - (uu - 0.5 * vv)) < 1e-12


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["const", "param"])
def test_compile_time_of_a_depth_20_chain_is_bounded(tmp_path, kind):
    path = tmp_path / "Sat.mdl"
    path.write_text(model(DEPTH, kind))
    started = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "mdlsim.compiler.cli", "compile", str(path), "--mode", "inverse",
                           "-o", str(tmp_path / "Sat.py")], capture_output=True, text=True, timeout=2 * COMPILE_BOUND,
                          env={**__import__("os").environ, "MDLSIM_CACHE": str(tmp_path / "cache")})
    took = time.perf_counter() - started
    assert proc.returncode == 0, proc.stderr
    assert took < COMPILE_BOUND
    assert chain(DEPTH, kind).count("min(") == DEPTH // 2
