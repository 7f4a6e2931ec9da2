"""Design-space exploration: batched parameter sweeps over a drive cycle, and objectives for
optimisation loops (issue 7; thesis section 5.3.2: the 5^5 = 3125-run gear-ratio sweep).

Public API::

    space = ParamSpace.parse(["i[1]=11.8:14.5:5", "r=0.3,0.45"], base={"m": 1500})
    res = sweep(module_or_path, "NEDC", space, driver="smooth:a=2", dt=0.1,
                chunk=None, backend="local" | "dask", scheduler=None, progress=True)
    res.to_csv("out.csv"); print(res.top(10).table()); res["fuel_l_per_100km"]

    objective = CycleObjective("models/BasicPowertrainFlat.mdl", "NEDC", "smooth:a=2",
                               names=["i[1]", "i[2]"], metric="fuel_l_per_100km")
    objective([13.0, 6.8])              # a float (the metric) carrying every metric: ev["distance_km"]
    objective.batch(X)                  # a SweepResult, one row per row of X (vectorised)
    scipy.optimize.minimize(objective, x0, method="Nelder-Mead")

**Parameter space.** ``name=values`` with values a comma-separated list of numbers and
``start:stop:count`` ranges (``np.linspace``: both ends included), e.g. ``r=0.3,0.45``,
``m=1100:1700:7``, ``i[2]=6.0:7.5:5`` (an element of the array parameter ``i``, 1-based as in the
model). The sweep runs the Cartesian product in :func:`itertools.product` order: the first
parameter varies slowest, the last fastest.

**Local backend.** The product is cut into chunks; each chunk is ONE call of the module's
``simulate`` with parameter arrays of shape ``(chunk,)``: one vectorised pass for algebraic
inverse models, one batched all-at-once BDF2 solve for stable zero dynamics (forward modules
loop over the batch inside ``simulate``: one scipy run each). The cycle is smoothed once (Y_d is
computed once and reused by every chunk), the gear schedule is computed once, the tolerance band
and the cycle on the grid are computed once, and the metrics are evaluated for the whole chunk at
once (``_batch_metrics``). The automatic chunk size is derived from a measurement: one probe run
of two parameter sets under ``tracemalloc`` gives the peak bytes per parameter set, and a chunk
holds as many sets as fit into ``working_set`` bytes (default 4 MB, where the measured
throughput is best: the temporaries stay in the caches; on NEDC's 0.1 s grid one set already
needs 2.6 MB, so a chunk is one set there, a whole-grid vector pass), never more than ``memory_budget``
(default 256 MB, capped at a quarter of the machine's RAM). ``workers=N`` runs the chunks on N
threads, which share the generated module (it keeps no state between calls); the default is one: measured on this
2-core machine, two threads were no faster (each NumPy pass over one set's 11 801 points takes
microseconds, and the interpreter holds the GIL between the passes), so several cores are used
through processes: ``processes=True`` (``mdlc sweep --processes``) forks ``workers`` (default: one
per core) worker processes on this machine, which inherit the prepared cycle and module and send
back only the rows; the dask backend for a cluster. An algebraic inverse model runs its compiled
loop (numba, ``mdlsim.stdlib.fastode.use_compiled_inverse``) for the chunks of one set (the automatic
chunk on NEDC's 0.1-s grid) of a sweep of at least ``COMPILED_SETS`` sets and in
``CycleObjective`` (the NumPy passes in smaller sweeps: numba's compile would cost more than it
saves); the rows agree to 1e-12 either way.

**Gear schedule.** A model with the known input ``gear`` takes the cycle's prescribed schedule
(NEDC carries one: it does not depend on any parameter, so sweeping ``r`` or ``i[k]`` leaves it
unchanged). Where the gear comes from the shift strategy (``gear="shift"``, or a cycle without a
schedule, e.g. FTP-75), the strategy reads the ratios ``i[1]..i[5]`` and the wheel radius ``r``:
when one of those is swept, the product is grouped by their values, each group gets its own
schedule (computed once per group) and is chunked separately (vectorised over the other swept
parameters); rows keep the product order. ``schedule="fixed"`` instead computes the schedule once
at the base parameters for every row (an approximation: the strategy does not follow the swept
ratios).

**Dask backend.** ``backend="dask"``: with ``scheduler=None`` a ``LocalCluster`` (processes,
``workers`` = 2 by default, loopback) is started and closed afterwards; ``scheduler="tcp://HOST:PORT"``
connects to a running scheduler (a ``dask.distributed.Client`` may also be passed). The chunks
are the local backend's, each one vectorised call; a task is a run of consecutive chunks (a few
tasks per worker, at least 32 sets each, so that the scheduler's overhead per task does not
show); the prepared context (grid, Y_d, schedules, band) is broadcast to the workers once, and
every worker loads the compiled module itself through
``mdlsim.compiler.pipeline.load(path, mode, options)`` (the model file's path and the options are sent,
never the module object), so they share the on-disk cache. With the same chunking the results
are bit-identical to the local backend's. Dask is an optional extra: ``pip install 'mdlsim[dask]'``.
On a cluster of your own, start the workers without dask's default ``MALLOC_TRIM_THRESHOLD_``
(config ``distributed.nanny.pre-spawn-environ``): with it, glibc maps and faults in every
temporary above 128 kB afresh, and the NumPy loops run several times slower (see
:func:`_local_cluster`, which does this for the cluster it starts).

**Determinism.** A generated module keeps no state between calls: every simulate call starts
its Newton solves from the module's start values (warm starts live only inside one call), so a
row's numbers do not depend on which chunks ran before it, on which thread or worker, and an
objective returns the numbers a fresh ``mdlc simulate --set`` prints.

**Metrics per row** (:data:`METRICS`): fuel consumption in l/100 km (idle flow 0.15 g/s and
density 0.745 kg/l by default; only for models with a fuel-flow output), distance, tracking error
against the unsmoothed cycle (RMS, max, km/h), the share of time outside the ±2 km/h ±1 s band,
infeasibility as ``run_cycle``'s summary reports it (the number of stretches where an input or a
state leaves its [min, max], :func:`mdlsim.stdlib.metrics.infeasible_stretches`, and in forward runs
where the driver holds an input at a limit while the speed leaves the band; their total duration
as the sum of last-minus-first sample times; a 0/1 ``feasible`` flag) and the wall time (the chunk's, divided by its rows).
The formulas are those of :mod:`mdlsim.stdlib.metrics`, applied along the batch axis.
"""
from __future__ import annotations

