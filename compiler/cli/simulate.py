"""``mdlc simulate``: a model over a drive cycle (forward with a PID driver, inverse with a
smoothing driver, or both side by side), or over given inputs (``--input``) or outputs (``--Y``);
a summary table, and optionally JSON, CSV and a plot."""
from __future__ import annotations

import argparse
import json
import sys
from difflib import get_close_matches
from pathlib import Path

import numpy as np

from mdlsim.stdlib.drivers import PIDDriver, parse_driver
from mdlsim.stdlib.metrics import unsolved_points
from mdlsim.stdlib.progress import Progress
from mdlsim.stdlib.runtime.calls import parameter_name
from mdlsim.stdlib.common import SimulationError
from mdlsim.stdlib.simulation import AUTO_DRIVER, MAX_POINTS, CycleRun, first_nonfinite, run_cycle, speed_output

from ..pipeline import load
from . import signals
from .common import (EXIT_INFEASIBLE, EXIT_OK, UsageError, idle_flow_kg, add_cycle, add_fuel, add_grid, add_interface,
                     add_solver, assignments, compile_options, cycle_of, describe, solver_of, solver_options)

DESCRIPTION = """\
Simulate a model over a drive cycle: inverse (the cycle, smoothed by a driver, prescribes the
speed; the inputs and states that produce it are computed), forward (a PID driver works the inputs
to follow the cycle) or both side by side; or over given inputs (--input, forward) or given outputs
(--Y, inverse). Prints a summary table (distance, fuel, tracking error, infeasible stretches);
writes CSV and a plot on request. A model without inputs runs forward with --t-end alone."""
EXAMPLES = """\
  mdlc simulate models/BasicPowertrainBraked.mdl --cycle NEDC --mode both --plot out/braked_nedc.png
  mdlc simulate models/BasicPowertrain.mdl --cycle FTP75 --driver smooth:a=2 --set r=0.45 --csv out/ftp.csv
  mdlc simulate models/BasicPowertrain.mdl --cycle NEDC --mode forward --solver compiled --csv - | head
  mdlc simulate model.mdl --t-end 5            # a model without inputs, forward for 5 s"""


