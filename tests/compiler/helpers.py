"""Shared helpers of the compiler tests: write a model, compile it, reference signals."""
from __future__ import annotations

import itertools
import textwrap
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import Polynomial
from scipy.interpolate import CubicSpline

from mdlsim.compiler.pipeline import Options, analyse_file, generate, import_text

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
_counter = itertools.count()


def write(folder: Path, name: str, text: str) -> Path:
    """Write ``text`` (dedented) to ``folder/name.mdl`` and return the path."""
    path = Path(folder) / (name if name.endswith(".mdl") else name + ".mdl")
    path.write_text(textwrap.dedent(text).lstrip("\n"), encoding="utf-8")
    return path


def module(path, mode: str = "forward", **options):
    """The generated module of ``path`` (compiled now, imported under a fresh name)."""
    text, _ = generate(path, mode, Options(**options))
    return import_text(text, f"mdlsim_test_{mode}_{next(_counter)}")


def inverse_system(path, **options):
    from mdlsim.compiler.inversion import invert
    opts = Options(**options)
    compiled = analyse_file(path, opts)
    return invert(compiled.statespace, dict(opts.at))


def linear_mdl(name: str, A, B, C, x0=None, u0=None) -> str:
    """x' = A x + B u, y = C x as .mdl text (parameters a_i_j, b_i_j, c_i_j)."""
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n, q = B.shape
    p = C.shape[0]
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    u0 = np.zeros(q) if u0 is None else np.asarray(u0, dtype=float)
    lines = [f"model {name}"]
    for sym, M in (("a", A), ("b", B), ("c", C)):
        for i in range(M.shape[0]):
            for j in range(M.shape[1]):
                lines.append(f"  parameter Real {sym}{i + 1}_{j + 1} = {float(M[i, j])!r};")
    lines += [f"  input Real u{j + 1}(start={float(u0[j])!r});" for j in range(q)]
    lines += [f"  output Real y{i + 1};" for i in range(p)]
    lines += [f"  Real x{i + 1}(start={float(x0[i])!r});" for i in range(n)]
    lines.append("equation")
    for i in range(n):
        terms = [f"a{i + 1}_{j + 1}*x{j + 1}" for j in range(n) if A[i, j] != 0]
        terms += [f"b{i + 1}_{j + 1}*u{j + 1}" for j in range(q) if B[i, j] != 0]
        lines.append(f"  der(x{i + 1}) = {' + '.join(terms) or '0'};")
    for i in range(p):
        terms = [f"c{i + 1}_{j + 1}*x{j + 1}" for j in range(n) if C[i, j] != 0]
        lines.append(f"  y{i + 1} = {' + '.join(terms)};")
    lines.append(f"end {name};")
    return "\n".join(lines) + "\n"


# C3 "smoothest step" 35 s^4 - 84 s^5 + 70 s^6 - 20 s^7: rest to rest, y', y'', y''' zero at both ends
_STEP = Polynomial([0, 0, 0, 0, 35, -84, 70, -20])


def smooth_step(t, t1: float, t2: float, a: float, b: float, order: int) -> np.ndarray:
    """y = a + (b - a) S((t - t1)/(t2 - t1)) and its derivatives up to ``order``: shape (order+1, len(t))."""
    t = np.asarray(t, dtype=float)
    s = np.clip((t - t1) / (t2 - t1), 0.0, 1.0)
    inside = (t > t1) & (t < t2)
    rows = []
    poly = _STEP
    for k in range(order + 1):
        value = poly(s) * (b - a) / (t2 - t1) ** k
        if k == 0:
            value = a + value
        else:
            value = np.where(inside, value, 0.0)
        rows.append(value)
        poly = poly.deriv()
    return np.array(rows)


def spline_input(t, u):
    """u(t, x, y) for the forward solver: a cubic spline through the inverse's inputs on the grid."""
    spline = CubicSpline(np.asarray(t), np.asarray(u), axis=1)
    return lambda s, x, y: spline(s)


def relative_error(actual, expected, scale=None) -> float:
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    scale = np.max(np.abs(expected)) if scale is None else scale
    return float(np.max(np.abs(actual - expected)) / scale)


def scaled_error(actual, expected) -> float:
    """The largest difference relative to the reference's magnitude, at least 1 (a signal near 0
    is compared absolutely): the measure of the generated property tests."""
    return relative_error(actual, expected, max(1.0, float(np.max(np.abs(np.asarray(expected, dtype=float))))))


def seeds(quick: range, slow: range) -> list:
    """The seeds of a generated property test: the quick ones, then the others marked slow."""
    return [*quick, *(pytest.param(seed, marks=pytest.mark.slow) for seed in slow)]