import csv
import math
import os
import re
import time as _time
import tracemalloc
import uuid
from dataclasses import dataclass, field
from difflib import get_close_matches
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from .cycles import Cycle, as_signal
from . import metrics as _metrics
from .metrics import FUEL_DENSITY, IDLE_FLOW, _weights, limit_tolerance, tolerance_band, trapezoid_rows

__all__ = ["SweepError", "ParamAxis", "ParamSpace", "parse_values", "parse_param", "sweep",
           "SweepResult", "CycleObjective", "Evaluation", "METRICS"]

#: metric columns, in CSV order (after the swept parameters); "lower is better" for top()
METRICS = ("fuel_l_per_100km", "distance_km", "tracking_rms_kmh", "tracking_max_kmh",
           "outside_band_pct", "infeasible_stretches", "infeasible_s", "feasible", "wall_time_s")
_INT_METRICS = ("infeasible_stretches", "feasible")
_SHIFT_PARAMETERS = ("r", "i[1]", "i[2]", "i[3]", "i[4]", "i[5]")   # what known_inputs' strategy reads

COMPILED_SETS = 200       # sweeps of at least this many sets run an algebraic inverse's compiled loop
WORKING_SET = 4e6         # bytes per chunk where the throughput is best (measured: bench/bench_sweep.py)
MEMORY_BUDGET = 256e6     # hard upper bound of a chunk's peak memory
TASKS_PER_WORKER = 4      # dask: tasks per worker (each a run of consecutive chunks)
MIN_TASK_ROWS = 32        # dask: parameter sets per task at least


class SweepError(ValueError):
    """A bad sweep specification (parameter names, values, ranges, backend)."""


# ============================================================================ parameter space

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _number(text: str, where: str) -> float:
    s = text.strip()
    if not re.fullmatch(_NUMBER, s):
        raise SweepError(f"{where}: {s!r} is not a number")
    value = float(s)
    if not math.isfinite(value):
        raise SweepError(f"{where}: {s!r} is not a finite number")
    return value


def parse_values(spec: str, name: str = "") -> tuple[float, ...]:
    """``"0.3,0.45"`` → (0.3, 0.45); ``"1100:1700:7"`` → 7 values from 1100 to 1700 inclusive;
    items of both kinds may be mixed, separated by commas."""
    where = f"--param {name}={spec}" if name else f"values {spec!r}"
    if not isinstance(spec, str) or not spec.strip():
        raise SweepError(f"{where}: no values (expected a list a,b,c or a range start:stop:count)")
    values: list[float] = []
    for item in spec.split(","):
        item = item.strip()
        if not item:
            raise SweepError(f"{where}: empty item in the list")
        if ":" in item:
            parts = item.split(":")
            if len(parts) != 3:
                raise SweepError(f"{where}: a range is start:stop:count, got {item!r}")
            start, stop = _number(parts[0], where), _number(parts[1], where)
            c = parts[2].strip()
            if not re.fullmatch(r"\+?\d+", c):
                raise SweepError(f"{where}: the count of {item!r} must be a whole number, got {c!r}")
            count = int(c)
            if count < 1:
                raise SweepError(f"{where}: the count of {item!r} must be at least 1")
            if count == 1 and start != stop:
                raise SweepError(f"{where}: a range from {parts[0].strip()} to {parts[1].strip()} needs a "
                                 "count of at least 2 (both ends are included)")
            values.extend(float(v) for v in np.linspace(start, stop, count))
        else:
            values.append(_number(item, where))
    return tuple(values)


@dataclass(frozen=True)
class ParamAxis:
    """One swept parameter: its name (``"i[2]"`` for an array element) and its values."""

    name: str
    values: tuple[float, ...]
    spec: str = ""

    def __len__(self) -> int:
        return len(self.values)


def _normalise_name(name: str) -> str:
    name = name.strip()
    m = re.fullmatch(r"([A-Za-z_][\w.]*)\s*\[\s*(\d+)\s*\]", name)
    return f"{m.group(1)}[{int(m.group(2))}]" if m else name


def parse_param(text: str) -> ParamAxis:
    """``"name=values"`` (see :func:`parse_values`) → :class:`ParamAxis`."""
    name, eq, spec = str(text).partition("=")
    if not eq or not name.strip():
        raise SweepError(f"--param {text}: expected name=values, e.g. r=0.3,0.45 or i[2]=6.0:7.5:5")
    name = _normalise_name(name)
    return ParamAxis(name, parse_values(spec, name), spec.strip())


def _check_name(name: str, parameters: Mapping, model: str, what: str = "--param") -> None:
    if name in parameters:
        return
    elements = sorted((k for k in parameters if k.startswith(name + "[")),
                      key=lambda k: int(re.sub(r"\D", "", k[len(name):]) or 0))
    if elements:
        raise SweepError(f"{what} {name}: {name} is an array parameter of {model}; sweep its elements "
                         f"{elements[0]} .. {elements[-1]} (e.g. {elements[0]}=...)")
    m = re.fullmatch(r"(.+)\[(\d+)\]", name)
    if m and any(k.startswith(m.group(1) + "[") for k in parameters):
        n = sum(1 for k in parameters if k.startswith(m.group(1) + "["))
        raise SweepError(f"{what} {name}: {m.group(1)} has elements {m.group(1)}[1] .. {m.group(1)}[{n}]")
    hint = get_close_matches(name, list(parameters), n=1)
    more = f" (did you mean {hint[0]!r}?)" if hint else ""
    raise SweepError(f"{what} {name}: {model} has no parameter {name!r}{more}")


