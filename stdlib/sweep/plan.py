"""Chunk planning: how many parameter sets go into one vectorised call, and which.

The automatic chunk size comes from a measurement: one probe run of two parameter sets under
``tracemalloc`` gives the peak bytes per set, and a chunk holds as many sets as fit into the
working set (where the temporaries stay in the caches), never more than the memory budget (and a
quarter of the RAM). Forward modules run one scipy solve per set anyway: one set per chunk.
"""
from __future__ import annotations

import os
import tracemalloc

import numpy as np

from .context import Context
from .measures import batch_metrics
from .runs import chunk_params, simulate

WORKING_SET = 4e6         # bytes per chunk where the throughput is best (bench/results/sweep.md)
MEMORY_BUDGET = 256e6     # hard upper bound of a chunk's peak memory
#: the probe's guess where it fails: this many arrays of the grid per set
PROBE_FALLBACK_ARRAYS = 64
#: the RAM assumed where the system does not say
DEFAULT_RAM = 8e9
#: parameter sets per chunk where an algebraic inverse model runs its compiled loop (set by set in
#: one call): the chunk's Python overhead and NumPy passes are shared by its sets, and four sets
#: of NEDC's 0.1-s grid keep the temporaries in the caches (bench/results/sweep.md)
COMPILED_CHUNK = 4

_PROBES: dict = {}


def bytes_per_run(module, ctx: Context) -> float:
    """Peak memory (bytes) of one parameter set in a batched simulate plus its metrics,
    measured with tracemalloc on a probe of two sets at the base parameters (cached)."""
    key = (getattr(module, "__file__", id(module)), ctx.t.size, ctx.mode, ctx.t[0], ctx.t[-1])
    if key in _PROBES:
        return _PROBES[key]
    first = next(iter(module.PARAMETERS))
    value = ctx.base.get(first, module.PARAMETERS[first])
    cols = {first: np.full(2, float(value))}
    was_tracing = tracemalloc.is_tracing()
    if not was_tracing:
        tracemalloc.start()
    tracemalloc.reset_peak()
    base_mem = tracemalloc.get_traced_memory()[0]
    try:
        res = simulate(module, ctx, chunk_params(ctx, cols), ctx.known, False)
        batch_metrics(ctx, res, 2)
        peak = tracemalloc.get_traced_memory()[1] - base_mem
    except (ArithmeticError, ValueError, RuntimeError):
        peak = PROBE_FALLBACK_ARRAYS * 8.0 * ctx.t.size * 2
    finally:
        if not was_tracing:
            tracemalloc.stop()
    _PROBES[key] = max(float(peak) / 2, 8.0 * ctx.t.size)
    return _PROBES[key]


def _ram_bytes() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return DEFAULT_RAM


def auto_chunk(module, ctx: Context, n_rows: int, working_set: float = WORKING_SET,
               memory_budget: float = MEMORY_BUDGET) -> int:
    """Rows per chunk: as many as fit into ``working_set`` bytes, at most ``memory_budget`` (and a
    quarter of the RAM); forward modules run one scipy solve per set anyway: one set per chunk;
    an algebraic inverse model on its compiled loop: :data:`COMPILED_CHUNK` sets."""
    if ctx.mode == "forward":
        return 1
    if ctx.compiled and getattr(module, "NUMBA_INVERSE", False) and not getattr(module, "ETA", ()):
        return int(max(1, min(n_rows, COMPILED_CHUNK)))
    per = bytes_per_run(module, ctx)
    cap = min(memory_budget, _ram_bytes() / 4)
    return int(max(1, min(n_rows, working_set // per, cap // per)))


def plan_chunks(columns: dict, n: int, schedule_keys: tuple, chunk: int,
                in_order: bool = True) -> list[tuple[np.ndarray, tuple | None]]:
    """Chunks (row indices, schedule key) of ``n`` rows with the parameter ``columns``: grouped by
    the values of the schedule's parameters (a key per group), each group cut into chunks of
    ``chunk`` rows; ``in_order``: the chunks sorted by their first row."""
    if not schedule_keys:
        return [(np.arange(a, min(a + chunk, n)), None) for a in range(0, n, chunk)]
    keys = np.stack([columns[k] for k in schedule_keys], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    plan = []
    for g in range(len(uniq)):
        rows = np.nonzero(inverse == g)[0]
        key = tuple(float(x) for x in uniq[g])
        plan.extend((rows[a:a + chunk], key) for a in range(0, len(rows), chunk))
    if in_order:
        plan.sort(key=lambda c: int(c[0][0]))
    return plan
