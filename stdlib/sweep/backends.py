"""Where the chunks of a sweep run: in turn or on threads, on forked processes, on dask workers.

Every backend runs each chunk as :func:`.runs.run_chunk` does (one vectorised call on the same
data), so with the same chunking the rows are bit-identical whichever runs them.

- local: the chunks in turn, or on ``workers`` threads that share the module (it keeps no state);
- processes (POSIX ``fork``): ``workers`` worker processes of this machine inherit the module and
  the prepared context and send back only the rows;
- dask: a task is a run of consecutive chunks (a few tasks per worker, at least
  ``MIN_TASK_ROWS`` sets each, so that the scheduler's overhead per task does not show); the
  prepared context is broadcast to the workers once, and every worker imports the module from
  its source text (:class:`.context.ModuleSource`).
"""
from __future__ import annotations

import math
import os
import uuid
from dataclasses import dataclass

from .context import Context, ModuleSource, schedule_for
from .runs import run_chunk
from .space import ParamSpace, SweepError

TASKS_PER_WORKER = 4      # dask: tasks per worker (each a run of consecutive chunks)
MIN_TASK_ROWS = 32        # dask: parameter sets per task at least
DASK_WORKERS = 2          # dask: worker processes of a local cluster by default
#: forked processes: chunks sent per call, at most, and calls per worker at least
MAX_CHUNKS_PER_CALL = 64
CALLS_PER_WORKER = 8


@dataclass
class Job:
    """What a backend runs: the module, the prepared context, the space, the chunk plan
    (row indices, schedule key), and the progress bar (or None)."""

    module: object
    ctx: Context
    space: ParamSpace
    plan: list
    bar: object = None
    #: called with (plan item, outcome) as each chunk completes, in plan order (dask: as each task
    #: completes, its chunks in plan order); rows written as they complete survive a failure or an
    #: interrupt of the rest
    on_chunk: object = None

    def prepare_schedules(self) -> None:
        """The schedule-dependent known inputs, computed here once (they are filled in lazily),
        before threads share the context or processes copy it."""
        for _, key in self.plan:
            if key is not None:
                schedule_for(self.module, self.ctx, key)

    def task(self, item):
        rows, key = item
        return run_chunk(self.module, self.ctx, self.space.columns(rows), key)


def run_local(job: Job, workers: int | None):
    """``(outcomes per chunk, threads used)``: the chunks in turn, or on ``workers`` threads."""
    n_workers = max(1, min(int(workers or 1), len(job.plan)))
    if n_workers == 1:
        return _collect(job, map(job.task, job.plan)), 1
    from concurrent.futures import ThreadPoolExecutor
    job.prepare_schedules()
    with ThreadPoolExecutor(n_workers, thread_name_prefix="mdlsim-sweep") as pool:
        return _collect(job, pool.map(job.task, job.plan)), n_workers


def _collect(job: Job, results) -> list:
    outcomes, done = [], 0
    for item, out in zip(job.plan, results):
        outcomes.append(out)
        if job.on_chunk is not None:
            job.on_chunk(item, out)
        done += len(item[0])
        if job.bar is not None:
            job.bar.update(done)
    return outcomes


#: what forked sweep workers inherit (set in the parent just before the fork)
_FORKED = None


def _forked_task(item):
    return _FORKED.task(item)