@dataclass(frozen=True)
class ParamSpace:
    """The Cartesian product of the axes' values (itertools.product order), over ``base`` values."""

    axes: tuple[ParamAxis, ...]
    base: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def parse(cls, params, base: Mapping[str, float] | None = None) -> "ParamSpace":
        """From ``"name=values"`` strings, :class:`ParamAxis` objects, or a mapping name → values
        (a spec string, a number or a sequence of numbers)."""
        if isinstance(params, ParamSpace):
            return cls(params.axes, {**params.base, **dict(base or {})})
        axes: list[ParamAxis] = []
        items = params.items() if isinstance(params, Mapping) else params
        for item in items:
            if isinstance(item, ParamAxis):
                axes.append(item)
            elif isinstance(item, str):
                axes.append(parse_param(item))
            else:
                name, values = item
                name = _normalise_name(str(name))
                if isinstance(values, str):
                    axes.append(ParamAxis(name, parse_values(values, name), values))
                else:
                    vals = tuple(float(v) for v in np.atleast_1d(np.asarray(values, dtype=float)))
                    if not vals:
                        raise SweepError(f"parameter {name}: no values")
                    if not all(math.isfinite(v) for v in vals):
                        raise SweepError(f"parameter {name}: values must be finite")
                    axes.append(ParamAxis(name, vals))
        seen = set()
        for ax in axes:
            if ax.name in seen:
                raise SweepError(f"--param {ax.name}: given twice (give all its values in one --param)")
            seen.add(ax.name)
        base = {_normalise_name(k): float(v) for k, v in dict(base or {}).items()}
        both = seen & set(base)
        if both:
            name = sorted(both)[0]
            raise SweepError(f"--set {name}: {name} is also swept (--param); give it once")
        return cls(tuple(axes), base)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(ax.name for ax in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(ax) for ax in self.axes)

    def __len__(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64)) if self.axes else 1

    def validate(self, module) -> None:
        """Every swept and fixed name must be a parameter of ``module`` (with a did-you-mean)."""
        model = getattr(module, "MODEL", "the model")
        for ax in self.axes:
            _check_name(ax.name, module.PARAMETERS, model)
        for name in self.base:
            _check_name(name, module.PARAMETERS, model, "--set")

    def columns(self, rows=None) -> dict[str, np.ndarray]:
        """Parameter columns (name → values) for the row indices ``rows`` (default: all rows)."""
        rows = np.arange(len(self)) if rows is None else np.asarray(rows, dtype=np.int64)
        if not self.axes:
            return {}
        idx = np.unravel_index(rows, self.shape)
        return {ax.name: np.asarray(ax.values, dtype=float)[k] for ax, k in zip(self.axes, idx)}

    def describe(self) -> str:
        return " x ".join(f"{ax.name} ({len(ax)})" for ax in self.axes) or "(no swept parameter)"


# ============================================================================ the prepared run

@dataclass(frozen=True)
class ModelRef:
    """What a dask worker needs to load the compiled module itself (picklable): the model file's
    path, the mode, the compiler options, and the source hash of the client's module (a worker
    whose file differs is an error, not a silently different model)."""

    path: str
    mode: str
    options: object = None
    sha256: str = ""

    def load(self):
        """The module, through the compiler's cache; kept per process for the same source hash."""
        from mdlsim.compiler.pipeline import Options, load
        key = (self.path, self.mode, self.options, self.sha256)
        mod = _LOADED.get(key)
        if mod is None:
            mod = load(self.path, self.mode, self.options if self.options is not None else Options())
            got = (getattr(mod, "SOURCE", None) or {}).get("sha256", "")
            if self.sha256 and got != self.sha256:
                raise SweepError(f"{self.path} on this worker is not the client's model file "
                                 f"(sha256 {got[:12]}... here, {self.sha256[:12]}... on the client)")
            _LOADED[key] = mod
        return mod


_LOADED: dict = {}     # on dask workers: (path, mode, options, sha256) -> module


@dataclass
class _Context:
    """Everything a chunk run needs besides the module: computed once, picklable (no module)."""

    model: str
    mode: str
    cycle: Cycle
    driver_spec: str
    driver: object                      # forward: the PID driver bound to the cycle; inverse: None
    t: np.ndarray
    Y: dict | None                      # inverse: Y_d, computed once
    known: dict                         # the default known inputs (gear schedule)
    schedule_keys: tuple[str, ...]      # parameters the schedule depends on (swept ones)
    schedules: dict                     # key tuple -> known inputs, for schedule-dependent sweeps
    base: dict                          # fixed parameter values (over the model's defaults)
    speed: str
    fuel: str | None
    input_limits: dict                  # inputs' and states' (min, max), as run_cycle checks them
    inputs: tuple
    idle_flow: float
    density: float
    vc: np.ndarray                      # the unsmoothed cycle on the grid
    weights: np.ndarray
    band: tuple                         # (low, high) of the tolerance band on the grid
    options: dict = field(default_factory=dict)   # extra keyword arguments of simulate
    compiled: bool = False              # an algebraic inverse on its compiled loop (numba) for every row

    def known_for(self, key) -> dict:
        return self.schedules.get(key, self.known) if key is not None else self.known


def _module_of(module_or_path, mode: str, options):
    """The module (compiled, or from the cache) and the reference dask workers load it by."""
    from mdlsim.compiler.pipeline import Options, load
    options = options if options is not None else Options()
    if isinstance(module_or_path, (str, os.PathLike)):
        path = str(Path(module_or_path).resolve())
        module = load(path, mode, options)
    else:
        module = module_or_path
        src = getattr(module, "SOURCE", {}) or {}
        path = str(Path(src["file"]).resolve()) if src.get("file") and Path(src["file"]).is_file() else None
        if path is None:
            return module, None
        mode = module.MODE
    sha = (getattr(module, "SOURCE", None) or {}).get("sha256", "")
    return module, ModelRef(path, mode, options, sha)


def _prepare(module, cycle, driver, space: ParamSpace | None, dt: float, t_end, gear: str, schedule: str,
             idle_flow: float, density: float, options: dict) -> _Context:
    from .simulation import (DEFAULT_FORWARD_DRIVER, DEFAULT_INVERSE_DRIVER, PIDDriver, _driver, as_cycle,
                             fuel_output, known_inputs, reference, speed_output, time_grid)
    cyc = as_cycle(cycle)
    t = time_grid(cyc, dt, t_end)
    base = dict(space.base) if space is not None else {}
    swept = space.names if space is not None else ()
    if module.MODE == "inverse":
        spec = driver or DEFAULT_INVERSE_DRIVER
        drv = _driver(spec, "inverse")
        Y = reference(module, cyc, t, drv)
        fwd_driver = None
    else:
        spec = driver or DEFAULT_FORWARD_DRIVER
        drv = _driver(spec, "forward")
        if isinstance(drv, PIDDriver):
            drv = drv.with_cycle(cyc)
            if drv.output not in module.OUTPUTS:
                drv = PIDDriver(**{**drv.__dict__, "output": speed_output(module)})
        Y, fwd_driver = None, drv
    params = dict(module.PARAMETERS)
    params.update(base)
    known = known_inputs(module, cyc, t, params, gear)
    uses_strategy = "gear" in module.KNOWN and (gear != "auto" or cyc.gear is None)
    keys = tuple(n for n in swept if n in _SHIFT_PARAMETERS) if uses_strategy and schedule == "auto" else ()
    if schedule not in ("auto", "fixed"):
        raise SweepError(f"schedule must be 'auto' or 'fixed', not {schedule!r}")
    tk, vk = as_signal(cyc)
    return _Context(model=module.MODEL, mode=module.MODE, cycle=cyc, driver_spec=spec if isinstance(spec, str) else repr(spec),
                    driver=fwd_driver, t=t, Y=Y, known=known, schedule_keys=keys, schedules={}, base=base,
                    speed=speed_output(module), fuel=fuel_output(module),
                    input_limits={**module.INPUT_LIMITS, **getattr(module, "STATE_LIMITS", {})},
                    inputs=tuple(module.INPUTS), idle_flow=float(idle_flow), density=float(density),
                    vc=np.interp(t, tk, vk), weights=_weights(t), band=tolerance_band(t, cyc), options=dict(options))


