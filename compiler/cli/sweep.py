"""``mdlc sweep``: design-space exploration over the product of parameter values (README, "A short
tour"; thesis section 5.3.2). The work is done by :func:`mdlsim.stdlib.sweep.sweep`::

    mdlc sweep models/BasicPowertrain.mdl --cycle NEDC --mode inverse --driver smooth:a=2 \\
        --param 'i[1]=11.8:14.5:5' --param 'i[2]=6.0:7.5:5' --set m=1500 \\
        --csv out.csv --top 10 [--backend dask [--scheduler tcp://HOST:PORT]] [--chunk N]
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from difflib import get_close_matches
from pathlib import Path

from mdlsim.stdlib.sweep import METRICS, ParamSpace, SweepError, sweep

from ..pipeline import load
from .common import (EXIT_OK, UsageError, idle_flow_kg, add_cycle, add_fuel, add_grid, add_interface, assignments,
                     add_solver, compile_options, cycle_of, describe, solver_of, solver_options)

DESCRIPTION = ("Simulate a model over a drive cycle for every combination of the --param values (their "
               "Cartesian product; the first --param varies slowest) and write one row per parameter set: the "
               "swept parameters, fuel consumption, distance, tracking error, time outside the tolerance band, "
               "infeasible stretches, wall time.")
EXAMPLES = """\
  mdlc sweep models/BasicPowertrain.mdl --cycle NEDC --param 'i[1]=11.8:14.5:5' --param 'i[2]=6.0:7.5:5' --top 5
  mdlc sweep models/BasicPowertrain.mdl --param 'm=1100:1700:7' --csv out/mass.csv --processes
  mdlc sweep models/BasicPowertrain.mdl --param 'i[2]=6.0:7.5:5' --backend dask --scheduler tcp://HOST:8786"""
DEFAULT_TOP = 10


def register(p: argparse.ArgumentParser) -> None:
    describe(p, DESCRIPTION, EXAMPLES)
    p.add_argument("file", metavar="FILE")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                   help="a swept parameter: a list (r=0.3,0.45), a range start:stop:count with both ends "
                        "included (m=1100:1700:7), or an array element (i[2]=6.0:7.5:5); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter value")
    add_cycle(p, "NEDC", "drive cycle (default NEDC)")
    p.add_argument("--mode", choices=("inverse", "forward"), default="inverse")
    p.add_argument("--driver", metavar="SPEC",
                   help="smooth:a=5 | lowpass:tau=2 (inverse) or pid:kp=...,ki=... (forward)")
    add_solver(p, "as for mdlc simulate: forward runs 'auto' (default: compiled wherever it applies), LSODA, "
                  "RK45, BDF, Radau, ... or 'compiled'; inverse runs 'bdf2' (= auto) or a scipy method for "
                  "stable zero dynamics")
    add_grid(p)
    p.add_argument("--schedule", choices=("auto", "fixed"), default="auto",
                   help="with the shift strategy and swept ratios or wheel radius: one schedule per "
                        "combination (auto) or one at the base values for all sets (fixed)")
    add_fuel(p)
    p.add_argument("--csv", metavar="OUT.csv", help="write one row per parameter set")
    p.add_argument("--top", type=int, default=None, metavar="N", help="print the N best rows (default 10)")
    p.add_argument("--sort", default="fuel_l_per_100km", metavar="METRIC",
                   help="metric that ranks the --top rows, smallest first (default fuel_l_per_100km)")
    p.add_argument("--feasible-only", action="store_true", help="rank only sets without infeasible stretches")
    _add_backend(p)
    p.add_argument("--json", action="store_true", help="print the summary and the top rows as JSON")
    add_interface(p)
    p.set_defaults(func=run)


def _add_backend(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=("local", "dask"), default="local")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="dask scheduler to connect to (default: start a local cluster)")
    p.add_argument("--workers", type=int, metavar="N",
                   help="local: threads (default 1), with --processes processes (default: one per core); "
                        "dask local cluster: worker processes (default 2)")
    p.add_argument("--processes", action="store_true",
                   help="local backend: run the chunks on forked worker processes (uses several cores)")
    p.add_argument("--chunk", type=int, metavar="N", help="parameter sets per vectorised call (default: from a "
                                                          "memory measurement)")


def run(args: argparse.Namespace) -> int:
    _check(args)
    solver_of(args.solver, args.mode)
    space = _space(args)
    partial = PartialRows.open(Path(args.csv), space) if args.csv else None     # the place checked first
    module = load(args.file, args.mode, compile_options(args))
    try:
        space.validate(module)
    except SweepError as err:
        raise UsageError(str(err)) from None
    cycle = cycle_of(args)
    try:
        result = sweep(module, cycle, space, driver=args.driver, dt=args.dt, chunk=args.chunk,
                       backend=args.backend, scheduler=args.scheduler, progress=True, t_end=args.t_end,
                       gear=args.gear, schedule=args.schedule, idle_flow=idle_flow_kg(args),
                       density=args.fuel_density, workers=args.workers, processes=args.processes,
                       on_chunk=partial, **solver_options(args, args.mode))
    except SweepError as err:
        if partial is not None:
            partial.discard()
        raise UsageError(str(err)) from None
    except BaseException:
        if partial is not None:
            partial.keep()
        raise
    n_top = DEFAULT_TOP if args.top is None else args.top
    best = result.top(n_top, key=args.sort, feasible_only=args.feasible_only) if n_top else None
    path = result.to_csv(args.csv) if args.csv else None
    if partial is not None:
        partial.discard()
    if args.json:
        _print_json(result, best, path)
    else:
        _print_text(args, result, best, path)
    return EXIT_OK


