"""Objectives for optimisation loops: a function of a parameter vector returning the cycle metrics."""
from __future__ import annotations

import time as _time
from dataclasses import dataclass
from difflib import get_close_matches
from typing import Mapping, Sequence

import numpy as np

from .context import SweepSettings, check_module, prepare, schedule_for
from .measures import METRICS, batch_metrics
from .plan import auto_chunk, plan_chunks
from .result import SweepResult, assemble
from .run import split_options
from .runs import run_chunk, simulate
from .space import ParamSpace, SweepError, normalise_name


#: the parameters an objective varies by default: the five gear ratios
DEFAULT_NAMES = ("i[1]", "i[2]", "i[3]", "i[4]", "i[5]")


class Evaluation(float):
    """The objective's value, a plain number (a float, for optimisers; printed as one: ``7.42``)
    that also carries every metric of the run: ``ev["distance_km"]``, ``ev.metrics`` (dict),
    ``ev.params`` (the parameter values used)."""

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
        return repr(float(self))

    __str__ = __repr__


@dataclass(frozen=True)
class Goal:
    """The objective's value: ``sign``·``metric`` (lower is better; sign −1 maximises it), plus
    ``penalty`` (in the metric's unit) per second of infeasible stretches."""

    metric: str = "fuel_l_per_100km"
    penalty: float = 0.0
    sign: float = 1.0

    def value(self, metrics: Mapping) -> float:
        v = self.sign * float(metrics[self.metric])
        if self.penalty:
            v += self.penalty * float(metrics["infeasible_s"])
        return v


class CycleObjective:
    """A function of a parameter vector returning the cycle metrics, for optimisation loops.

    Built once (the cycle smoothed into Y_d, the gear schedule computed, the tolerance band
    tabulated); each call is one ``simulate`` of the generated ``module`` and the vectorised
    metrics, from the module's start values, so that ``objective(x)`` returns the numbers
    ``mdlc simulate FILE --set name=x_k ...`` reports (and ``mdlsim.stdlib.simulation.run_cycle``).
    ``options``: those of :class:`Goal` (metric, penalty, sign) and of
    :class:`.context.SweepSettings` (dt, t_end, gear, idle_flow, density); any other keyword goes
    to the module's simulate.
    """

    def __init__(self, module, cycle="NEDC", driver=None, names: Sequence[str] = DEFAULT_NAMES,
                 base_params: Mapping[str, float] | None = None, **options):
        check_module(module, "CycleObjective()")
        settings, goal, simulate_options = split_options(options, (SweepSettings, Goal), "CycleObjective()")
        self.module = module
        self.names = tuple(normalise_name(n) for n in names)
        space = ParamSpace.parse([(n, [module.PARAMETERS.get(n, 0.0)]) for n in self.names], base_params)
        space.validate(module)
        self.space = space
        if goal.metric not in METRICS:
            hint = [m for m in METRICS if m.startswith(goal.metric)] or get_close_matches(goal.metric, METRICS, n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise SweepError(f"unknown metric {goal.metric!r}{more}; metrics: {', '.join(METRICS)}")
        self.goal = goal
        self.ctx = prepare(module, cycle, driver, space, settings, simulate_options)
        self.ctx.compiled = True            # an optimisation loop: the compiled flavour repays its compile
        if goal.metric == "fuel_l_per_100km" and self.ctx.fuel is None:
            raise SweepError(f"{module.MODEL} has no fuel flow output: choose another metric")
        self.calls = 0
        self.history: list[tuple[tuple[float, ...], float]] = []

    @property
    def metric(self) -> str:
        return self.goal.metric

    @property
    def x0(self) -> np.ndarray:
        """The current values of the named parameters (base, else the model's defaults)."""
        return np.array([self.ctx.base.get(n, self.module.PARAMETERS[n]) for n in self.names], dtype=float)

    def _key(self, values: Mapping[str, object]):
        if not self.ctx.schedule_keys:
            return None
        return tuple(float(values[k]) for k in self.ctx.schedule_keys)

    def __call__(self, x) -> Evaluation:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != len(self.names):
            raise ValueError(f"expected {len(self.names)} values for {', '.join(self.names)}, got {x.size}")
        values = {n: float(v) for n, v in zip(self.names, x)}
        key = self._key(values)
        known = schedule_for(self.module, self.ctx, key) if key is not None else self.ctx.known
        started = _time.perf_counter()
        p = dict(self.ctx.base)
        p.update(values)
        res = simulate(self.module, self.ctx, p, known, False)
        raw = batch_metrics(self.ctx, res, 1)
        metrics = {k: v[0].item() for k, v in raw.items()}
        metrics["wall_time_s"] = _time.perf_counter() - started
        value = self.goal.value(metrics)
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
        cols_all = {name: X[:, j] for j, name in enumerate(self.names)}
        plan = plan_chunks(cols_all, n, self.ctx.schedule_keys, chunk, in_order=False)
        started = _time.perf_counter()
        outcomes = [run_chunk(self.module, self.ctx, {k: v[rows] for k, v in cols_all.items()}, key)
                    for rows, key in plan]
        self.calls += n
        metric_columns, errors = assemble(plan, outcomes, n)
        info = {"model": self.module.MODEL, "mode": self.module.MODE, "cycle": self.ctx.cycle.name,
                "driver": self.ctx.driver_spec, "space": f"{n} given sets", "backend": "local", "chunk": chunk,
                "n_chunks": len(plan), "wall_time": _time.perf_counter() - started}
        return SweepResult(self.names, {**cols_all, **metric_columns}, errors, dict(self.ctx.base), info)

    def values(self, X) -> np.ndarray:
        """The objective's value for every row of ``X`` (vectorised)."""
        res = self.batch(X)
        v = self.goal.sign * np.asarray(res[self.goal.metric], dtype=float)
        if self.goal.penalty:
            v = v + self.goal.penalty * np.asarray(res["infeasible_s"], dtype=float)
        return v