def _schedule_for(module, ctx: _Context, key: tuple) -> dict:
    """Known inputs for one combination of the shift strategy's swept parameters (cached)."""
    from .simulation import known_inputs
    if key not in ctx.schedules:
        params = dict(module.PARAMETERS)
        params.update(ctx.base)
        params.update(dict(zip(ctx.schedule_keys, key)))
        ctx.schedules[key] = known_inputs(module, ctx.cycle, ctx.t, params, "shift")
    return ctx.schedules[key]


# ============================================================================ one chunk

def _chunk_params(ctx: _Context, columns: Mapping[str, np.ndarray]) -> dict:
    p = dict(ctx.base)
    p.update({k: np.asarray(v, dtype=float) for k, v in columns.items()})
    return p


def _simulate(module, ctx: _Context, p: dict, known: dict, compiled: bool):
    """One call of the module's simulate (batched when ``p`` holds arrays); ``compiled``: an
    inverse model runs its compiled flavour (numba) where it has one, else its NumPy passes.
    Every call starts from the module's start values (the generated code keeps no state)."""
    if ctx.mode == "inverse":
        return module.simulate(ctx.t, ctx.Y, p=p, w=known, **_inverse_options(ctx.options, compiled))
    cyc, t = ctx.cycle, ctx.t
    x0 = np.array(module.initial_state(p), dtype=float)
    n_batch = next((np.size(v) for v in p.values() if np.ndim(v) == 1), None)
    if n_batch is not None and x0.ndim == 1:
        x0 = np.repeat(x0[:, None], n_batch, axis=1)
    if ctx.speed in module.STATES:
        x0[module.STATES.index(ctx.speed)] = float(cyc.speed(t[0]))
    opts = dict(ctx.options)
    return module.simulate(t, ctx.driver, p=p, x0=opts.pop("x0", x0), w=known, **opts)


def _inverse_options(options: dict, compiled: bool) -> dict:
    """The inverse simulate's keyword arguments with the solver ``method`` that runs (or keeps off)
    the compiled flavour for this call; a method the user named other than BDF2 stays."""
    method = options.get("method")
    if method not in (None, "bdf2"):
        return options
    return {**options, "method": "compiled" if compiled else "numpy"}


def _batch_metrics(ctx: _Context, result, n: int) -> dict[str, np.ndarray]:
    """The :mod:`mdlsim.stdlib.metrics` measures of every run of a (batch) result, along the batch axis."""
    t = ctx.t
    N = t.size
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.asarray(result[ctx.speed], dtype=float).reshape(n, N)
        out: dict[str, np.ndarray] = {}
        w = ctx.weights
        dist = trapezoid_rows(v, w)
        if ctx.fuel is not None:
            flow = np.maximum(np.asarray(result[ctx.fuel], dtype=float).reshape(n, N), ctx.idle_flow)
            litres = trapezoid_rows(flow, w) / ctx.density
            fuel = litres / (dist / 1000.0) * 100.0
            out["fuel_l_per_100km"] = np.where(dist > 0, fuel, np.nan)
        out["distance_km"] = dist / 1000.0
        dev = v - ctx.vc
        out["tracking_rms_kmh"] = np.sqrt(np.sum(w * dev**2, axis=-1) / np.sum(w)) * 3.6
        out["tracking_max_kmh"] = np.max(np.abs(dev), axis=-1) * 3.6
        low, high = ctx.band
        outside = (v < low) | (v > high)
        out["outside_band_pct"] = 100 * (np.sum(w * outside, axis=-1) / np.sum(w))
    rows, starts, lengths = [], [], []
    saturated = getattr(_metrics, "saturated_stretches", None) if ctx.mode == "forward" else None
    for name, (lo, hi) in ctx.input_limits.items():
        try:
            u = np.asarray(result[name], dtype=float).reshape(n, N)
        except KeyError:
            continue
        for limit, above in ((hi, True), (lo, False)):
            if limit is None:
                continue
            padded = np.zeros((n, N + 2), dtype=np.int8)
            inner = padded[:, 1:-1].view(bool)
            tol = limit_tolerance(u, limit, axis=1)[:, None]     # as metrics.infeasible_stretches
            np.greater(u, limit + tol, out=inner) if above else np.less(u, limit - tol, out=inner)
            if not inner.any():
                continue
            # row-major nonzeros of the edges alternate: a stretch's start, the sample after its end
            r, c = np.nonzero(np.diff(padded, axis=1))
            rows.append(r[0::2])
            starts.append(t[c[0::2]])
            lengths.append(t[c[1::2] - 1] - t[c[0::2]])
        if saturated is not None and name in ctx.inputs:
            # forward runs: the driver holds the input at a limit while the speed leaves the band
            # (mdlsim.stdlib.metrics.saturated_stretches, row by row: one scipy run per row anyway)
            for k in range(n):
                found = saturated(t, u[k], name, v[k] - ctx.vc, lo, hi)
                rows.append(np.full(len(found), k, dtype=np.int64))
                starts.append(np.array([f.t_start for f in found], dtype=float))
                lengths.append(np.array([f.t_end - f.t_start for f in found], dtype=float))
    if rows:
        r = np.concatenate(rows)
        s = np.concatenate(starts)
        d = np.concatenate(lengths)
        order = np.lexsort((s, r))                   # per row by start time, as summarize sorts them
        count = np.bincount(r, minlength=n)
        duration = np.bincount(r[order], weights=d[order], minlength=n)
    else:
        count = np.zeros(n, dtype=np.int64)
        duration = np.zeros(n)
    out["infeasible_stretches"] = count.astype(np.int64)
    out["infeasible_s"] = duration.astype(float)
    out["feasible"] = (count == 0).astype(np.int64)
    return out


def _nan_metrics(ctx: _Context, n: int) -> dict[str, np.ndarray]:
    out = {k: np.full(n, np.nan) for k in METRICS if k not in _INT_METRICS and k != "wall_time_s"}
    if ctx.fuel is None:
        out.pop("fuel_l_per_100km")
    out["infeasible_stretches"] = np.full(n, -1, dtype=np.int64)
    out["feasible"] = np.zeros(n, dtype=np.int64)
    return out


