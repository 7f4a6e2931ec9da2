"""``mdlc sweep``: design-space exploration over the product of parameter values (README,
"Command line"; issue 7). The work is done by :func:`mdlsim.stdlib.sweep.sweep`::

    mdlc sweep models/BasicPowertrain.mdl --cycle NEDC --mode inverse --driver smooth:a=2 \\
        --param 'i[1]=11.8:14.5:5' --param 'i[2]=6.0:7.5:5' --set m=1500 \\
        --csv out.csv --top 10 [--backend dask [--scheduler tcp://HOST:PORT]] [--chunk N]
"""
from __future__ import annotations

import json
from pathlib import Path

from .commands import UsageError, _assignments, _interface_args, _options


def register(sub, add_common) -> None:
    p = sub.add_parser("sweep", help="run a model over the product of parameter values (design-space exploration)",
                       description="Simulate a model over a drive cycle for every combination of the --param values "
                                   "(their Cartesian product; the first --param varies slowest) and write one row "
                                   "per parameter set: the swept parameters, fuel consumption, distance, tracking "
                                   "error, time outside the tolerance band, infeasible stretches, wall time.")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUES",
                   help="a swept parameter: a list (r=0.3,0.45), a range start:stop:count with both ends "
                        "included (m=1100:1700:7), or an array element (i[2]=6.0:7.5:5); repeatable")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a fixed parameter value")
    p.add_argument("--cycle", default="NEDC", metavar="NEDC|FTP75|UDDS|HWFET|file.csv",
                   help="drive cycle (default NEDC)")
    p.add_argument("--speed-unit", help="speed unit of a cycle CSV without one in its header (kmh, mph, mps)")
    p.add_argument("--mode", choices=("inverse", "forward"), default="inverse")
    p.add_argument("--driver", metavar="SPEC",
                   help="smooth:a=5 | lowpass:tau=2 (inverse) or pid:kp=...,ki=... (forward)")
    p.add_argument("--solver", default="LSODA", metavar="METHOD",
                   help="as for mdlc simulate: forward runs LSODA (default), RK45, BDF, Radau, ... or 'compiled'; "
                        "inverse runs 'bdf2' (default) or a scipy method for stable zero dynamics")
    p.add_argument("--rtol", type=float, default=None, help="relative tolerance of forward runs (default 1e-6)")
    p.add_argument("--dt", type=float, default=0.1, help="output grid step in s (default 0.1)")
    p.add_argument("--t-end", type=float, help="stop at this time (s)")
    p.add_argument("--gear", choices=("auto", "shift"), default="auto",
                   help="gear signal: the cycle's schedule (auto) or the shift strategy")
    p.add_argument("--schedule", choices=("auto", "fixed"), default="auto",
                   help="with the shift strategy and swept ratios or wheel radius: one schedule per "
                        "combination (auto) or one at the base values for all sets (fixed)")
    p.add_argument("--idle-flow", type=float, default=0.15, help="idle fuel flow in g/s (default 0.15)")
    p.add_argument("--fuel-density", type=float, default=0.745, help="fuel density in kg/l (default 0.745)")
    p.add_argument("--csv", metavar="OUT.csv", help="write one row per parameter set")
    p.add_argument("--top", type=int, default=None, metavar="N", help="print the N best rows (default 10)")
    p.add_argument("--sort", default="fuel_l_per_100km", metavar="METRIC",
                   help="metric that ranks the --top rows, smallest first (default fuel_l_per_100km)")
    p.add_argument("--feasible-only", action="store_true", help="rank only sets without infeasible stretches")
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
    p.add_argument("--json", action="store_true", help="print the summary and the top rows as JSON")
    _interface_args(p)
    add_common(p)
    p.set_defaults(func=cmd_sweep)


def cmd_sweep(args) -> int:
    from mdlsim.stdlib.cycles import CycleError, load_cycle
    from mdlsim.stdlib.sweep import METRICS, ParamSpace, SweepError, sweep
    from .pipeline import load

    if not args.param:
        raise UsageError("give at least one --param NAME=VALUES (e.g. --param 'i[2]=6.0:7.5:5')")
    if args.processes and args.backend != "local":
        raise UsageError("--processes is for the local backend (dask workers are processes already)")
    if args.scheduler and args.backend != "dask":
        raise UsageError("--scheduler is for --backend dask")
    if args.chunk is not None and args.chunk < 1:
        raise UsageError(f"--chunk {args.chunk}: must be at least 1")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")
    if args.top is not None and args.top < 0:
        raise UsageError(f"--top {args.top}: must be at least 0")
    if args.dt <= 0:
        raise UsageError(f"--dt {args.dt:g}: must be positive")
    if args.sort not in METRICS:
        from difflib import get_close_matches
        hint = [m for m in METRICS if m.startswith(args.sort)] or get_close_matches(args.sort, METRICS, n=1)
        raise UsageError(f"--sort {args.sort}: not a metric" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                         + f"; metrics: {', '.join(METRICS)}")
    if not Path(args.file).is_file():
        raise UsageError(f"no such file: {args.file}")
    base = _assignments(args.set, "--set")
    try:
        space = ParamSpace.parse(args.param, base)
    except SweepError as err:
        raise UsageError(str(err)) from None
    options = _options(args)
    module = load(args.file, args.mode, options)
    try:
        space.validate(module)
    except SweepError as err:
        raise UsageError(str(err)) from None
    try:
        cycle = load_cycle(args.cycle, speed_unit=args.speed_unit)
    except CycleError as err:
        raise UsageError(str(err)) from None
    except FileNotFoundError:
        raise UsageError(f"no such cycle or file: {args.cycle}") from None
    extra = {}
    if args.mode == "forward":
        extra["method"] = args.solver
        if args.rtol is not None:
            extra["rtol"] = args.rtol
    elif args.solver.lower() not in ("lsoda", "bdf2"):
        extra["method"] = args.solver
    try:
        result = sweep(args.file, cycle, space, driver=args.driver, dt=args.dt, chunk=args.chunk,
                       backend=args.backend, scheduler=args.scheduler, progress=True, t_end=args.t_end,
                       gear=args.gear, schedule=args.schedule, idle_flow=args.idle_flow * 1e-3,
                       density=args.fuel_density, workers=args.workers, processes=args.processes, options=options, mode=args.mode,
                       **extra)
    except SweepError as err:
        raise UsageError(str(err)) from None
    n_top = 10 if args.top is None else args.top
    best = result.top(n_top, key=args.sort, feasible_only=args.feasible_only) if n_top else None
    if args.csv:
        path = result.to_csv(args.csv)
    if args.json:
        out = {k: v for k, v in result.info.items() if isinstance(v, (int, float, str)) or v is None}
        out["n_sets"] = len(result)
        out["fixed"] = dict(result.base)
        out["failed"] = len(result.errors)
        out["top"] = best.rows() if best is not None else []
        if args.csv:
            out["csv"] = str(path)
        print(json.dumps(out, indent=2, default=float))
        return 0
    print(result.summary())
    if best is not None and len(best):
        label = f"best {len(best)} by {args.sort}" + (" (feasible sets only)" if args.feasible_only else "")
        print(f"== {label}")
        print(best.table())
    elif best is not None:
        print("== no feasible set" if args.feasible_only else "== no rows")
    if args.csv:
        print(f"csv: {path} ({len(result)} rows)")
    return 0
