"""The metrics of every row of a sweep: the measures of :mod:`mdlsim.stdlib.metrics`, applied along
the batch axis of one (batched) run."""
from __future__ import annotations

import numpy as np

from ..metrics import limit_tolerance, saturated_stretches, signal_magnitude, trapezoid_rows, unsolved_points
from .context import Context
from .space import SweepError

#: metric columns, in CSV order (after the swept parameters); "lower is better" for top()
#: (infeasible_pct: the share of the time where the inverse has no solution, its inputs held there;
#: infeasible_stretches and infeasible_s: where an input or state is beyond its limits)
METRICS = ("fuel_l_per_100km", "distance_km", "tracking_rms_kmh", "tracking_max_kmh",
           "outside_band_pct", "infeasible_pct", "infeasible_stretches", "infeasible_s", "feasible", "wall_time_s")
INT_METRICS = ("infeasible_stretches", "feasible")


#: the metrics computed together (one group's columns need the same passes over the rows)
_GROUPS = {"fuel_l_per_100km": "distance", "distance_km": "distance", "tracking_rms_kmh": "tracking",
           "tracking_max_kmh": "tracking", "outside_band_pct": "band", "infeasible_pct": "infeasible",
           "infeasible_stretches": "infeasible", "infeasible_s": "infeasible", "feasible": "infeasible"}


def asked_metrics(names) -> tuple | None:
    """The metric columns asked for (``sweep(..., metrics=...)``), checked against
    :data:`METRICS` (the wall time per row is always there); None: all of them."""
    if names is None:
        return None
    names = (names,) if isinstance(names, str) else tuple(names)
    if not names:
        raise SweepError("metrics=() asks for no metric: name at least one, or None for all")
    for name in names:
        if name not in _GROUPS:
            raise SweepError(f"unknown metric {name!r} asked for; metrics: {', '.join(_GROUPS)}")
    return names


def batch_metrics(ctx: Context, result, n: int) -> dict[str, np.ndarray]:
    """The :mod:`mdlsim.stdlib.metrics` measures of every run of a (batch) result of ``n`` runs:
    those of ``ctx.metrics`` (None: all)."""
    groups = set(_GROUPS.values()) if ctx.metrics is None else {_GROUPS[m] for m in ctx.metrics}
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.asarray(result[ctx.speed], dtype=float).reshape(n, ctx.t.size)
        out = _tracking(ctx, result, v, groups)
    if "infeasible" in groups:
        count, duration = _infeasible(ctx, result, v)
        unsolved = unsolved_points(result)
        share = np.zeros(n) if unsolved is None else \
            100 * np.sum(ctx.weights * unsolved.reshape(n, ctx.t.size), axis=-1) / np.sum(ctx.weights)
        out["infeasible_pct"] = share
        out["infeasible_stretches"] = count.astype(np.int64)
        out["infeasible_s"] = duration.astype(float)
        out["feasible"] = ((count == 0) & (share == 0)).astype(np.int64)
    return _asked(ctx, out)


def _asked(ctx: Context, out: dict) -> dict:
    return out if ctx.metrics is None else {k: v for k, v in out.items() if k in ctx.metrics}


def _tracking(ctx: Context, result, v: np.ndarray, groups) -> dict[str, np.ndarray]:
    """Fuel, distance, tracking error against the unsmoothed cycle and time outside the band (the
    ``groups`` of them: distance, tracking, band)."""
    n, N = v.shape
    w = ctx.weights
    out: dict[str, np.ndarray] = {}
    if "distance" in groups:
        dist = trapezoid_rows(v, w)
        if ctx.fuel is not None:
            flow = np.maximum(np.asarray(result[ctx.fuel], dtype=float).reshape(n, N), ctx.idle_flow)
            litres = trapezoid_rows(flow, w) / ctx.density
            fuel = litres / (dist / 1000.0) * 100.0
            out["fuel_l_per_100km"] = np.where(dist > 0, fuel, np.nan)
        out["distance_km"] = dist / 1000.0
    if "tracking" in groups:
        dev = v - ctx.vc
        out["tracking_rms_kmh"] = np.sqrt(np.sum(w * dev**2, axis=-1) / np.sum(w)) * 3.6
        out["tracking_max_kmh"] = np.max(np.abs(dev), axis=-1) * 3.6
    if "band" in groups:
        low, high = ctx.band
        outside = (v < low) | (v > high)
        out["outside_band_pct"] = 100 * (np.sum(w * outside, axis=-1) / np.sum(w))
    return out


