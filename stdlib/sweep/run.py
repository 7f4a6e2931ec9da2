"""The sweep: a generated module over a drive cycle for every parameter set of a space."""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, fields

from ..progress import Progress
from . import backends
from .context import SweepSettings, check_module, prepare
from .measures import asked_metrics
from .plan import MEMORY_BUDGET, WORKING_SET, auto_chunk, plan_chunks
from .result import SweepResult, assemble
from .space import ParamSpace, SweepError

#: sweeps of at least this many sets run an inverse model's compiled flavour for every row
COMPILED_SETS = 200


@dataclass(frozen=True)
class Execution:
    """How a sweep runs its chunks: ``chunk`` parameter sets per vectorised call (None:
    :func:`.plan.auto_chunk` from ``working_set`` and ``memory_budget`` bytes); ``backend``
    ``"local"`` (the chunks in turn, on ``workers`` threads, or with ``processes`` on ``workers``
    forked processes, default one per core) or ``"dask"`` (``scheduler``: None for a local
    cluster of ``workers`` processes, default 2, an address ``"tcp://HOST:PORT"``, or a
    ``dask.distributed.Client``)."""

    chunk: int | None = None
    backend: str = "local"
    scheduler: object = None
    workers: int | None = None
    processes: bool = False
    working_set: float = WORKING_SET
    memory_budget: float = MEMORY_BUDGET


def split_options(options: dict, groups: tuple, what: str) -> tuple:
    """The keyword ``options`` as one instance of each dataclass of ``groups`` (their fields) and
    the rest (for the module's simulate). ``mode`` and ``options`` were for compiling a model
    file, which the caller now does: a TypeError says so."""
    for old in ("mode", "options"):
        if old in options:
            raise TypeError(f"{what} takes a generated module and no {old}=: compile the model first, e.g. "
                            "mdlsim.compiler.pipeline.load(path, mode, options)")
    rest = dict(options)
    out = []
    for group in groups:
        names = {f.name for f in fields(group)}
        out.append(group(**{k: rest.pop(k) for k in list(rest) if k in names}))
    return (*out, rest)


def sweep(module, cycle="NEDC", params=(), driver=None, *, base_params=None, progress: bool = True,
          on_chunk=None, **options) -> SweepResult:
    """Run the generated ``module`` over ``cycle`` for every parameter set of ``params`` (see
    :class:`.space.ParamSpace`) over ``base_params`` (fixed values), and return one row per set,
    in product order.

    ``options``: those of :class:`.context.SweepSettings` (dt, t_end, gear, schedule, idle_flow,
    density, metrics: the metric columns to compute, None for all) and of :class:`Execution`
    (chunk, backend, scheduler, workers, processes, working_set, memory_budget); any other keyword
    goes to the module's simulate (e.g. method). ``on_chunk(item, outcome)``: called as each chunk
    completes (dask: as each task completes), with the plan's ``(rows, schedule key)`` and ``(metrics,
    errors, wall time)``.
    """
    check_module(module)
    settings, execution, simulate_options = split_options(options, (SweepSettings, Execution), "sweep()")
    if execution.backend not in ("local", "dask"):
        raise SweepError(f"backend must be 'local' or 'dask', not {execution.backend!r}")
    if settings.dt <= 0 or not math.isfinite(settings.dt):
        raise SweepError(f"dt must be a positive number of seconds, not {settings.dt!r}")
    space = ParamSpace.parse(params, base_params)
    space.validate(module)
    ctx = prepare(module, cycle, driver, space, settings, simulate_options)
    ctx.metrics = asked_metrics(settings.metrics)
    n = len(space)
    ctx.compiled = n >= COMPILED_SETS
    chunk = execution.chunk
    if chunk is None:
        chunk = auto_chunk(module, ctx, n, execution.working_set, execution.memory_budget)
    chunk = int(chunk)
    if chunk < 1:
        raise SweepError(f"chunk must be at least 1, not {chunk}")
    plan = plan_chunks(space.columns() if ctx.schedule_keys else {}, n, ctx.schedule_keys, chunk)
    info = {"model": module.MODEL, "mode": module.MODE, "cycle": ctx.cycle.name, "driver": ctx.driver_spec,
            "space": space.describe(), "backend": execution.backend, "chunk": chunk, "n_chunks": len(plan),
            "dt": settings.dt, "n_times": int(ctx.t.size)}
    bar = Progress(n, label=f"sweep {module.MODEL}", announce="sets") if progress else None
    job = backends.Job(module, ctx, space, plan, bar, on_chunk)
    started = _time.perf_counter()
    try:
        outcomes, used = _run(job, execution, info)
    finally:
        if job.bar is not None:
            job.bar.close()
    info["wall_time"] = _time.perf_counter() - started
    info["workers"] = used
    metric_columns, errors = assemble(plan, outcomes, n)
    return SweepResult(space.names, {**space.columns(), **metric_columns}, errors, dict(space.base), info)


def _run(job, execution: Execution, info: dict):
    """``(outcomes per chunk, workers used)`` on the chosen backend."""
    if execution.backend == "dask":
        return backends.run_dask(job, execution.scheduler, execution.workers)
    if execution.processes:
        info["backend"] = "local (processes)"
        return backends.run_processes(job, execution.workers)
    return backends.run_local(job, execution.workers)