def run_processes(job: Job, workers: int | None):
    """``(outcomes per chunk, processes used)``: the chunks on forked worker processes of this
    machine; each inherits the module and the prepared context and returns the metrics of its
    chunks."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    global _FORKED
    if "fork" not in mp.get_all_start_methods():
        raise SweepError("processes=True needs the 'fork' start method (Linux, macOS); "
                         "use threads (workers=N) or the dask backend here")
    n_workers = max(1, min(int(workers or (os.cpu_count() or 1)), len(job.plan)))
    job.prepare_schedules()
    _FORKED = job
    pool = ProcessPoolExecutor(n_workers, mp_context=mp.get_context("fork"), initializer=_die_with_parent,
                               initargs=(os.getpid(),))
    try:
        per = max(1, min(MAX_CHUNKS_PER_CALL, len(job.plan) // (CALLS_PER_WORKER * n_workers)))
        outcomes = _collect(job, pool.map(_forked_task, job.plan, chunksize=per)), n_workers
    except BaseException:
        # an interrupt or a failure: the workers stop now (shutting down would wait for every chunk)
        pool.shutdown(wait=False, cancel_futures=True)
        for process in list(getattr(pool, "_processes", {}).values()):
            process.terminate()
        raise
    finally:
        _FORKED = None
    pool.shutdown()
    return outcomes


#: prctl's option that sends a signal to a process when its parent ends (Linux)
PR_SET_PDEATHSIG = 1


def _die_with_parent(parent: int) -> None:
    """In a forked worker: end with the parent, even a parent killed by SIGKILL (Linux's
    PR_SET_PDEATHSIG), so that no worker is left running under PID 1."""
    import ctypes
    import signal
    try:
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except (OSError, AttributeError):      # not Linux: the pool's own end-of-parent check only
        return
    if os.getppid() != parent:             # the parent ended before the call above
        os._exit(1)


def _import_dask():
    try:
        import dask  # noqa: F401
        from dask import distributed
    except ImportError as err:
        raise SweepError("the dask backend needs dask.distributed, an optional extra of mdlsim: "
                         "pip install 'mdlsim[dask]'" + (f" ({err})" if str(err) else "")) from None
    return distributed


def local_cluster(distributed, n_workers: int):
    """A LocalCluster of worker processes on loopback. Its workers do not get dask's default
    ``MALLOC_TRIM_THRESHOLD_=65536``: setting it switches off glibc's adaptive mmap threshold, so
    every temporary above 128 kB is mapped and faulted in afresh, which slows NumPy loops on
    cycle-sized arrays several times (bench/results/sweep.md)."""
    import dask
    env = {k: v for k, v in (dask.config.get("distributed.nanny.pre-spawn-environ", None) or {}).items()
           if k != "MALLOC_TRIM_THRESHOLD_"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
        return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, host="127.0.0.1")


def run_dask(job: Job, scheduler, workers: int | None):
    """``(outcomes per chunk, workers)``: the chunks as tasks of dask workers; ``scheduler``: None
    (a local cluster of ``workers`` processes, closed afterwards), an address tcp://HOST:PORT, or
    a ``dask.distributed.Client``."""
    distributed = _import_dask()
    source = ModuleSource.of(job.module)
    cluster = client = None
    own = False
    try:
        if scheduler is None:
            cluster = local_cluster(distributed, workers or DASK_WORKERS)
            client, own = distributed.Client(cluster), True
        else:
            client, own = _client(distributed, scheduler)
        job.prepare_schedules()      # (they travel with the context)
        return _run_tasks(job, distributed, client, source)
    finally:
        if own and client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


def _client(distributed, scheduler):
    """``(client, whether this sweep owns it)`` for a given scheduler address or client."""
    if isinstance(scheduler, distributed.Client):
        return scheduler, False
    if isinstance(scheduler, str):
        try:
            return distributed.Client(scheduler, timeout="20s"), True
        except (OSError, TimeoutError) as err:
            raise SweepError(f"cannot connect to the dask scheduler at {scheduler}: {err}") from None
    raise SweepError(f"scheduler must be None, an address tcp://HOST:PORT or a dask Client, not {scheduler!r}")


def _run_tasks(job: Job, distributed, client, source: ModuleSource):
    plan = job.plan
    n_workers = len(client.scheduler_info().get("workers", {})) or None
    ctx_future = client.scatter(job.ctx, broadcast=True, hash=False)   # a key of its own per sweep
    tag = uuid.uuid4().hex
    per_task = max(1, math.ceil(len(plan) / (TASKS_PER_WORKER * (n_workers or 1))),
                   math.ceil(MIN_TASK_ROWS / max(1, len(plan[0][0]))) if plan else 1)
    groups = [list(range(a, min(a + per_task, len(plan)))) for a in range(0, len(plan), per_task)]
    futures = [client.submit(_run_chunks_remote, source, ctx_future,
                             [(job.space.columns(plan[k][0]), plan[k][1]) for k in g], key=f"mdlsim-sweep-{tag}-{j}")
               for j, g in enumerate(groups)]
    index = {f.key: j for j, f in enumerate(futures)}
    outcomes = [None] * len(plan)
    done = 0
    try:
        for fut in distributed.as_completed(futures):
            g = groups[index[fut.key]]
            for k, out in zip(g, fut.result()):
                outcomes[k] = out
                done += len(plan[k][0])
                if job.on_chunk is not None:      # (as each task completes: its chunks in plan order)
                    job.on_chunk(plan[k], out)
            if job.bar is not None:
                job.bar.update(done)
    except BaseException:
        # an interrupt or a failure: the tasks not done stop (on a scheduler shared with others too);
        # the rows handed to on_chunk so far are the caller's to keep
        client.cancel(futures)
        raise
    return outcomes, n_workers


def _run_chunks_remote(source: ModuleSource, ctx: Context, chunks):
    """A dask task: the module from its source (once per worker), consecutive chunks, each one
    vectorised call exactly as the local backend runs it (so the rows are bit-identical)."""
    module = source.load()
    return [run_chunk(module, ctx, columns, key) for columns, key in chunks]
