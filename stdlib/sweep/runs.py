"""One chunk of a sweep: one (batched) call of the module's simulate and the rows' metrics.

Every call starts from the module's start values (a generated module keeps no state between
calls), so a row's numbers do not depend on which chunks ran before it, or where.
"""
from __future__ import annotations

import time as _time
from typing import Mapping

import numpy as np

from .context import Context, schedule_for
from .measures import batch_metrics, nan_metrics

#: the errors of a run that fail its rows (any other exception is a bug and propagates)
RUN_ERRORS = (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError)


def chunk_params(ctx: Context, columns: Mapping[str, np.ndarray]) -> dict:
    """The parameters of a chunk: the base values and the swept columns (arrays, one per row)."""
    p = dict(ctx.base)
    p.update({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    return p


def simulate(module, ctx: Context, p: dict, known: dict, compiled: bool):
    """One call of the module's simulate (batched when ``p`` holds arrays); ``compiled``: an
    inverse model runs its compiled flavour (numba) where it has one, else its NumPy passes."""
    if ctx.mode == "inverse":
        return module.simulate(ctx.t, ctx.Y, p=p, w=known, **inverse_options(ctx.options, compiled))
    cyc, t = ctx.cycle, ctx.t
    x0 = np.array(module.initial_state(p), dtype=float)
    n_batch = next((np.size(v) for v in p.values() if np.ndim(v) == 1), None)
    if n_batch is not None and x0.ndim == 1:
        x0 = np.repeat(x0[:, None], n_batch, axis=1)
    if ctx.speed in module.STATES:
        x0[module.STATES.index(ctx.speed)] = float(cyc.speed(t[0]))
    opts = dict(ctx.options)
    return module.simulate(t, ctx.driver, p=p, x0=opts.pop("x0", x0), w=known, **opts)


def inverse_options(options: dict, compiled: bool) -> dict:
    """The inverse simulate's keyword arguments with the solver ``method`` that runs (or keeps off)
    the compiled flavour for this call; a method the user named other than BDF2 stays."""
    method = options.get("method")
    if method not in (None, "bdf2"):
        return options
    return {**options, "method": "compiled" if compiled else "numpy"}


def run_chunk(module, ctx: Context, columns: Mapping[str, np.ndarray], key=None):
    """``(metrics (name → array (n,)), errors (local row → message), wall time)`` of one chunk:
    one batched simulate; if it fails, the rows one at a time, so that one bad set fails alone."""
    n = len(next(iter(columns.values()))) if columns else 1
    known = schedule_for(module, ctx, key) if key is not None else ctx.known
    started = _time.perf_counter()
    errors: dict[int, str] = {}
    try:
        res = simulate(module, ctx, chunk_params(ctx, columns), known, ctx.compiled)
        metrics = batch_metrics(ctx, res, n)
        errors = nonfinite_rows(res, n)
        for k in errors:                  # a NaN fuel or distance is no result: infeasible, with why
            if "feasible" in metrics:
                metrics["feasible"][k] = 0
    except RUN_ERRORS as err:
        if n == 1:
            metrics, errors = nan_metrics(ctx, 1), {0: _message(err)}
        else:
            metrics = nan_metrics(ctx, n)
            for k in range(n):
                m_k, e_k, _ = run_chunk(module, ctx, {c: v[k:k + 1] for c, v in columns.items()}, key)
                for name, arr in m_k.items():
                    metrics[name][k] = arr[0]
                if e_k:
                    errors[k] = e_k[0]
    return metrics, errors, _time.perf_counter() - started


def nonfinite_rows(result, n: int) -> dict[int, str]:
    """Row → why, for the rows of a (batch) result of ``n`` runs whose states, inputs or outputs
    turn NaN or infinite: the first such variable, its value and the time."""
    found: dict[int, tuple[int, str]] = {}
    t = np.asarray(result.t)
    for fld, kind, names in (("x", "state", result.states), ("u", "input", result.inputs),
                             ("y", "output", result.outputs)):
        arr = np.asarray(getattr(result, fld), dtype=float)
        if arr.size == 0 or np.isfinite(arr).all():
            continue
        arr = arr.reshape(arr.shape[0], n, t.size)
        for var in range(arr.shape[0]):
            bad = ~np.isfinite(arr[var])
            for row in np.nonzero(bad.any(axis=1))[0]:
                col = int(np.argmax(bad[row]))
                if row not in found or col < found[row][0]:
                    found[row] = (col, f"{kind} {names[var]} is {arr[var, row, col]} at t = {t[col]:g} s")
    return {int(row): why for row, (_, why) in found.items()}


def _message(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}" if not str(err) else str(err).splitlines()[0]
