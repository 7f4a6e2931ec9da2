"""The delays of known signals in an inverse run (``delay()``, Modelica 3.7.4.1): known inputs of
the inverse problem, computed along the prescribed trajectory before the run.

The module's ``_delay_args_known(t, V, P)`` gives each delay's argument from the prescribed
outputs' rows ``V`` (y, y', ... up to the relative degree) at the times ``t``; the rows at
``t - T`` come from the grid by cubic Hermite interpolation, each row with the next one as its
derivative (the last row by a cubic spline); before ``t0 + T`` the argument is its value at t0.
"""
from __future__ import annotations

import numpy as np

from ..common import SimulationError

#: the fewest grid points of a cubic spline of the last row (fewer: linear interpolation)
SPLINE_POINTS = 4


def _interpolants(rows: np.ndarray, t: np.ndarray) -> list:
    """One interpolant per row of an output's (r + 1, len(t)) values."""
    from scipy.interpolate import CubicHermiteSpline, CubicSpline

    out = [CubicHermiteSpline(t, rows[j], rows[j + 1]) for j in range(rows.shape[0] - 1)]
    last = rows[-1]
    out.append(CubicSpline(t, last) if t.size >= SPLINE_POINTS else (lambda s, last=last: np.interp(s, t, last)))
    return out


def with_delays(module, t, Y, p, w) -> dict | None:
    """``w`` with the values along the grid ``t`` of the module's DELAYED_KNOWN (those ``w`` gives
    are kept)."""
    names = getattr(module, "DELAYED_KNOWN", ())
    given = dict(w or {})
    if not names or all(n in given for n in names):
        return w
    if t is None or np.ndim(t) != 1:
        raise SimulationError(f"{names[0]} is computed along the prescribed trajectory: give the grid t (or the "
                              "delayed values in w)")
    t = np.asarray(t, dtype=float)
    P = module.parameters(p)
    if any(np.ndim(v) > 0 for v in P):
        raise SimulationError("a batch of parameter sets is not supported for the inverse run of a model with "
                              "delay(): run the sets one by one")
    rows = []
    for name, n in zip(module.OUTPUTS, module.DELAY_OUTPUT_ROWS):
        values = np.asarray(Y[name], dtype=float).reshape(-1, t.size)
        if values.shape[0] < n:
            raise SimulationError(f"Y[{name!r}] has {values.shape[0]} rows; the delays need {n} (y and its "
                                  "derivatives up to the relative degree)")
        rows.append(_interpolants(values[:n], t))
    for k, (name, delay) in enumerate(zip(names, module._delay_times(P))):
        if name in given:
            continue
        if not float(delay) > 0:
            raise SimulationError(f"the delay time of {name} is {float(delay):g} with these parameters: it must be "
                                  "positive")
        s = np.maximum(t - float(delay), t[0])
        V = [f(s) for per_output in rows for f in per_output]
        given[name] = np.array(np.broadcast_to(module._delay_args_known(s, V, P)[k], t.shape), dtype=float)
    return given