def _run_chunk(module, ctx: _Context, columns: Mapping[str, np.ndarray], key=None):
    """Metrics (name → array (n,)) and errors (local row → message) for one chunk of rows:
    one batched simulate; if it fails, the rows one at a time, so that one bad set fails alone."""
    n = len(next(iter(columns.values()))) if columns else 1
    known = _schedule_for(module, ctx, key) if key is not None else ctx.known
    started = _time.perf_counter()
    errors: dict[int, str] = {}
    try:
        res = _simulate(module, ctx, _chunk_params(ctx, columns), known, ctx.compiled)
        metrics = _batch_metrics(ctx, res, n)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as err:
        if n == 1:
            metrics, errors = _nan_metrics(ctx, 1), {0: _message(err)}
        else:
            metrics = _nan_metrics(ctx, n)
            for k in range(n):
                m_k, e_k, _ = _run_chunk(module, ctx, {c: v[k:k + 1] for c, v in columns.items()}, key)
                for name, arr in m_k.items():
                    metrics[name][k] = arr[0]
                if e_k:
                    errors[k] = e_k[0]
    wall = _time.perf_counter() - started
    return metrics, errors, wall


def _message(err: BaseException) -> str:
    return f"{type(err).__name__}: {err}" if not str(err) else str(err).splitlines()[0]


def _run_chunks_remote(ref: ModelRef, ctx: _Context, chunks):
    """A dask task: load the module (from the shared cache), run consecutive chunks, each one
    vectorised call exactly as the local backend runs it (so the rows are bit-identical)."""
    module = ref.load()
    return [_run_chunk(module, ctx, columns, key) for columns, key in chunks]


# ============================================================================ chunk planning

def bytes_per_run(module, ctx: _Context) -> float:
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
        res = _simulate(module, ctx, _chunk_params(ctx, cols), ctx.known, False)
        _batch_metrics(ctx, res, 2)
        peak = tracemalloc.get_traced_memory()[1] - base_mem
    except (ArithmeticError, ValueError, RuntimeError):
        peak = 64.0 * 8 * ctx.t.size * 2          # a guess: 64 arrays of the grid per set
    finally:
        if not was_tracing:
            tracemalloc.stop()
    _PROBES[key] = max(float(peak) / 2, 8.0 * ctx.t.size)
    return _PROBES[key]


_PROBES: dict = {}


def _ram_bytes() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


