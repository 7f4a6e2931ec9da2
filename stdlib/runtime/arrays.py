"""The array helpers generated expressions call: stacking rows, real powers, the real square root."""
from __future__ import annotations

import math

import numpy as np

#: from this many points on, ``power`` takes exp(e log b): for a few points pow's call is cheaper
POW_BY_EXP_MIN_SIZE = 64


def points_shape(rows=(), values=()) -> tuple:
    """The shape of the points a generated function evaluates at: the trailing shape of each
    array of ``rows`` (variables first: Y's outputs, η, x, u) broadcast with the full shape of
    each of ``values`` (parameters, known inputs: a scalar, a batch (n_batch, 1), a signal)."""
    shapes = [np.shape(a)[1:] for a in rows if a is not None and np.ndim(a) >= 1]
    shapes += [np.shape(v) for v in values if isinstance(v, np.ndarray)]
    return np.broadcast_shapes(*shapes) if shapes else ()


def stack(items, shape: tuple | None = None) -> np.ndarray:
    """One array (n, ...) from n entries that broadcast together; with ``shape`` (the points'
    shape, :func:`points_shape`) every entry is broadcast to it as well, so that an entry that is
    a constant or a function of parameters only still has a value at every point."""
    arrays = [np.asarray(a, dtype=float) for a in items]
    if shape is None:
        if all(a.ndim == 0 for a in arrays):
            return np.array([float(a) for a in arrays])
        return np.stack(np.broadcast_arrays(*arrays))
    full = np.broadcast_shapes(shape, *(a.shape for a in arrays))
    out = np.empty((len(arrays),) + full)
    for k, a in enumerate(arrays):
        out[k] = a
    return out


def stack_rows(*parts) -> np.ndarray:
    """One array (n, ...) from ``parts`` in order, each a list of entries (a row each) or an
    array of rows (k, ...) (a run of array elements computed as one slice), all broadcast
    together, as :func:`stack` does for entries alone."""
    pieces = [[np.asarray(a, dtype=float) for a in p] if isinstance(p, list) else np.asarray(p, dtype=float)
              for p in parts]
    shapes = [a.shape for p in pieces if isinstance(p, list) for a in p]
    shapes += [p.shape[1:] for p in pieces if not isinstance(p, list)]
    n = sum(len(p) for p in pieces)
    out = np.empty((n,) + np.broadcast_shapes(*shapes))
    k = 0
    for p in pieces:
        if isinstance(p, list):
            for a in p:
                out[k] = a
                k += 1
        else:
            out[k:k + len(p)] = p
            k += len(p)
    return out


def full_rows(rows: tuple, entries: tuple) -> tuple:
    """Each array of ``rows`` ((n, ...): the states, the inputs) broadcast to the shape of the
    points all of them and ``entries`` (time, parameters, known inputs) give: a slice of rows (a
    run of array elements) then broadcasts with a batch of parameters as each row on its own
    does."""
    rows = tuple(np.asarray(a, dtype=float) for a in rows)
    shape = np.broadcast_shapes(*(a.shape[1:] for a in rows), *(np.shape(v) for v in entries))
    return tuple(_rows_to(a, shape) for a in rows)


def _rows_to(a: np.ndarray, shape: tuple) -> np.ndarray:
    """The rows of ``a`` (n, ...) broadcast to (n,) + ``shape`` (axes of single length added after the rows)."""
    a = a.reshape(a.shape[:1] + (1,) * (len(shape) - (a.ndim - 1)) + a.shape[1:])
    return np.broadcast_to(a, a.shape[:1] + shape)


def stack2(rows, shape: tuple | None = None) -> np.ndarray:
    """A matrix (n, m, ...) from rows of entries that broadcast together (and with ``shape``, as
    :func:`stack`)."""
    if not rows:
        return np.zeros((0, 0) + (() if shape is None else tuple(shape)))
    flat = stack([e for r in rows for e in r], () if shape is None else shape)
    return flat.reshape((len(rows), len(rows[0])) + flat.shape[1:])


def sparse_matrix(n: int, m: int, entries: dict) -> np.ndarray:
    """A matrix (n, m, ...) of zeros but at ``entries`` ({(i, j): value}), whose values broadcast
    together (a Jacobian that lists its nonzero entries only)."""
    grid = np.broadcast_shapes(*(np.shape(v) for v in entries.values())) if entries else ()
    out = np.zeros((n, m) + grid)
    for (i, j), value in entries.items():
        out[i, j] = value
    return out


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
