"""The sweep's stretch count (measures._beyond: the changes of a boolean mask, row-major, by one
1-D search) and the limit tolerance from one magnitude per signal, against the implementations
they replaced, kept here as the references, on random traces: equal to the bit."""
import numpy as np
import pytest

from mdlsim.stdlib.runtime.feasibility import LIMIT_RTOL, limit_tolerance, signal_magnitude
from mdlsim.stdlib.sweep.measures import _beyond


def _old_limit_tolerance(u, limit, axis=-1):
    mag = np.nanmax(np.abs(np.asarray(u, dtype=float)), axis=axis, initial=0.0)
    return LIMIT_RTOL * np.maximum(abs(float(limit)), mag)


def _old_beyond(t, u, limit, above):
    n, N = u.shape
    padded = np.zeros((n, N + 2), dtype=np.int8)
    inner = padded[:, 1:-1].view(bool)
    tol = _old_limit_tolerance(u, limit, axis=1)[:, None]
    np.greater(u, limit + tol, out=inner) if above else np.less(u, limit - tol, out=inner)
    if not inner.any():
        return None
    r, c = np.nonzero(np.diff(padded, axis=1))
    return r[0::2], t[c[0::2]], t[c[1::2] - 1] - t[c[0::2]]


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("rows", [1, 3])
def test_stretches_equal_the_old_search(seed, rows):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(5, 400))
    t = np.cumsum(rng.uniform(0.05, 0.2, N))
    u = np.cumsum(rng.normal(0.0, 0.3, (rows, N)), axis=1)
    u[rng.random((rows, N)) < 0.02] = np.nan                 # (NaN: no stretch there, as before)
    u[:, -1] = 5.0 if seed % 2 else u[:, -1]                  # a stretch that runs to the end
    for limit, above in ((0.5, True), (-0.5, False), (1e6, True)):
        new = _beyond(t, u, (limit, limit_tolerance(u, limit, axis=1, magnitude=signal_magnitude(u, axis=1))), above)
        old = _old_beyond(t, u, limit, above)
        if old is None:
            assert new is None
            continue
        assert all(np.array_equal(a, b) for a, b in zip(new, old)) and len(old[0]) > 0


def test_tolerance_from_a_given_magnitude_equals_the_old_one():
    u = np.random.default_rng(3).normal(0.0, 2.0, (4, 50))
    for limit in (0.0, -3.0, 7.5):
        assert np.array_equal(limit_tolerance(u, limit, axis=1, magnitude=signal_magnitude(u, axis=1)),
                              _old_limit_tolerance(u, limit, axis=1))
        assert np.array_equal(limit_tolerance(u[0], limit), _old_limit_tolerance(u[0], limit))