def auto_chunk(module, ctx: _Context, n_rows: int, working_set: float = WORKING_SET,
               memory_budget: float = MEMORY_BUDGET) -> int:
    """Rows per chunk: as many as fit into ``working_set`` bytes, at most ``memory_budget`` (and a
    quarter of the RAM); forward modules run one scipy solve per set anyway: one set per chunk."""
    if ctx.mode == "forward":
        return 1
    per = bytes_per_run(module, ctx)
    cap = min(memory_budget, _ram_bytes() / 4)
    return int(max(1, min(n_rows, working_set // per, cap // per)))


def _plan(space: ParamSpace, ctx: _Context, chunk: int) -> list[tuple[np.ndarray, tuple | None]]:
    """Chunks (row indices in product order, schedule key); grouped by the schedule's parameters."""
    n = len(space)
    if not ctx.schedule_keys:
        return [(np.arange(a, min(a + chunk, n)), None) for a in range(0, n, chunk)]
    cols = space.columns()
    keys = np.stack([cols[k] for k in ctx.schedule_keys], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    plan = []
    for g in range(len(uniq)):
        rows = np.nonzero(inverse == g)[0]
        key = tuple(float(x) for x in uniq[g])
        plan.extend((rows[a:a + chunk], key) for a in range(0, len(rows), chunk))
    plan.sort(key=lambda c: int(c[0][0]))
    return plan


# ============================================================================ the sweep

@dataclass
class SweepResult:
    """One row per parameter set, in product order: the swept parameters, then the metrics."""

    names: tuple[str, ...]
    columns: dict[str, np.ndarray]
    errors: dict[int, str] = field(default_factory=dict)
    base: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            hint = get_close_matches(name, list(self.columns), n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise KeyError(f"no column {name!r}{more}; columns: {', '.join(self.columns)}") from None

    @property
    def metric_names(self) -> tuple[str, ...]:
        return tuple(k for k in self.columns if k not in self.names)

    def row(self, k: int) -> dict:
        out = {name: self.columns[name][k].item() for name in self.columns}
        out["error"] = self.errors.get(k, "")
        return out

    def rows(self) -> list[dict]:
        return [self.row(k) for k in range(len(self))]

    def subset(self, index) -> "SweepResult":
        index = np.asarray(index, dtype=np.int64)
        errs = {j: self.errors[int(k)] for j, k in enumerate(index) if int(k) in self.errors}
        info = dict(self.info)
        info["rows"] = index
        return SweepResult(self.names, {k: v[index] for k, v in self.columns.items()}, errs, dict(self.base), info)

    def top(self, n: int = 10, key: str = "fuel_l_per_100km", descending: bool = False,
            feasible_only: bool = False) -> "SweepResult":
        """The ``n`` best rows by ``key`` (smallest first; failed rows and NaN last)."""
        if key not in self.columns:
            if key == "fuel_l_per_100km" and "tracking_rms_kmh" in self.columns:
                key = "tracking_rms_kmh"          # a model without a fuel flow output
            else:
                self[key]                        # raises with a did-you-mean
        values = np.asarray(self.columns[key], dtype=float)
        score = -values if descending else values.copy()
        score[~np.isfinite(score)] = np.inf
        candidates = np.arange(len(self))
        if feasible_only:
            candidates = candidates[np.asarray(self.columns["feasible"]) == 1]
        order = candidates[np.argsort(score[candidates], kind="stable")]
        return self.subset(order[:max(0, int(n))])

    def to_csv(self, path: str | Path) -> Path:
        """One row per parameter set; columns: the swept parameters, the metrics, ``error``."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        names = list(self.columns)
        with path.open("w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(names + ["error"])
            cols = [self.columns[n] for n in names]
            for k in range(len(self)):
                writer.writerow([_csv_value(c[k]) for c in cols] + [self.errors.get(k, "")])
        return path

    def table(self, columns: Sequence[str] | None = None) -> str:
        """A fixed-width text table of the rows (parameters, then the main metrics)."""
        columns = list(columns) if columns is not None else list(self.names) + [
            m for m in ("fuel_l_per_100km", "tracking_rms_kmh", "tracking_max_kmh", "outside_band_pct",
                        "infeasible_stretches", "infeasible_s") if m in self.columns]
        rank = self.info.get("rows")
        head = ["row"] + columns
        body = []
        for k in range(len(self)):
            r = [str(int(rank[k]) if rank is not None else k)]
            r += [_fmt(self.columns[c][k]) for c in columns]
            body.append(r)
        widths = [max(len(h), *(len(r[j]) for r in body)) if body else len(h) for j, h in enumerate(head)]
        lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
        lines += ["  ".join(v.rjust(w) for v, w in zip(r, widths)) for r in body]
        return "\n".join(lines)

    def summary(self) -> str:
        i = self.info
        n = len(self)
        lines = [f"sweep of {i.get('model', '?')} ({i.get('mode', '?')}) on {i.get('cycle', '?')}, "
                 f"driver {i.get('driver', '?')}: {n} parameter set{'s' if n != 1 else ''} "
                 f"({i.get('space', '')})"]
        if self.base:
            lines.append("fixed: " + ", ".join(f"{k}={v:g}" for k, v in self.base.items()))
        wall = i.get("wall_time")
        if wall is not None:
            nc, ch, w = i.get("n_chunks"), i.get("chunk"), i.get("workers")
            who = ("thread" if i.get("backend") == "local" else "worker") + ("s" if w != 1 else "")
            lines.append(f"backend {i.get('backend')}: {nc} chunk{'s' if nc != 1 else ''} of "
                         f"{'up to ' if nc != 1 and n % max(ch or 1, 1) else ''}{ch} set{'s' if ch != 1 else ''}"
                         f"{f', {w} {who}' if w else ''}; wall {wall:.3f} s ({1e3 * wall / max(n, 1):.3f} ms per set)")
        for name, label, unit in (("fuel_l_per_100km", "fuel", "l/100 km"),
                                  ("tracking_rms_kmh", "tracking RMS", "km/h")):
            if name in self.columns:
                v = np.asarray(self.columns[name], dtype=float)
                v = v[np.isfinite(v)]
                if v.size:
                    lines.append(f"{label}: {v.min():.4f} .. {v.max():.4f} {unit}")
        feas = int(np.sum(self.columns["feasible"])) if "feasible" in self.columns else 0
        lines.append(f"feasible (no input beyond its limits): {feas} of {n}")
        if self.errors:
            first = min(self.errors)
            lines.append(f"failed: {len(self.errors)} set(s), e.g. row {first}: {self.errors[first]}")
        return "\n".join(lines)


def _csv_value(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    return repr(float(v))


def _fmt(v) -> str:
    if isinstance(v, (np.integer, int)):
        return str(int(v))
    v = float(v)
    return "nan" if not math.isfinite(v) else f"{v:.6g}"


def _assemble(space: ParamSpace, ctx: _Context, plan, outcomes, info: dict) -> SweepResult:
    n = len(space)
    columns: dict[str, np.ndarray] = dict(space.columns())
    metrics: dict[str, np.ndarray] = {}
    errors: dict[int, str] = {}
    walls = np.zeros(n)
    for (rows, _), (m, e, wall) in zip(plan, outcomes):
        for name, arr in m.items():
            if name not in metrics:
                metrics[name] = np.zeros(n, dtype=arr.dtype)
            metrics[name][rows] = arr
        for k, msg in e.items():
            errors[int(rows[k])] = msg
        walls[rows] = wall / len(rows)
    for name in METRICS:
        if name in metrics:
            columns[name] = metrics[name]
    columns["wall_time_s"] = walls
    return SweepResult(space.names, columns, errors, dict(space.base), info)


def sweep(module, cycle="NEDC", params=(), driver=None, dt: float = 0.1, chunk: int | None = None,
          backend: str = "local", scheduler=None, progress: bool = True, *, base_params=None,
          t_end: float | None = None, gear: str = "auto", schedule: str = "auto", idle_flow: float = IDLE_FLOW,
          density: float = FUEL_DENSITY, workers: int | None = None, options=None,
          working_set: float = WORKING_SET, memory_budget: float = MEMORY_BUDGET, mode: str = "inverse",
          processes: bool = False, **simulate_options) -> SweepResult:
    """Run ``module`` (a generated module, or a model file path compiled in ``mode`` with
    ``options``) over ``cycle`` for every parameter set of ``params`` (see :class:`ParamSpace`),
    over ``base_params`` (fixed values), and return one row per set, in product order.

    ``chunk``: parameter sets per vectorised call (default: :func:`auto_chunk`); ``backend``:
    ``"local"`` (the chunks in turn, on ``workers`` threads, or with ``processes`` on ``workers``
    forked processes, default one per core) or ``"dask"``
    (``scheduler``: None for a local cluster of ``workers`` (default 2) processes, an address
    ``"tcp://HOST:PORT"``, or a ``dask.distributed.Client``); ``options``: the compiler's
    :class:`mdlsim.compiler.pipeline.Options` (sent to dask workers with the file's path).
    """
    if backend not in ("local", "dask"):
        raise SweepError(f"backend must be 'local' or 'dask', not {backend!r}")
    if dt <= 0 or not math.isfinite(dt):
        raise SweepError(f"dt must be a positive number of seconds, not {dt!r}")
    mod, ref = _module_of(module, mode, options)
    space = ParamSpace.parse(params, base_params)
    space.validate(mod)
    ctx = _prepare(mod, cycle, driver, space, dt, t_end, gear, schedule, idle_flow, density, simulate_options)
    n = len(space)
    ctx.compiled = n >= COMPILED_SETS
    if chunk is None:
        chunk = auto_chunk(mod, ctx, n, working_set, memory_budget)
    chunk = int(chunk)
    if chunk < 1:
        raise SweepError(f"chunk must be at least 1, not {chunk}")
    plan = _plan(space, ctx, chunk)
    info = {"model": mod.MODEL, "mode": mod.MODE, "cycle": ctx.cycle.name, "driver": ctx.driver_spec,
            "space": space.describe(), "backend": backend, "chunk": chunk, "n_chunks": len(plan),
            "dt": dt, "n_times": int(ctx.t.size)}
    from .progress import Progress
    bar = Progress(n, label=f"sweep {mod.MODEL}") if progress else None
    started = _time.perf_counter()
    try:
        if backend == "local":
            if processes:
                outcomes, used = _run_processes(mod, ctx, space, plan, workers, bar)
                info["backend"] = "local (processes)"
            else:
                outcomes, used = _run_local(mod, ctx, space, plan, workers, bar)
        else:
            if ref is None:
                raise SweepError("the dask backend needs the model file: pass its path (not a module object), "
                                 "so that every worker loads the compiled module itself")
            outcomes, used = _run_dask(ref, ctx, space, plan, scheduler, workers, bar)
    finally:
        if bar is not None:
            bar.close()
    info["wall_time"] = _time.perf_counter() - started
    info["workers"] = used
    return _assemble(space, ctx, plan, outcomes, info)


def _run_local(module, ctx, space, plan, workers, bar):
    n_workers = max(1, min(int(workers or 1), len(plan)))
    done = 0

    def task(item):
        rows, key = item
        return _run_chunk(module, ctx, space.columns(rows), key)

    if n_workers == 1:
        outcomes = []
        for item in plan:
            outcomes.append(task(item))
            done += len(item[0])
            if bar is not None:
                bar.update(done)
        return outcomes, 1
    from concurrent.futures import ThreadPoolExecutor
    # the schedules are filled in lazily: compute them here, once, before the threads share ctx
    for _, key in plan:
        if key is not None:
            _schedule_for(module, ctx, key)
    with ThreadPoolExecutor(n_workers, thread_name_prefix="mdlsim-sweep") as pool:
        outcomes = []
        for item, out in zip(plan, pool.map(task, plan)):
            outcomes.append(out)
            done += len(item[0])
            if bar is not None:
                bar.update(done)
    return outcomes, n_workers


#: what forked sweep workers inherit (set in the parent just before the fork)
_FORKED = None


def _forked_task(item):
    module, ctx, space = _FORKED
    rows, key = item
    return _run_chunk(module, ctx, space.columns(rows), key)


def _run_processes(module, ctx, space, plan, workers, bar):
    """The chunks on forked worker processes of this machine (POSIX ``fork``): each inherits the
    module and the prepared context, and returns the metrics of its chunks (bit-identical to the
    serial run: the same calls on the same data)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    global _FORKED
    if "fork" not in mp.get_all_start_methods():
        raise SweepError("processes=True needs the 'fork' start method (Linux, macOS); "
                         "use threads (workers=N) or the dask backend here")
    n_workers = max(1, min(int(workers or (os.cpu_count() or 1)), len(plan)))
    for _, key in plan:               # the schedules, once, before the fork
        if key is not None:
            _schedule_for(module, ctx, key)
    _FORKED = (module, ctx, space)
    done = 0
    outcomes = []
    try:
        with ProcessPoolExecutor(n_workers, mp_context=mp.get_context("fork")) as pool:
            per = max(1, min(64, len(plan) // (8 * n_workers)))
            for item, out in zip(plan, pool.map(_forked_task, plan, chunksize=per)):
                outcomes.append(out)
                done += len(item[0])
                if bar is not None:
                    bar.update(done)
    finally:
        _FORKED = None
    return outcomes, n_workers


def _import_dask():
    try:
        import dask  # noqa: F401
        from dask import distributed
    except ImportError as err:
        raise SweepError("the dask backend needs dask.distributed, an optional extra of mdlsim: "
                         "pip install 'mdlsim[dask]'" + (f" ({err})" if str(err) else "")) from None
    return distributed


def _local_cluster(distributed, n_workers: int):
    """A LocalCluster of worker processes on loopback. Its workers do not get dask's default
    ``MALLOC_TRIM_THRESHOLD_=65536``: setting it switches off glibc's adaptive mmap threshold, so
    every temporary above 128 kB is mapped and faulted in afresh (measured: NumPy loops on NEDC-sized
    arrays 4-7x slower in such a worker than in a plain process)."""
    import dask
    env = {k: v for k, v in (dask.config.get("distributed.nanny.pre-spawn-environ", None) or {}).items()
           if k != "MALLOC_TRIM_THRESHOLD_"}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
        return distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, host="127.0.0.1")


def _run_dask(ref: ModelRef, ctx, space, plan, scheduler, workers, bar):
    distributed = _import_dask()
    cluster = client = None
    own = False
    try:
        if scheduler is None:
            cluster = _local_cluster(distributed, workers or 2)
            client = distributed.Client(cluster)
            own = True
        elif isinstance(scheduler, distributed.Client):
            client = scheduler
        elif isinstance(scheduler, str):
            try:
                client = distributed.Client(scheduler, timeout="20s")
            except (OSError, TimeoutError) as err:
                raise SweepError(f"cannot connect to the dask scheduler at {scheduler}: {err}") from None
            own = True
        else:
            raise SweepError(f"scheduler must be None, an address tcp://HOST:PORT or a dask Client, "
                             f"not {scheduler!r}")
        # the schedule-dependent known inputs are computed here, once, and travel with the context
        if ctx.schedule_keys:
            module = ref.load()
            for _, key in plan:
                if key is not None:
                    _schedule_for(module, ctx, key)
        n_workers = len(client.scheduler_info().get("workers", {})) or None
        ctx_future = client.scatter(ctx, broadcast=True, hash=False)   # a key of its own per sweep
        tag = uuid.uuid4().hex
        # a task is a run of consecutive chunks: TASKS_PER_WORKER tasks per worker balance the load,
        # and a task is long enough (>= MIN_TASK_ROWS sets) for the scheduler's overhead not to show
        per_task = max(1, math.ceil(len(plan) / (TASKS_PER_WORKER * (n_workers or 1))),
                       math.ceil(MIN_TASK_ROWS / max(1, len(plan[0][0]))) if plan else 1)
        groups = [list(range(a, min(a + per_task, len(plan)))) for a in range(0, len(plan), per_task)]
        futures = [client.submit(_run_chunks_remote, ref, ctx_future,
                                 [(space.columns(plan[k][0]), plan[k][1]) for k in g], key=f"mdlsim-sweep-{tag}-{j}")
                   for j, g in enumerate(groups)]
        index = {f.key: j for j, f in enumerate(futures)}
        outcomes = [None] * len(plan)
        done = 0
        for fut in distributed.as_completed(futures):
            g = groups[index[fut.key]]
            for k, out in zip(g, fut.result()):
                outcomes[k] = out
                done += len(plan[k][0])
            if bar is not None:
                bar.update(done)
        return outcomes, n_workers
    finally:
        if own and client is not None:
            client.close()
        if cluster is not None:
            cluster.close()


# ============================================================================ optimisation API

class Evaluation(float):
    """The objective's value (a float, for optimisers) that also carries every metric of the run:
    ``ev["distance_km"]``, ``ev.metrics`` (dict), ``ev.params`` (the parameter values used)."""

    metrics: dict
    params: dict

    def __new__(cls, value: float, metrics: dict, params: dict):
        obj = super().__new__(cls, value)
        obj.metrics = metrics
        obj.params = params
        return obj

    def __getitem__(self, name: str):
        return self.metrics[name]

    def __repr__(self) -> str:
        return f"Evaluation({float(self)!r}, {self.metrics!r})"


class CycleObjective:
    """A function of a parameter vector returning the cycle metrics, for optimisation loops.

    Built once (the module compiled or taken from the cache, the cycle smoothed into Y_d, the gear
    schedule computed, the tolerance band tabulated); each call is one ``simulate`` and the
    vectorised metrics, with the module's pristine Newton start values, so that
    ``objective(x)`` returns exactly the numbers ``mdlc simulate FILE --set name=x_k ...`` reports
    (and ``mdlsim.stdlib.simulation.run_cycle``). The value of ``objective(x)`` is ``metric`` (lower is
    better; ``sign=-1`` to maximise a metric); ``penalty`` (l/100 km, or the metric's unit) is
    added per second of infeasible stretches, 0 by default.
    """

    def __init__(self, module_or_path, cycle="NEDC", driver=None, names: Sequence[str] = ("i[1]", "i[2]", "i[3]", "i[4]", "i[5]"),
                 base_params: Mapping[str, float] | None = None, metric: str = "fuel_l_per_100km", *,
                 mode: str = "inverse", options=None, dt: float = 0.1, t_end: float | None = None,
                 gear: str = "auto", idle_flow: float = IDLE_FLOW, density: float = FUEL_DENSITY,
                 penalty: float = 0.0, sign: float = 1.0, **simulate_options):
        self.module, self.ref = _module_of(module_or_path, mode, options)
        self.names = tuple(_normalise_name(n) for n in names)
        space = ParamSpace.parse([(n, [self.module.PARAMETERS.get(n, 0.0)]) for n in self.names], base_params)
        space.validate(self.module)
        self.space = space
        if metric not in METRICS:
            hint = [m for m in METRICS if m.startswith(metric)] or get_close_matches(metric, METRICS, n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SweepError(f"unknown metric {metric!r}{more}; metrics: {', '.join(METRICS)}")
        self.metric, self.penalty, self.sign = metric, float(penalty), float(sign)
        self.ctx = _prepare(self.module, cycle, driver, space, dt, t_end, gear, "auto", idle_flow, density,
                            simulate_options)
        self.ctx.compiled = True            # an optimisation loop: the compiled loop repays its compile
        if metric == "fuel_l_per_100km" and self.ctx.fuel is None:
            raise SweepError(f"{self.module.MODEL} has no fuel flow output: choose another metric")
        self.calls = 0
        self.history: list[tuple[tuple[float, ...], float]] = []

    @property
    def x0(self) -> np.ndarray:
        """The current values of the named parameters (base, else the model's defaults)."""
        return np.array([self.ctx.base.get(n, self.module.PARAMETERS[n]) for n in self.names], dtype=float)

    def _key(self, values: Mapping[str, object]):
        if not self.ctx.schedule_keys:
            return None
        return tuple(float(values[k]) for k in self.ctx.schedule_keys)

    def _value(self, m: dict) -> float:
        v = self.sign * float(m[self.metric])
        if self.penalty:
            v += self.penalty * float(m["infeasible_s"])
        return v

    def __call__(self, x) -> Evaluation:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != len(self.names):
            raise ValueError(f"expected {len(self.names)} values for {', '.join(self.names)}, got {x.size}")
        values = {n: float(v) for n, v in zip(self.names, x)}
        key = self._key(values)
        known = _schedule_for(self.module, self.ctx, key) if key is not None else self.ctx.known
        started = _time.perf_counter()
        p = dict(self.ctx.base)
        p.update(values)
        res = _simulate(self.module, self.ctx, p, known, False)
        raw = _batch_metrics(self.ctx, res, 1)
        metrics = {k: v[0].item() for k, v in raw.items()}
        metrics["wall_time_s"] = _time.perf_counter() - started
        value = self._value(metrics)
        self.calls += 1
        self.history.append((tuple(x), value))
        return Evaluation(value, metrics, values)

    def batch(self, X, chunk: int | None = None, progress: bool = False) -> SweepResult:
        """Metrics for every row of ``X`` (n, len(names)), vectorised in chunks (rows in order)."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != len(self.names):
            raise ValueError(f"X must have {len(self.names)} columns ({', '.join(self.names)}), got {X.shape[1]}")
        n = X.shape[0]
        chunk = int(chunk or auto_chunk(self.module, self.ctx, n))
        rows_all = np.arange(n)
        cols_all = {name: X[:, j] for j, name in enumerate(self.names)}
        plan = []
        if self.ctx.schedule_keys:
            keys = np.stack([cols_all[k] for k in self.ctx.schedule_keys], axis=1)
            uniq, inv = np.unique(keys, axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            for g in range(len(uniq)):
                rows = np.nonzero(inv == g)[0]
                plan.extend((rows[a:a + chunk], tuple(float(v) for v in uniq[g])) for a in range(0, len(rows), chunk))
        else:
            plan = [(rows_all[a:a + chunk], None) for a in range(0, n, chunk)]
        started = _time.perf_counter()
        outcomes = [_run_chunk(self.module, self.ctx, {k: v[rows] for k, v in cols_all.items()}, key)
                    for rows, key in plan]
        self.calls += n
        columns = dict(cols_all)
        metrics: dict[str, np.ndarray] = {}
        errors: dict[int, str] = {}
        walls = np.zeros(n)
        for (rows, _), (m, e, wall) in zip(plan, outcomes):
            for name, arr in m.items():
                metrics.setdefault(name, np.zeros(n, dtype=arr.dtype))[rows] = arr
            for k, msg in e.items():
                errors[int(rows[k])] = msg
            walls[rows] = wall / len(rows)
        for name in METRICS:
            if name in metrics:
                columns[name] = metrics[name]
        columns["wall_time_s"] = walls
        info = {"model": self.module.MODEL, "mode": self.module.MODE, "cycle": self.ctx.cycle.name,
                "driver": self.ctx.driver_spec, "space": f"{n} given sets", "backend": "local", "chunk": chunk,
                "n_chunks": len(plan), "wall_time": _time.perf_counter() - started}
        return SweepResult(self.names, columns, errors, dict(self.ctx.base), info)

    def values(self, X) -> np.ndarray:
        """The objective's value for every row of ``X`` (vectorised)."""
        res = self.batch(X)
        v = self.sign * np.asarray(res[self.metric], dtype=float)
        if self.penalty:
            v = v + self.penalty * np.asarray(res["infeasible_s"], dtype=float)
        return v
