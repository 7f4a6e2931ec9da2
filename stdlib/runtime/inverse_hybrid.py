"""The discrete part of an inverse run: when-clauses on known signals (time, the prescribed
outputs and their derivatives, the known inputs), evaluated along the prescribed trajectory
before the run, so that the variables they assign are known, piecewise-constant inputs of it.

The event iteration is the forward run's (:mod:`.forward_hybrid`), at each grid point: a
condition that rises between two grid points acts at the later one (the grid is the inverse
run's resolution), and a ``sample`` instant inside (t_prev, t] counts at t.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from ..common import SimulationError
from .forward_hybrid import SAME_INSTANT, Discrete


class _OnGrid(Discrete):
    """The event iteration on a grid: ``previous`` is the grid point before the current one."""

    previous = -np.inf

    def sample_flags(self, t: float) -> list[bool]:
        tol = SAME_INSTANT * max(1.0, abs(t))
        out = []
        for start, interval in self.samples:
            k = np.floor((t + tol - start) / interval)
            instant = start + k * interval
            out.append(bool(k >= 0 and self.previous + tol < instant <= t + tol))
        return out


def _known_rows(module, t: np.ndarray, w) -> np.ndarray:
    """The known inputs on the grid (n_known, len(t)): given (scalar or per point) or their starts."""
    given = dict(w or {})
    rows = []
    for k, name in enumerate(module.KNOWN):
        value = given.get(name, module.KNOWN_START[k])
        rows.append(np.broadcast_to(np.asarray(value, dtype=float), t.shape))
    return np.array(rows, dtype=float)


def with_discrete(module, t, Y, p, w) -> dict:
    """``w`` with the values along ``t`` of the variables the module's when-clauses assign."""
    t = np.asarray(t, dtype=float)
    P = module.parameters(p)
    if any(np.ndim(v) > 0 for v in P):
        raise SimulationError("a batch of parameter sets is not supported for the inverse run of a model with "
                              "when-clauses: run the sets one by one")
    held = [module.KNOWN[k] for k in module.DISCRETE_STATES]
    clash = sorted(set(dict(w or {})) & set(held))
    if clash:
        raise SimulationError(f"'{clash[0]}' is assigned by a when-clause of the model: it cannot be given in w")
    W = _known_rows(module, t, w)
    values = np.concatenate([np.asarray(Y[name], dtype=float).reshape(-1, t.size)[:rows]
                             for name, rows in zip(module.OUTPUTS, module.WHEN_OUTPUT_ROWS)]) \
        if module.OUTPUTS else np.zeros((0, t.size))
    grid = _OnGrid(SimpleNamespace(module=module, P=P, guess={}))
    carried = W[:, 0].tolist()
    for k, s in enumerate(t):
        now = W[:, k].tolist()
        for j in module.DISCRETE_STATES:
            now[j] = carried[j]
        point = values[:, k].tolist()
        carried = grid.iterate(float(s), now, lambda _x, point=point: point, None, "start" if k == 0 else "event")
        grid.previous = float(s)
        W[:, k] = carried
    out = dict(w or {})
    out.update({name: W[module.KNOWN.index(name)].copy() for name in held})
    return out