def _infeasible(ctx: Context, result, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row: the number of infeasible stretches and their total duration, as run_cycle's
    summary counts them (an input or state beyond its limits; in forward runs also the driver
    holding an input at a limit while the speed leaves the band)."""
    n, N = v.shape
    t = ctx.t
    rows, starts, lengths = [], [], []
    for name, (lo, hi) in ctx.input_limits.items():
        try:
            u = np.asarray(result[name], dtype=float).reshape(n, N)
        except KeyError:
            continue
        mag = signal_magnitude(u, axis=1)
        for limit, above in ((hi, True), (lo, False)):
            if limit is None:
                continue
            found = _beyond(t, u, (limit, limit_tolerance(u, limit, axis=1, magnitude=mag)), above)
            if found is not None:
                rows.append(found[0])
                starts.append(found[1])
                lengths.append(found[2])
        if ctx.mode == "forward" and name in ctx.inputs:
            # forward runs: the driver holds the input at a limit while the speed leaves the band
            # (mdlsim.stdlib.metrics.saturated_stretches, row by row: one scipy run per row anyway)
            for k in range(n):
                stretches = saturated_stretches(t, u[k], name, v[k] - ctx.vc, (lo, hi))
                rows.append(np.full(len(stretches), k, dtype=np.int64))
                starts.append(np.array([f.t_start for f in stretches], dtype=float))
                lengths.append(np.array([f.t_end - f.t_start for f in stretches], dtype=float))
    if not rows:
        return np.zeros(n, dtype=np.int64), np.zeros(n)
    r = np.concatenate(rows)
    s = np.concatenate(starts)
    d = np.concatenate(lengths)
    order = np.lexsort((s, r))                   # per row by start time, as summarize sorts them
    return np.bincount(r, minlength=n), np.bincount(r[order], weights=d[order], minlength=n)


def _beyond(t: np.ndarray, u: np.ndarray, limit: tuple, above: bool):
    """``(row, start time, duration)`` of every stretch where ``u`` (rows, N) is beyond the limit
    of ``limit = (value, tolerance per row)`` (by more than metrics.limit_tolerance), None where
    there is none."""
    n, N = u.shape
    value, tol = limit
    padded = np.zeros((n, N + 2), dtype=bool)
    inner = padded[:, 1:-1]
    tol = tol[:, None]                                    # as metrics.infeasible_stretches
    np.greater(u, value + tol, out=inner) if above else np.less(u, value - tol, out=inner)
    if not inner.any():
        return None
    # row-major changes of the padded mask alternate: a stretch's start, the sample after its end
    r, c = np.divmod(np.flatnonzero(padded[:, 1:] != padded[:, :-1]), N + 1)
    return r[0::2], t[c[0::2]], t[c[1::2] - 1] - t[c[0::2]]


def nan_metrics(ctx: Context, n: int) -> dict[str, np.ndarray]:
    """The metrics of ``n`` failed rows: NaN, -1 stretches, infeasible."""
    out = {k: np.full(n, np.nan) for k in METRICS if k not in INT_METRICS and k != "wall_time_s"}
    if ctx.fuel is None:
        out.pop("fuel_l_per_100km")
    out["infeasible_stretches"] = np.full(n, -1, dtype=np.int64)
    out["feasible"] = np.zeros(n, dtype=np.int64)
    return _asked(ctx, out)
