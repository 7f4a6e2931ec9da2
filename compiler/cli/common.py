"""What the commands of ``mdlc`` share: the exit statuses, the usage error, the options more than
one command takes (``--path``, the inverse interface, the run on a drive cycle) and their reading."""
from __future__ import annotations

import argparse

from mdlsim.stdlib.cycles import CYCLE_NAMES, Cycle, CycleError, load_cycle

from ..pipeline import Options

EXIT_OK, EXIT_MODEL_ERROR, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
#: with --strict: the run completed, but an inverse run has points without a solution (the
#: summary lists the stretches; without --strict such a run exits with EXIT_OK)
EXIT_INFEASIBLE = 4
EXIT_INTERRUPTED = 130                   # 128 + SIGINT, as a shell reports it
EXIT_SIGPIPE = 141                       # 128 + SIGPIPE: the reader of the output went away
G_PER_S = 1e-3                           # --idle-flow is in g/s, the runs take kg/s

#: forward runs take any scipy method; inverse runs these two by their defaults (no ``method``)
_INVERSE_DEFAULT_SOLVERS = ("lsoda", "bdf2")


class UsageError(Exception):
    """A wrong command line (bad option value, missing file): exit status 2."""


# ============================================================================ options

def add_path(p: argparse.ArgumentParser) -> None:
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra folder to search for classes (after the file's own folder and MDLPATH)")


def add_interface(p: argparse.ArgumentParser) -> None:
    """The class to compile and the inverse problem's interface, then ``--path``."""
    p.add_argument("--model", help="class to compile when the file holds several")
    p.add_argument("--inputs", metavar="U1,U2", help="inputs to solve for (overrides the inverse annotation)")
    p.add_argument("--outputs", metavar="Y1,Y2", help="outputs to prescribe (overrides the inverse annotation)")
    p.add_argument("--eta", metavar="X1,X2", help="zero-dynamics coordinates (overrides the compiler's choice)")
    p.add_argument("--at", action="append", metavar="NAME=VALUE,...",
                   help="operating point for the zero-dynamics linearisation (default: start values)")
    add_path(p)


def add_cycle(p: argparse.ArgumentParser, default: str | None, help: str) -> None:
    p.add_argument("--cycle", default=default, metavar="|".join(CYCLE_NAMES) + "|file.csv", help=help)
    p.add_argument("--speed-unit", help="speed unit of a cycle CSV without one in its header (kmh, mph, mps)")


def add_grid(p: argparse.ArgumentParser) -> None:
    """The solver's tolerance, the output grid, the end time and the gear signal."""
    p.add_argument("--rtol", type=float, default=None, help="relative tolerance of forward runs (default 1e-6)")
    p.add_argument("--dt", type=float, default=0.1, help="output grid step in s (default 0.1)")
    p.add_argument("--t-end", type=float, help="stop at this time (s)")
    p.add_argument("--gear", choices=("auto", "shift"), default="auto",
                   help="gear signal: the cycle's schedule (auto) or the shift strategy")


def add_fuel(p: argparse.ArgumentParser) -> None:
    p.add_argument("--idle-flow", type=float, default=0.15, help="idle fuel flow in g/s (default 0.15)")
    p.add_argument("--fuel-density", type=float, default=0.745, help="fuel density in kg/l (default 0.745)")


# ============================================================================ reading them

def names(text: str | None) -> tuple[str, ...] | None:
    """``a,b`` → ``("a", "b")``; None stays None."""
    if text is None:
        return None
    return tuple(n.strip() for n in text.split(",") if n.strip())


def assignments(items, what: str) -> dict[str, float]:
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


def compile_options(args: argparse.Namespace) -> Options:
    """The compiler's options from ``add_interface``'s arguments."""
    return Options(model=getattr(args, "model", None), inputs=names(getattr(args, "inputs", None)),
                   outputs=names(getattr(args, "outputs", None)), eta=names(getattr(args, "eta", None)),
                   paths=tuple(args.path), at=tuple(sorted(assignments(getattr(args, "at", None), "--at").items())))


def solver_options(args: argparse.Namespace, mode: str) -> dict:
    """``method`` (and ``rtol``) for a run's ``simulate``, from ``--solver`` and ``--rtol``."""
    extra = {}
    if mode == "forward":
        extra["method"] = args.solver
        if args.rtol is not None:
            extra["rtol"] = args.rtol
    elif args.solver.lower() not in _INVERSE_DEFAULT_SOLVERS:
        extra["method"] = args.solver
    return extra


def cycle_of(args: argparse.Namespace) -> Cycle:
    """The drive cycle ``--cycle`` names (a bad name or file is a usage error)."""
    try:
        return load_cycle(args.cycle, speed_unit=args.speed_unit)
    except CycleError as err:
        raise UsageError(str(err)) from None
    except FileNotFoundError:
        raise UsageError(f"no such cycle or file: {args.cycle}") from None