def register(p: argparse.ArgumentParser) -> None:
    describe(p, DESCRIPTION, EXAMPLES)
    p.add_argument("file", metavar="FILE")
    p.add_argument("--mode", choices=("inverse", "forward", "both"), default=None,
                   help="inverse, forward or both (default: inverse with --cycle or --Y, forward with "
                        "--input or --t-end alone)")
    add_cycle(p, None, "drive cycle (speed in the CSV header's unit, e.g. time_s,speed_kmh)")
    p.add_argument("--driver", action="append", default=[], metavar="SPEC",
                   help="smooth:a=5 | lowpass:tau=2 (inverse) | auto | pid:kp=8e-5,ki=1e-6,kd=0 (forward; auto: "
                        "a PI driver with gains derived from the model by the SIMC rule); with --mode both one "
                        "of each (default: smooth:a=5 inverse, auto forward)")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE|FILE.csv",
                   help="forward run without a cycle: a constant input, or a CSV with columns t and input names")
    p.add_argument("--Y", dest="ycsv", metavar="FILE.csv",
                   help="inverse run without a cycle: CSV with t and each prescribed output (and optionally "
                        "its derivatives as der(y), der(der(y)), ...)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="parameter value")
    add_solver(p, "forward runs: 'auto' (default: the compiled integrator, numba, wherever it applies, "
                  "else LSODA, saying why), scipy's LSODA, RK45, BDF, Radau, ..., or 'compiled' "
                  "(compiled:dopri5, compiled:rodas4); inverse runs: 'auto' (default: the compiled loop, numba, "
                  "of an algebraic model, 'bdf2' for stable zero dynamics), a scipy method, 'compiled' (numba: "
                  "the algebraic loop or BDF2 step by step) or 'numpy' (the NumPy passes)")
    add_grid(p)
    add_fuel(p)
    p.add_argument("--csv", metavar="OUT.csv",
                   help="write t, states, inputs, outputs, cycle, each header with its unit ('-': to stdout, "
                        "the summary then to stderr)")
    p.add_argument("--plot", metavar="OUT.png|OUT.svg",
                   help="plot the speed against the cycle and its tolerance band, the deviation, the other "
                        "outputs, the inputs and the states, each in its declared unit")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--method", choices=("causal", "picard"),
                   help="inverse runs with zero dynamics: force the causal solution (BDF2) or the non-causal one "
                        "(the Picard iteration); default: by the class of the zero dynamics along the trajectory")
    p.add_argument("--strict", action="store_true",
                   help=f"exit with status {EXIT_INFEASIBLE} when an inverse run has points without a solution "
                        "(beta singular, no psi^-1); without it such a run completes with status 0")
    p.add_argument("--keep-going", action="store_true",
                   help="write and print the results even when a variable turns NaN or infinite (a warning, "
                        "exit status 0)")
    add_interface(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    options = compile_options(args)
    params = assignments(args.set, "--set")
    args.mode = _mode(args)
    modes = ("inverse", "forward") if args.mode == "both" else (args.mode,)
    drivers = _drivers(args, modes)
    for mode in modes:
        solver_of(args.solver, mode)
    if args.csv == "-" and len(modes) > 1:
        raise UsageError("--csv -: one run goes to stdout, but --mode both makes two; give a file name")
    _check_grid(args)
    quiet = args.json or args.csv == "-"        # the summary to stderr: stdout is the JSON or the CSV
    runs: dict[str, CycleRun] = {}
    results = {}
    failure = None
    for mode in modes:
        try:
            _run_mode(mode, args, options, params, drivers[mode], runs, results)
        except Exception as err:
            if not results:
                raise
            failure = err                # --mode both: the finished inverse run is kept and written
            break
    units = {}
    for result in results.values():
        units.update(result.units)
    if len(runs) == 2:
        _print_comparison(runs["inverse"], runs["forward"], args.json, _summary_stream(args))
    if args.json:
        _print_json(runs, results)
    if args.csv:
        _write_csv(args.csv, results, units, quiet, args.mode == "both")
    if args.plot:
        _write_plot(Path(args.plot), args, runs, results, units)
    if failure is not None:
        print("mdlc: the forward run failed; the results of the inverse run were kept", file=sys.stderr)
        raise failure
    return _status(results, args.strict)


def _status(results: dict, strict: bool) -> int:
    """EXIT_OK, or with ``strict`` EXIT_INFEASIBLE where an inverse run has points without a
    solution; either way the command says that it completed with infeasible stretches."""
    counts = {}
    for label, result in results.items():
        unsolved = unsolved_points(result)
        if unsolved is not None and unsolved.any():
            counts[label] = int(np.count_nonzero(unsolved))
    if not counts:
        return EXIT_OK
    which = ", ".join(f"{label}: {n} point{'s' if n != 1 else ''}" for label, n in counts.items())
    print(f"mdlc: completed with infeasible stretches ({which} without a solution; the inputs are held "
          "there, see the summary)", file=sys.stderr)
    return EXIT_INFEASIBLE if strict else EXIT_OK


def _check_grid(args: argparse.Namespace) -> None:
    """The output grid's options, before anything is compiled."""
    if not (args.dt > 0) or not np.isfinite(args.dt):
        raise UsageError(f"--dt {args.dt:g}: must be a positive number of seconds")
    if args.t_end is not None and not (np.isfinite(args.t_end) and args.t_end > 0):
        raise UsageError(f"--t-end {args.t_end:g}: must be a positive number of seconds")
    if args.t_end is not None and args.t_end / args.dt > MAX_POINTS:
        raise UsageError(f"--t-end {args.t_end:g} with --dt {args.dt:g}: {args.t_end / args.dt:.3g} points, "
                         f"more than the {MAX_POINTS:.0e} a run may have")


def _run_mode(mode: str, args, options, params: dict, driver, runs: dict, results: dict) -> None:
    """One run (over the cycle, or the given signals), its summary printed; a run whose values
    turn NaN or infinite fails (exit 1) unless --keep-going."""
    module = load(args.file, mode, options)
    _check_parameters(module, params)
    if args.cycle is not None:
        cycle_run = _cycle_run(module, mode, args, params, driver)
        _check_finite(module, mode, cycle_run.result, args.keep_going)
        runs[mode] = cycle_run
        results[f"{mode} ({_short(cycle_run.driver)})"] = cycle_run.result
        _print_summary(cycle_run, args.json, f"{mode} run" if args.mode == "both" else "", _summary_stream(args))
    else:
        result = signals.simulate(module, mode, args, params)
        _check_finite(module, mode, result, args.keep_going)
        results[mode] = result
        _print_plain(result, args.json, result.units, _summary_stream(args))


def _check_finite(module, mode: str, result, keep_going: bool) -> None:
    found = first_nonfinite(result, module)
    if found is None:
        return
    text = found.message(f"{mode} run of {module.MODEL}")
    if not keep_going:
        raise SimulationError(f"{text}\n  (nothing written; --keep-going writes the results anyway)")
    print(f"mdlc: warning: {text}", file=sys.stderr)


def _short(driver: str) -> str:
    """A run's driver as its label names it: ``auto (SIMC)`` for the derived one, else its spec."""
    return driver.partition(":")[0] if driver.startswith(AUTO_DRIVER) else driver


def _mode(args: argparse.Namespace) -> str:
    """``--mode``, or the mode of what is given: inverse on a cycle or --Y, else forward (--input,
    or --t-end alone for a model without inputs)."""
    if args.cycle is None and not args.input and not args.ycsv and args.t_end is None:
        raise UsageError("give a drive cycle (--cycle NEDC), forward inputs (--input), outputs (--Y), "
                         "or --t-end for a model without inputs")
    if args.mode is not None:
        return args.mode
    return "inverse" if args.cycle is not None or args.ycsv else "forward"


def _summary_stream(args: argparse.Namespace):
    """Where the summaries go: stderr when stdout carries the CSV (--csv -), else stdout."""
    return sys.stderr if args.csv == "-" else sys.stdout


def _drivers(args: argparse.Namespace, modes) -> dict[str, str | None]:
    """The driver of each mode's run: PID specs are for forward runs, the others for inverse ones."""
    drivers: dict[str, str | None] = {m: None for m in modes}
    for spec in args.driver:
        try:
            kind = "forward" if spec.strip().lower() == AUTO_DRIVER or isinstance(parse_driver(spec), PIDDriver) \
                else "inverse"
        except ValueError as err:
            raise UsageError(f"--driver {spec}: {err.args[0] if err.args else err}") from None
        what = "PID" if kind == "forward" else "smoothing"
        if kind not in drivers:
            raise UsageError(f"--driver {spec}: a {what} driver is for {kind} runs, but --mode is {args.mode}")
        if drivers[kind] is not None:
            raise UsageError(f"--driver {spec}: a second {what} driver (the first is {drivers[kind]}); "
                             f"give one driver per run")
        drivers[kind] = spec
    return drivers


def _check_parameters(module, params: dict) -> None:
    bindings = getattr(module, "PARAMETER_BINDINGS", {})
    for name in params:
        if name in bindings:                 # an alias sets the parameter it is bound to
            try:
                parameter_name(name, module.PARAMETERS, bindings)
            except KeyError as err:
                raise UsageError(f"--set {name}: {err.args[0]}") from None
        elif name not in module.PARAMETERS:
            hint = get_close_matches(name, list(module.PARAMETERS), n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise UsageError(f"--set {name}: {module.MODEL} has no parameter {name!r}{more}")


def _cycle_run(module, mode: str, args: argparse.Namespace, params: dict, driver: str | None) -> CycleRun:
    """One run over the drive cycle, with a progress bar on the terminal."""
    cycle = cycle_of(args)
    end = cycle.t[-1] if args.t_end is None else min(args.t_end, cycle.t[-1])
    with Progress(end, label=f"{mode} {module.MODEL} on {cycle.name}", start=cycle.t[0]) as bar:
        extra = {"progress": bar.update} if mode == "forward" else {}
        extra.update(solver_options(args, mode))
        if mode == "inverse" and args.method:
            extra["method"] = args.method
        cycle_run = run_cycle(module, cycle, driver, p=params, dt=args.dt, t_end=args.t_end, gear=args.gear,
                              idle_flow=idle_flow_kg(args), density=args.fuel_density, **extra)
        bar.update(end)
    return cycle_run


# ============================================================================ what is printed and written

def _print_summary(cycle_run: CycleRun, as_json: bool, label: str = "", out=sys.stdout) -> None:
    if as_json:
        return
    if label:
        print(f"== {label}", file=out)
    print(cycle_run.summary.table(), file=out)


def _print_plain(result, as_json: bool, units: dict, out=sys.stdout) -> None:
    """The ranges of the run's outputs, inputs and states (each with its unit), and its solver's figures."""
    if as_json:
        return
    st = result.stats
    print(f"{result.model} ({result.mode}): {len(result.t)} points over {result.t[0]:g}..{result.t[-1]:g} s",
          file=out)
    groups = (("outputs", result.outputs), ("inputs", result.inputs), ("states", result.states))
    shown: set = set()
    for title, group in groups:
        group = [n for n in group if n not in shown]
        if not group:
            continue
        print(f"  {title}:", file=out)
        for name in group:
            v = result[name]
            unit = units.get(name, "") if units.get(name) != "1" else ""     # (dimensionless: no unit)
            print(f"    {name}: {float(np.min(v)):.6g} .. {float(np.max(v)):.6g}{' ' + unit if unit else ''}",
                  file=out)
        shown.update(group)
    keys = ("method", "steps", "rhs_evaluations", "events", "iterations", "wall_time")
    print("  " + ", ".join(f"{k} {st[k]:.4g}" if isinstance(st.get(k), float) else f"{k} {st[k]}"
                           for k in keys if k in st), file=out)
    if "zero_dynamics" in st:
        print(f"  zero dynamics: {st['zero_dynamics']}", file=out)


def _f(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _faster(inverse_s: float, forward_s: float) -> tuple[str, str]:
    """The comparison's "faster run" cells: the faster run's column says by how much (the inverse
    is not always the faster: a stiff zero dynamics takes more steps than the forward's)."""
    if forward_s >= inverse_s:
        return f"{forward_s / inverse_s:.1f}x", ""
    return "", f"{inverse_s / forward_s:.1f}x"


def _print_comparison(inv: CycleRun, fwd: CycleRun, as_json: bool, out=sys.stdout) -> None:
    if as_json:
        return
    a, b = inv.summary, fwd.summary
    print("== comparison", file=out)
    for mode, s in (("inverse", a), ("forward", b)):
        if not s.follows_cycle():
            print(f"note: the {mode} run does not follow the cycle ({s.off_cycle()}); its fuel and distance "
                  "are not those of the cycle's", file=out)
    rows = [("", "inverse", "forward"),
            ("driver", inv.driver, fwd.driver),
            ("fuel [l/100 km]", _f(a.fuel_l_per_100km, 3), _f(b.fuel_l_per_100km, 3)),
            ("distance [km]", _f(a.distance_m / 1e3, 3), _f(b.distance_m / 1e3, 3)),
            ("tracking RMS [km/h]", _f(a.tracking_rms and a.tracking_rms * 3.6, 3),
             _f(b.tracking_rms and b.tracking_rms * 3.6, 3)),
            ("outside band [%]", _f(a.outside_band and 100 * a.outside_band, 2),
             _f(b.outside_band and 100 * b.outside_band, 2)),
            ("infeasible stretches", str(len(a.stretches)), str(len(b.stretches))),
            ("wall time [s]", _f(a.wall_time, 4), _f(b.wall_time, 4)),
            ("steps", str(a.steps), str(b.steps))]
    if a.wall_time and b.wall_time:
        rows.append(("faster run", *_faster(a.wall_time, b.wall_time)))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    for r in rows:
        print(f"{r[0]:<{w0}}  {r[1]:>{w1}}  {r[2]}", file=out)


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _print_json(runs: dict[str, CycleRun], results: dict) -> None:
    if runs:
        out = {m: r.summary.to_dict() for m, r in runs.items()}
    else:
        out = {m: {"stats": {k: v for k, v in r.stats.items() if isinstance(v, (int, float, str))}}
               for m, r in results.items()}
    print(json.dumps(out, indent=2, default=_json_default))


def _write_csv(target: str, results: dict, units: dict, quiet: bool, both: bool) -> None:
    """One CSV per run (``OUT_inverse.csv``, ``OUT_forward.csv`` with --mode both); ``-``: stdout."""
    if target == "-":
        next(iter(results.values())).to_csv(sys.stdout, units=units)
        return
    path, paths = Path(target), []
    for mode, result in results.items():
        out = path.with_name(f"{path.stem}_{mode.split()[0]}{path.suffix}") if both else path
        out.parent.mkdir(parents=True, exist_ok=True)
        result.to_csv(out, units=units)
        paths.append(str(out))
    print(f"csv: {', '.join(paths)}", file=sys.stderr if quiet else sys.stdout)


def _write_plot(path: Path, args: argparse.Namespace, runs: dict[str, CycleRun], results: dict,
                units: dict) -> None:
    from mdlsim.stdlib.plotting import plot_runs    # matplotlib: imported only when a plot is asked for
    first = next(iter(results.values()))
    speed = speed_output(load(args.file, next(iter(runs)), compile_options(args))) if runs else None
    path.parent.mkdir(parents=True, exist_ok=True)
    plot_runs(results, cycle=next(iter(runs.values())).cycle if runs else None, path=path,
              title=f"{first.model} on {args.cycle}" if args.cycle else first.model, units=units, speed=speed)
    quiet = args.json or args.csv == "-"
    print(f"plot: {path}", file=sys.stderr if quiet else sys.stdout)
