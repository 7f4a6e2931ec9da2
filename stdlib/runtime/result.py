"""The result of a forward or inverse simulation (the generated-code contract, docs/architecture.md)."""
from __future__ import annotations

import csv
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from .files import open_atomic


@dataclass
class Result:
    """Trajectories of one simulation run, or of a batch of runs.

    Arrays are shaped ``(n_variables, n_times)``, or ``(n_variables, n_batch, n_times)`` for a
    batch over parameter values. ``names`` maps every variable name to ``(field, row)``, e.g.
    ``names["v"] == ("x", 0)``; ``result["v"]`` returns that row.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    y: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    eta: np.ndarray | None = None
    eta_names: tuple[str, ...] = ()
    w: dict[str, np.ndarray] = field(default_factory=dict)
    cycle: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    mode: str = "forward"
    model: str = ""
    #: every other model variable (name -> array), for plots and inspection
    algebraic: dict[str, np.ndarray] = field(default_factory=dict)
    #: inverse runs: per point, True where the inverse is feasible (None: not assessed), and the
    #: reason where it is not (the codes of ``mdlsim.stdlib.runtime.feasibility.REASONS``)
    feasible: np.ndarray | None = None
    infeasible_reason: np.ndarray | None = None
    #: the declared unit of each variable that has one (the module's ``UNITS``), for CSV and plots
    units: dict[str, str] = field(default_factory=dict)
    #: the names alias elimination removed: name -> (variable, coefficient), name = coefficient * variable
    aliases: dict = field(default_factory=dict)
    #: every variable of the model (not the parameters), in declaration order (the module's ``VARIABLES``)
    variables: tuple[str, ...] = ()

    @property
    def names(self) -> dict[str, tuple[str, int]]:
        table: dict[str, tuple[str, int]] = {}
        for fld, group in (("y", self.outputs), ("u", self.inputs), ("x", self.states),
                           ("eta", self.eta_names)):
            for row, name in enumerate(group):
                table[name] = (fld, row)
        return table

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t":
            return self.t
        if name in self.w:
            return np.broadcast_to(np.asarray(self.w[name], dtype=float), self.t.shape)
        # the groups of ``names`` (a state named as an output is the state), without building it
        for fld, group in (("eta", self.eta_names), ("x", self.states), ("u", self.inputs), ("y", self.outputs)):
            if name in group:
                return getattr(self, fld)[group.index(name)]
        if name in self.algebraic:
            return self.algebraic[name]
        if name in self.aliases:
            return self._alias(name)
        known = ", ".join(sorted(set(self.names) | set(self.algebraic) | set(self.w) | set(self.aliases)))
        raise KeyError(f"no variable {name!r} in this result (it has: {known})")

    def _alias(self, name: str) -> np.ndarray:
        """``coefficient * variable`` of an eliminated alias (a coefficient per run in a batch)."""
        target, coefficient = self.aliases[name]
        c = np.asarray(coefficient, dtype=float)
        shape = self.x.shape[1:]
        if c.ndim:                       # a batch over parameters: one coefficient per run
            c = c.reshape(c.shape + (1,) * (len(shape) - c.ndim))
        if target is None:
            return np.broadcast_to(c, shape)
        return np.broadcast_to(c * self[target], shape)

    @property
    def batched(self) -> bool:
        return self.x.ndim == 3

    def columns(self) -> dict[str, np.ndarray]:
        """Column name → 1-D array, in the CSV order: t, states, inputs, outputs, known inputs, every
        other variable of the model in declaration order (the algebraic ones and the aliases), cycle."""
        if self.batched:
            raise ValueError("a batch result has one trajectory per parameter set; "
                             "select one with result.select(k) before writing columns")
        cols: dict[str, np.ndarray] = {"t": np.asarray(self.t)}
        others = tuple(n for n in self.variables if n in self.algebraic or n in self.aliases)
        for group in (self.states, self.inputs, self.outputs, tuple(self.w), others):
            for name in group:
                if name not in cols:
                    cols[name] = np.asarray(self[name], dtype=float)
        if self.cycle is not None:
            cols["cycle"] = np.asarray(self.cycle, dtype=float)
        if self.feasible is not None:
            cols["feasible"] = np.asarray(self.feasible, dtype=float)
        return cols

    def select(self, k: int) -> "Result":
        """Run ``k`` of a batch result, as an unbatched result."""
        if not self.batched:
            raise ValueError("not a batch result")
        def pick(a):
            return None if a is None else a[:, k, :]

        def row(a):
            return None if a is None else a[k]

        return Result(t=self.t, x=self.x[:, k, :], u=self.u[:, k, :], y=pick(self.y),
                      states=self.states, inputs=self.inputs, outputs=self.outputs,
                      eta=pick(self.eta), eta_names=self.eta_names, w=self.w, cycle=self.cycle,
                      stats=self.stats, mode=self.mode, model=self.model, feasible=row(self.feasible),
                      infeasible_reason=row(self.infeasible_reason), units=self.units,
                      algebraic=_selected(self.algebraic, k), aliases=_selected_aliases(self.aliases, k),
                      variables=self.variables)

    def to_csv(self, path, units: Mapping[str, str] | None = None):
        """Write :meth:`columns` to ``path`` (a file name, or an open text file such as
        ``sys.stdout``), one header per column with its unit where ``units`` (default: the
        result's, the module's ``UNITS``) has one: ``t [s]``, ``v [m/s]``, ``cycle [m/s]``."""
        cols = self.columns()
        units = {"t": "s", **dict(self.units if units is None else units)}
        if self.cycle is not None and self.outputs:
            units.setdefault("cycle", units.get(self.outputs[0], ""))
        header = [f"{name} [{units[name]}]" if units.get(name) else name for name in cols]
        data = np.vstack([np.asarray(c, dtype=float) for c in cols.values()]).T
        if hasattr(path, "write"):
            _write_rows(path, header, data)
            return path
        path = Path(path)
        with open_atomic(path, newline="") as fh:
            _write_rows(fh, header, data)
        return path


def _selected(algebraic: Mapping, k: int) -> Mapping:
    """Run ``k`` of each algebraic variable of a batch (computed when first asked for)."""
    names = tuple(algebraic)
    return LazyVariables(names, lambda: [np.asarray(algebraic[n])[k] for n in names])


def _selected_aliases(aliases: Mapping, k: int) -> dict:
    """The aliases of run ``k`` of a batch: its coefficient where each run has its own."""
    out = {}
    for name, (target, coefficient) in aliases.items():
        c = np.asarray(coefficient, dtype=float)
        out[name] = (target, float(c[k]) if c.ndim else coefficient)
    return out


def _write_rows(fh, header: list, data: np.ndarray) -> None:
    writer = csv.writer(fh, lineterminator="\n")
    writer.writerow(header)
    for row in data:
        writer.writerow([repr(float(v)) for v in row])


def warn_not_finite(values: dict, t: np.ndarray, what: str) -> None:
    """A RuntimeWarning naming the first of ``values`` (name -> trajectory on ``t``) that is NaN
    or infinite somewhere, with the first such time: a forward run's states are finite (checked
    as it runs), but a variable computed from them may leave its equation's domain."""
    for name, v in values.items():
        bad = ~np.isfinite(np.asarray(v, dtype=float))
        if bad.any():
            first = np.nonzero(bad.reshape(-1, bad.shape[-1]).any(axis=0))[0]
            warnings.warn(f"the {what} '{name}' is NaN or infinite at t = {float(t[first[0]]):.6g} s "
                          f"({first.size} of {bad.shape[-1]} points): its equation is undefined there (a "
                          "square root or logarithm of a negative number, a division by zero, ...)",
                          RuntimeWarning, stacklevel=4)
            return


