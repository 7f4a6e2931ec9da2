"""The sub-commands of ``mdlc`` beyond ``check``: compile, info, simulate."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from mdlsim.dsl.diagnostics import MdlError


class UsageError(Exception):
    """A wrong command line (bad option value, missing file): exit status 2."""


def _names(text: str | None):
    if text is None:
        return None
    return tuple(n.strip() for n in text.split(",") if n.strip())


def _assignments(items, what: str) -> dict[str, float]:
    """``name=value`` pairs (repeatable, or comma-separated)."""
    out: dict[str, float] = {}
    for item in items or ():
        for part in item.split(","):
            part = part.strip()
            if not part:
                continue
            name, eq, value = part.partition("=")
            if not eq:
                raise UsageError(f"{what}: expected name=value, got {part!r}")
            try:
                out[name.strip()] = float(value)
            except ValueError:
                raise UsageError(f"{what}: {name.strip()}={value.strip()!r} is not a number") from None
    return out


def _options(args):
    from .pipeline import Options
    return Options(model=getattr(args, "model", None), inputs=_names(getattr(args, "inputs", None)),
                   outputs=_names(getattr(args, "outputs", None)), eta=_names(getattr(args, "eta", None)),
                   paths=tuple(args.path), at=tuple(sorted(_assignments(getattr(args, "at", None), "--at").items())))


def _interface_args(p) -> None:
    p.add_argument("--model", help="class to compile when the file holds several")
    p.add_argument("--inputs", metavar="U1,U2", help="inputs to solve for (overrides the inverse annotation)")
    p.add_argument("--outputs", metavar="Y1,Y2", help="outputs to prescribe (overrides the inverse annotation)")
    p.add_argument("--eta", metavar="X1,X2", help="zero-dynamics coordinates (overrides the compiler's choice)")
    p.add_argument("--at", action="append", metavar="NAME=VALUE,...",
                   help="operating point for the zero-dynamics linearisation (default: start values)")


def register(sub, add_common) -> None:
    p = sub.add_parser("compile", help="generate the forward or inverse simulation module")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--mode", choices=("forward", "inverse"), default="forward")
    p.add_argument("-o", "--output", metavar="OUT.py", help="write the module here (default: stdout)")
    _interface_args(p)
    add_common(p)
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("info", help="states, equations, blocks, index reduction; relative degree, eta, "
                                    "zero dynamics")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    _interface_args(p)
    add_common(p)
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("simulate", help="simulate a model over a drive cycle (or given inputs/outputs)")
    p.add_argument("file", metavar="FILE")
    p.add_argument("--mode", choices=("inverse", "forward", "both"), default="inverse")
    p.add_argument("--cycle", metavar="NEDC|FTP75|UDDS|HWFET|file.csv",
                   help="drive cycle (speed in the CSV header's unit, e.g. time_s,speed_kmh)")
    p.add_argument("--speed-unit", help="speed unit of a cycle CSV without one in its header (kmh, mph, mps)")
    p.add_argument("--driver", action="append", default=[], metavar="SPEC",
                   help="smooth:a=5 | lowpass:tau=2 | pid:kp=8e-5,ki=1e-6,kd=0 (with --mode both: one of each)")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE|FILE.csv",
                   help="forward run without a cycle: a constant input, or a CSV with columns t and input names")
    p.add_argument("--Y", dest="ycsv", metavar="FILE.csv",
                   help="inverse run without a cycle: CSV with t and each prescribed output (and optionally "
                        "its derivatives as der(y), der(der(y)), ...)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="parameter value")
    p.add_argument("--solver", default="LSODA", metavar="METHOD",
                   help="forward runs: scipy's LSODA (default), RK45, BDF, Radau, ..., or 'compiled' "
                        "(numba, pip install mdlsim[fast]); inverse runs: 'bdf2' (default) or a scipy "
                        "method for stable zero dynamics, or 'compiled' (numba: the algebraic loop or BDF2 "
                        "step by step)")
    p.add_argument("--rtol", type=float, default=None, help="relative tolerance of forward runs (default 1e-6)")
    p.add_argument("--dt", type=float, default=0.1, help="output grid step in s (default 0.1)")
    p.add_argument("--t-end", type=float, help="stop at this time (s)")
    p.add_argument("--gear", choices=("auto", "shift"), default="auto",
                   help="gear signal: the cycle's schedule (auto) or the shift strategy")
    p.add_argument("--idle-flow", type=float, default=0.15, help="idle fuel flow in g/s (default 0.15)")
    p.add_argument("--fuel-density", type=float, default=0.745, help="fuel density in kg/l (default 0.745)")
    p.add_argument("--csv", metavar="OUT.csv", help="write t, states, inputs, outputs, cycle")
    p.add_argument("--plot", metavar="OUT.png|OUT.svg", help="plot speed, inputs, states and tracking")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    _interface_args(p)
    add_common(p)
    p.set_defaults(func=cmd_simulate)

    from . import sweep_command; sweep_command.register(sub, add_common)


# ============================================================================ compile

def cmd_compile(args) -> int:
    from .pipeline import generate, write_atomic
    text, _ = generate(args.file, args.mode, _options(args))
    if args.output:
        out = Path(args.output)
        write_atomic(out, text)
        print(f"wrote {out} ({args.mode} module of {_.statespace.name})", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return 0


# ============================================================================ info

def info_dict(path, options) -> dict:
    """What ``mdlc info --json`` prints (docs/architecture.md lists the keys)."""
    from .inversion import invert
    from .pipeline import analyse_file
    from .algebra import NewtonBlock
    compiled = analyse_file(path, options)
    ss = compiled.statespace
    st = compiled.structured
    blocks = [len(b.unknowns) if isinstance(b, NewtonBlock) else 1 for b in ss.blocks]
    info = {
        "model": ss.name,
        "file": str(path),
        "description": ss.description,
        "states": list(ss.states),
        "inputs": list(ss.inputs),
        "known_inputs": list(ss.known),
        "outputs": list(ss.outputs),
        "extra_outputs": list(ss.extra_outputs),
        "parameters": {n: float(ss.parameter_values[n]) for n in ss.parameters},
        "n_equations": compiled.structured.n_equations,
        "n_variables": len(compiled.flat.variables),
        "aliases_eliminated": len(st.aliases),
        "blocks": {"count": len(blocks), "sizes": sorted(set(blocks)),
                   "newton_blocks": sum(1 for b in ss.blocks if isinstance(b, NewtonBlock))},
        "index_reduction": {"index": st.reduction.index,
                            "differentiated_equations": list(st.reduction.differentiated),
                            "dummy_derivatives": list(st.reduction.dummy_derivatives)},
        "events": [str(e.condition) for e in ss.events],
    }
    try:
        inv = invert(ss, dict(options.at))
    except MdlError as err:
        if st.inverse is not None or options.inputs or options.outputs:
            raise
        info.update(relative_degree=None, eta=None, zero_dynamics_dim=None, zero_dynamics_eigenvalues=None,
                    zero_dynamics_class=None, inverse_error=err.diagnostics[0].message)
        return info
    info.update(
        relative_degree=list(inv.relative_degree),
        eta=list(inv.eta),
        eta_reason=inv.eta_reason,
        psi_inverse="closed form" if inv.psi_closed else "numeric (Newton)",
        inputs_affine=inv.affine,
        zero_dynamics_dim=len(inv.eta),
        zero_dynamics_eigenvalues=[[float(np.real(e)), float(np.imag(e))] for e in inv.zd_eigenvalues],
        zero_dynamics_class=inv.zd_class,
        zero_dynamics_linear=bool(inv.zd_linear),
        operating_point={"source": inv.operating_point.source,
                         **{k: float(v) for k, v in inv.operating_point.values.items()}},
        decoupling_matrix=inv.decoupling.tolist(),
        relative_degree_fails_where=list(inv.singular_where),
    )
    return info


def _format_info(info: dict) -> str:
    lines = [f"model {info['model']}" + (f": {info['description']}" if info.get("description") else "")]
    add = lines.append
    add(f"  states ({len(info['states'])}): {', '.join(info['states']) or '(none)'}")
    add(f"  inputs solved for: {', '.join(info['inputs']) or '(none)'}"
        + (f"; known inputs: {', '.join(info['known_inputs'])}" if info["known_inputs"] else ""))
    add(f"  prescribed outputs: {', '.join(info['outputs']) or '(none)'}"
        + (f"; other outputs: {', '.join(info['extra_outputs'])}" if info["extra_outputs"] else ""))
    add(f"  {info['n_equations']} equations, {len(info['parameters'])} parameters, "
        f"{info['aliases_eliminated']} aliases eliminated, {info['blocks']['count']} blocks "
        f"(sizes {info['blocks']['sizes']}, {info['blocks']['newton_blocks']} solved by Newton)")
    red = info["index_reduction"]
    if red["index"] > 1:
        add(f"  index {red['index']}: reduced by differentiating {len(red['differentiated_equations'])} "
            f"equation(s) (Pantelides); dummy derivatives for: {', '.join(red['dummy_derivatives']) or '(none)'}")
        for eq in red["differentiated_equations"]:
            add(f"    differentiated: {eq}")
    else:
        add("  index 1: no index reduction needed")
    if info["events"]:
        add(f"  switching conditions (events): {'; '.join(info['events'])}")
    if info.get("relative_degree") is None:
        add(f"  inverse: not available ({info.get('inverse_error')})")
        return "\n".join(lines)
    add(f"  relative degree: {tuple(info['relative_degree'])}")
    if info["zero_dynamics_dim"] == 0:
        add("  zero dynamics: none (the inverse model is algebraic)")
    else:
        eig = ", ".join(f"{re:.4g}" + (f"{im:+.4g}j" if im else "") for re, im in info["zero_dynamics_eigenvalues"])
        add(f"  eta = ({', '.join(info['eta'])}): {info['eta_reason']}")
        add(f"  zero dynamics: dimension {info['zero_dynamics_dim']}, {info['zero_dynamics_class']}, "
            f"eigenvalues {eig} at the operating point ({info['operating_point']['source']})"
            + (" (linear: solved exactly)" if info.get("zero_dynamics_linear") else ""))
    add(f"  psi^-1: {info['psi_inverse']}; inputs enter {'affinely' if info['inputs_affine'] else 'non-affinely'}")
    if info["relative_degree_fails_where"]:
        add(f"  the relative degree is undefined where {'; '.join(info['relative_degree_fails_where'])}")
    return "\n".join(lines)


def cmd_info(args) -> int:
    info = info_dict(args.file, _options(args))
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(_format_info(info))
    return 0


# ============================================================================ simulate

def _read_table(path: str) -> tuple[list[str], np.ndarray]:
    import csv
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise UsageError(f"cannot read {path}: {exc.strerror}") from None
    rows = [r for r in rows if r and not r[0].lstrip().startswith("#")]
    if len(rows) < 3:
        raise UsageError(f"{path}: needs a header row and at least two data rows")
    header = [h.strip() for h in rows[0]]
    try:
        data = np.array([[float(c) for c in r] for r in rows[1:]], dtype=float)
    except ValueError as exc:
        raise UsageError(f"{path}: not a numeric table ({exc})") from None
    if data.shape[1] != len(header):
        raise UsageError(f"{path}: {len(header)} columns in the header, {data.shape[1]} in the rows")
    tcol = next((k for k, h in enumerate(header) if h.lower() in ("t", "time", "time_s", "t_s")), None)
    if tcol is None:
        raise UsageError(f"{path}: no time column (t, time or time_s)")
    if np.any(np.diff(data[:, tcol]) <= 0):
        bad = int(np.nonzero(np.diff(data[:, tcol]) <= 0)[0][0]) + 3
        raise UsageError(f"{path}, line {bad}: time does not increase")
    order = [tcol] + [k for k in range(len(header)) if k != tcol]
    return [header[k] for k in order], data[:, order].T


def _print_summary(run, as_json: bool, label: str = "") -> None:
    if as_json:
        return
    if label:
        print(f"== {label}")
    print(run.summary.table())


def cmd_simulate(args) -> int:
    from mdlsim.stdlib.cycles import CycleError, load_cycle
    from mdlsim.stdlib.simulation import DEFAULT_FORWARD_DRIVER, DEFAULT_INVERSE_DRIVER, run_cycle
    from .pipeline import load

    options = _options(args)
    params = _assignments(args.set, "--set")
    modes = ("inverse", "forward") if args.mode == "both" else (args.mode,)
    drivers = {m: None for m in modes}
    for spec in args.driver:
        kind = "forward" if spec.strip().lower().startswith("pid") else "inverse"
        if kind not in drivers:
            raise UsageError(f"--driver {spec}: a {'PID' if kind == 'forward' else 'smoothing'} driver is for "
                             f"{kind} runs, but --mode is {args.mode}")
        drivers[kind] = spec
    results = {}
    runs = {}
    if args.cycle is None and not args.input and not args.ycsv:
        raise UsageError("give a drive cycle (--cycle NEDC), forward inputs (--input) or outputs (--Y)")
    for mode in modes:
        module = load(args.file, mode, options)
        _check_parameters(module, params)
        if args.cycle is not None:
            try:
                cycle = load_cycle(args.cycle, speed_unit=args.speed_unit)
            except CycleError as err:
                raise UsageError(str(err)) from None
            except FileNotFoundError:
                raise UsageError(f"no such cycle or file: {args.cycle}") from None
            from mdlsim.stdlib.progress import Progress
            end = cycle.t[-1] if args.t_end is None else min(args.t_end, cycle.t[-1])
            with Progress(end, label=f"{mode} {module.MODEL} on {cycle.name}", start=cycle.t[0]) as bar:
                extra = {"progress": bar.update} if mode == "forward" else {}
                if mode == "forward":
                    extra["method"] = args.solver
                    if args.rtol is not None:
                        extra["rtol"] = args.rtol
                elif args.solver.lower() not in ("lsoda", "bdf2"):
                    extra["method"] = args.solver
                run = run_cycle(module, cycle, drivers[mode], p=params, dt=args.dt, t_end=args.t_end,
                                gear=args.gear, idle_flow=args.idle_flow * 1e-3, density=args.fuel_density,
                                **extra)
                bar.update(end)
            runs[mode] = run
            results[f"{mode} ({run.driver})"] = run.result
            _print_summary(run, args.json, f"{mode} run" if len(modes) > 1 else "")
        else:
            result = _simulate_signals(module, mode, args, params)
            results[mode] = result
            _print_plain(result, args.json)
    if len(runs) == 2:
        _print_comparison(runs["inverse"], runs["forward"], args.json)
    if args.json:
        out = {m: r.summary.to_dict() for m, r in runs.items()} if runs else {
            m: {"stats": {k: v for k, v in r.stats.items() if isinstance(v, (int, float, str))}} for m, r in results.items()}
        print(json.dumps(out, indent=2, default=_json_default))
    if args.csv:
        paths = []
        for mode, res in results.items():
            path = Path(args.csv)
            if len(results) > 1:
                path = path.with_name(f"{path.stem}_{mode.split()[0]}{path.suffix}")
            path.parent.mkdir(parents=True, exist_ok=True)
            res.to_csv(path)
            paths.append(str(path))
        print(f"csv: {', '.join(paths)}", file=sys.stderr if args.json else sys.stdout)
    if args.plot:
        from mdlsim.stdlib.plotting import plot_runs
        first = next(iter(results.values()))
        variables = list(first.inputs) + [s for s in first.states if s != "v"]
        path = Path(args.plot)
        path.parent.mkdir(parents=True, exist_ok=True)
        plot_runs(results, cycle=next(iter(runs.values())).cycle if runs else None, variables=variables,
                  path=path, title=f"{first.model} on {args.cycle}" if args.cycle else first.model)
        print(f"plot: {path}", file=sys.stderr if args.json else sys.stdout)
    return 0


def _json_default(obj):
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return str(obj)


def _check_parameters(module, params: dict) -> None:
    from difflib import get_close_matches
    for name in params:
        if name not in module.PARAMETERS:
            hint = get_close_matches(name, list(module.PARAMETERS), n=1)
            more = f" (did you mean {hint[0]!r}?)" if hint else ""
            raise UsageError(f"--set {name}: {module.MODEL} has no parameter {name!r}{more}")


def _simulate_signals(module, mode: str, args, params: dict):
    if mode == "forward":
        n_u = len(module.INPUTS)
        constants: dict[str, float] = {}
        table = None
        for item in args.input:
            if "=" in item and not item.lower().endswith(".csv"):
                constants.update(_assignments([item], "--input"))
            else:
                table = _read_table(item)
        if table is not None:
            names, data = table
            t = data[0]
        else:
            t_end = args.t_end if args.t_end is not None else 10.0
            t = np.arange(0.0, t_end + 0.5 * args.dt, args.dt)
            names, data = ["t"], t[None]
        u = np.empty((n_u, len(t)))
        for k, name in enumerate(module.INPUTS):
            if name in constants:
                u[k] = constants[name]
            elif name in names:
                u[k] = data[names.index(name)]
            else:
                raise UsageError(f"--input: no value for the input {name!r} (inputs: {', '.join(module.INPUTS)})")
        w = {n: data[names.index(n)] for n in module.KNOWN if n in names}
        w.update({n: v for n, v in constants.items() if n in module.KNOWN})
        for n in constants:
            if n not in module.INPUTS and n not in module.KNOWN:
                raise UsageError(f"--input: {n!r} is not an input of {module.MODEL} "
                                 f"(inputs: {', '.join(module.INPUTS + module.KNOWN)})")
        return module.simulate(t, u, p=params, w=w)
    if not args.ycsv:
        raise UsageError("an inverse run without --cycle needs --Y FILE.csv")
    names, data = _read_table(args.ycsv)
    t = data[0]
    Y = {}
    for name, r in zip(module.OUTPUTS, module.RELATIVE_DEGREE):
        rows = []
        col = name
        for k in range(r + 1):
            alternatives = [col] + ([name + "'" * k, f"{name}_{k}"] if k else [])
            hit = next((a for a in alternatives if a in names), None)
            if hit is None:
                break
            rows.append(data[names.index(hit)])
            col = f"der({col})"
        if not rows:
            raise UsageError(f"{args.ycsv}: no column for the prescribed output {name!r}")
        if len(rows) < r + 1:
            from mdlsim.stdlib.drivers import parse_driver
            spec = next((d for d in args.driver if not d.lower().startswith("pid")), "smooth:a=1")
            drv = parse_driver(spec)
            rows = list(drv.reference((t, rows[0]), t, r))
        Y[name] = np.vstack(rows)
    w = {n: data[names.index(n)] for n in module.KNOWN if n in names}
    return module.simulate(t, Y, p=params, w=w)


def _print_plain(result, as_json: bool) -> None:
    if as_json:
        return
    st = result.stats
    print(f"{result.model} ({result.mode}): {len(result.t)} points over {result.t[0]:g}..{result.t[-1]:g} s")
    for name in result.outputs:
        v = result[name]
        print(f"  {name}: {float(np.min(v)):.6g} .. {float(np.max(v)):.6g}")
    keys = ("method", "steps", "rhs_evaluations", "events", "iterations", "wall_time")
    print("  " + ", ".join(f"{k} {st[k]:.4g}" if isinstance(st.get(k), float) else f"{k} {st[k]}"
                           for k in keys if k in st))


def _print_comparison(inv, fwd, as_json: bool) -> None:
    if as_json:
        return
    a, b = inv.summary, fwd.summary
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
        rows.append(("speed-up", f"{b.wall_time / a.wall_time:.0f}x", ""))
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print("== comparison")
    for r in rows:
        print(f"{r[0]:<{w0}}  {r[1]:>{w1}}  {r[2]}")


def _f(value, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"
