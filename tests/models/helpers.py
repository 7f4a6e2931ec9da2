"""Shared helpers for the model tests: compiled models, generated forward modules (cached)."""
from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np

from mdlsim.compiler.pipeline import analyse_file, generate, import_text

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "models"
LIBRARY = ROOT / "stdlib" / "Powertrain"
TEST_MODELS = Path(__file__).resolve().parent / "mdl"


@functools.lru_cache(maxsize=None)
def compiled(path: str):
    return analyse_file(path)


@functools.lru_cache(maxsize=None)
def forward(path: str):
    """The generated forward module of a model file (compiled once per test session)."""
    text, _ = generate(path, "forward")
    name = "mdlsim_test_" + Path(path).stem
    return import_text(text, name)


def model(name: str) -> str:
    return str(MODELS / f"{name}.mdl")


def mdl_file(name: str) -> str:
    return str(TEST_MODELS / f"{name}.mdl")


@functools.lru_cache(maxsize=None)
def diesel_reference():
    """docs/diesel/reference_model.py, the independent numpy implementation of the diesel model."""
    path = ROOT / "docs" / "diesel" / "reference_model.py"
    spec = importlib.util.spec_from_file_location("diesel_reference_model", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def uniform(rng, lo, hi, n):
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    return lo[:, None] + (hi - lo)[:, None] * rng.random((lo.size, n))


def max_relative_error(a, b, floor=1e-12):
    """max |a - b| / max(|b|, floor * row scale): relative, but a value that happens to be near
    zero in a row is compared at a tiny fraction of that row's magnitude."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.abs(b), floor * np.max(np.abs(b), axis=-1, keepdims=True))
    scale = np.where(scale > 0, scale, 1.0)
    return float(np.max(np.abs(a - b) / scale))