class LazyVariables(Mapping):
    """Name → trajectory of the algebraic variables, computed on first access (most runs never
    look at them: a sweep wants the fuel, not the crankshaft torque)."""

    def __init__(self, names, compute: Callable, t: np.ndarray | None = None):
        self._names = tuple(names)
        self._compute = compute
        self._values = None
        self._t = t                  # (given: a value that is not finite is warned of, with its time)

    def _load(self):
        if self._values is None:
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                arr = self._compute()
            self._values = {} if arr is None else {n: np.asarray(arr[k]) for k, n in enumerate(self._names)}
            if self._t is not None:
                warn_not_finite(self._values, self._t, "algebraic variable")
        return self._values

    def __getitem__(self, name):
        return self._load()[name]

    def __contains__(self, name):
        return name in self._names

    def __iter__(self):
        return iter(self._names)

    def __len__(self):
        return len(self._names)


def stack_results(runs: list[Result]) -> Result:
    """One batch result (n_variables, n_batch, n_times) from the runs of its parameter sets."""
    first = runs[0]
    names = tuple(first.algebraic)
    algebraic = LazyVariables(names, lambda: [np.stack([np.asarray(r.algebraic[n]) for r in runs]) for n in names])
    aliases = {n: (target, np.array([float(r.aliases[n][1]) for r in runs]))
               for n, (target, _) in first.aliases.items()}
    return Result(t=first.t, x=np.stack([r.x for r in runs], axis=1), u=np.stack([r.u for r in runs], axis=1),
                  y=None if first.y is None else np.stack([r.y for r in runs], axis=1), states=first.states,
                  inputs=first.inputs, outputs=first.outputs, w=first.w, mode=first.mode, model=first.model,
                  units=first.units, algebraic=algebraic, aliases=aliases, variables=first.variables,
                  stats={"runs": len(runs), "steps": sum(r.stats.get("steps", 0) for r in runs),
                         "rhs_evaluations": sum(r.stats.get("rhs_evaluations", 0) for r in runs),
                         "wall_time": sum(r.stats.get("wall_time", 0.0) for r in runs)})
