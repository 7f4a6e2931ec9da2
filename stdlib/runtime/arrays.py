"""The array helpers generated expressions call: stacking rows, real powers, the real square root."""
from __future__ import annotations

import math

import numpy as np

#: from this many points on, ``power`` takes exp(e log b): for a few points pow's call is cheaper
POW_BY_EXP_MIN_SIZE = 64


def stack(items) -> np.ndarray:
    """One array (n, ...) from n entries that broadcast together (floats: a vector)."""
    arrays = [np.asarray(a, dtype=float) for a in items]
    if all(a.ndim == 0 for a in arrays):
        return np.array([float(a) for a in arrays])
    return np.stack(np.broadcast_arrays(*arrays))


def stack2(rows) -> np.ndarray:
    """A matrix (n, m, ...) from rows of entries that broadcast together."""
    if not rows:
        return np.zeros((0, 0))
    arrays = np.broadcast_arrays(*[np.asarray(e, dtype=float) for r in rows for e in r])
    return np.stack(arrays).reshape((len(rows), len(rows[0])) + arrays[0].shape)


def rpow(base: float, exp: float) -> float:
    """``base ** exp`` for real numbers: NaN (not complex) for a negative base, as NumPy does."""
    if base < 0.0:
        return math.nan
    return base ** exp


def power(base, exp):
    """``base ** exp`` for an exponent of parameters: ``exp(e log b)`` when e is one non-integer
    number and the base has many points (the same values to rounding, NaN for b < 0 as pow), pow
    itself for an integer exponent (defined for b < 0) or a batch of exponents."""
    if np.ndim(exp) == 0 and np.size(base) > POW_BY_EXP_MIN_SIZE:
        e = float(exp)
        if math.isfinite(e) and e % 1.0 != 0.0:
            return np.exp(e * np.log(base))
    return base ** exp


def sqrt(x: float) -> float:
    """The real square root of one number: NaN (not an exception) for x < 0."""
    return math.sqrt(x) if x >= 0.0 else math.nan


def lead_broadcast(a: np.ndarray, lead: int, shape: tuple) -> np.ndarray:
    """Broadcast ``a`` of shape (lead dims..., trailing...) to (lead dims...) + ``shape``."""
    tail = a.shape[lead:]
    a = a.reshape(a.shape[:lead] + (1,) * (len(shape) - len(tail)) + tail)
    return np.broadcast_to(a, a.shape[:lead] + tuple(shape))


def matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B for matrices (r, m, ...) and (m, c, ...) over the trailing point axes."""
    return np.einsum("ij...,jk...->ik...", A, B)