class PartialRows:
    """The rows of a sweep written as their chunks complete, to ``OUT.partial.csv`` beside the
    ``--csv`` file (in chunk order: the swept parameters, the metrics, the wall time, the error):
    what a failure or an interrupt leaves is kept there; a sweep that ends writes ``OUT.csv``
    whole and removes it."""

    def __init__(self, path: Path, space, fh) -> None:
        self.path, self.space, self._fh = path, space, fh
        self._writer = csv.writer(fh)
        self.rows = 0
        self._metrics: list[str] | None = None

    @classmethod
    def open(cls, target: Path, space) -> "PartialRows":
        """Open the file beside ``target``: an output place that cannot be written is an error
        before any work."""
        if target.is_dir():
            raise UsageError(f"--csv {target}: is a folder, not a file")
        path = target.with_name(f"{target.stem}.partial{target.suffix or '.csv'}")
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            fh = path.open("w", newline="", encoding="utf-8")
        except OSError as err:
            raise UsageError(f"--csv {target}: cannot be written ({err.strerror})") from None
        return cls(path, space, fh)

    def __call__(self, item, outcome) -> None:
        rows, _ = item
        metrics, errors, wall = outcome
        if self._metrics is None:
            self._metrics = [m for m in METRICS if m in metrics and m != "wall_time_s"]
            self._writer.writerow(list(self.space.names) + self._metrics + ["wall_time_s", "error"])
        params = self.space.columns(rows)
        for k in range(len(rows)):
            self._writer.writerow([repr(float(params[n][k])) for n in self.space.names]
                                  + [repr(metrics[m][k].item()) for m in self._metrics]
                                  + [repr(wall / len(rows)), errors.get(k, "")])
        self._fh.flush()
        self.rows += len(rows)

    def keep(self) -> None:
        self._fh.close()
        if self.rows:
            print(f"mdlc: {self.rows} of {len(self.space)} rows kept in {self.path}", file=sys.stderr)
        else:
            self.path.unlink(missing_ok=True)

    def discard(self) -> None:
        self._fh.close()
        self.path.unlink(missing_ok=True)


def _check(args: argparse.Namespace) -> None:
    """The options' values and combinations, before anything is compiled."""
    if not args.param:
        raise UsageError("give at least one --param NAME=VALUES (e.g. --param 'i[2]=6.0:7.5:5')")
    if args.processes and args.backend != "local":
        raise UsageError("--processes is for the local backend (dask workers are processes already)")
    if args.scheduler and args.backend != "dask":
        raise UsageError("--scheduler is for --backend dask")
    for option, value in (("--chunk", args.chunk), ("--workers", args.workers)):
        if value is not None and value < 1:
            raise UsageError(f"{option} {value}: must be at least 1")
    if args.top is not None and args.top < 0:
        raise UsageError(f"--top {args.top}: must be at least 0")
    if not args.dt > 0:
        raise UsageError(f"--dt {args.dt:g}: must be positive")
    if args.sort not in METRICS:
        hint = [m for m in METRICS if m.startswith(args.sort)] or get_close_matches(args.sort, METRICS, n=1)
        raise UsageError(f"--sort {args.sort}: not a metric" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                         + f"; metrics: {', '.join(METRICS)}")
    if not Path(args.file).is_file():
        raise UsageError(f"no such file: {args.file}")


def _space(args: argparse.Namespace) -> ParamSpace:
    try:
        return ParamSpace.parse(args.param, assignments(args.set, "--set"))
    except SweepError as err:
        raise UsageError(str(err)) from None


def _print_json(result, best, path) -> None:
    out = {k: v for k, v in result.info.items() if isinstance(v, (int, float, str)) or v is None}
    out["n_sets"] = len(result)
    out["fixed"] = dict(result.base)
    out["failed"] = len(result.errors)
    out["top"] = best.rows() if best is not None else []
    if path is not None:
        out["csv"] = str(path)
    print(json.dumps(out, indent=2, default=float))


def _print_text(args: argparse.Namespace, result, best, path) -> None:
    print(result.summary())
    if best is not None and len(best):
        label = f"best {len(best)} by {args.sort}" + (" (feasible sets only)" if args.feasible_only else "")
        print(f"== {label}")
        print(best.table())
    elif best is not None:
        print("== no feasible set" if args.feasible_only else "== no rows")
    if path is not None:
        print(f"csv: {path} ({len(result)} rows)")
