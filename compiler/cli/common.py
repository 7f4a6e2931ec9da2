"""What the commands of ``mdlc`` share: the exit statuses, the usage error, the options more than
one command takes (``--path``, the inverse interface, the run on a drive cycle) and their reading."""
from __future__ import annotations

import argparse
import os

from mdlsim.stdlib.cycles import CYCLE_NAMES, Cycle, CycleError, load_cycle
from mdlsim.stdlib.runtime.forward_problem import SOLVER_VARIABLE

from ..pipeline import Options

EXIT_OK, EXIT_MODEL_ERROR, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
#: with --strict: the run completed, but an inverse run has points without a solution (the
#: summary lists the stretches; without --strict such a run exits with EXIT_OK)
EXIT_INFEASIBLE = 4
EXIT_INTERRUPTED = 130                   # 128 + SIGINT, as a shell reports it
EXIT_SIGPIPE = 141                       # 128 + SIGPIPE: the reader of the output went away
G_PER_S = 1e-3                           # --idle-flow is in g/s, the runs take kg/s


def idle_flow_kg(args):
    """--idle-flow in kg/s (None: the run's default, see CycleSettings)."""
    return None if args.idle_flow is None else args.idle_flow * G_PER_S

#: scipy's solve_ivp methods (either run takes them: forward runs the model, inverse runs stable
#: zero dynamics)
SCIPY_METHODS = ("LSODA", "RK45", "RK23", "DOP853", "Radau", "BDF")
#: the default --solver: forward runs on the compiled integrator wherever it applies (else LSODA,
#: saying why), inverse runs on their default (the compiled loop of an algebraic model, BDF2 for stable
#: zero dynamics)
AUTO_SOLVER = "auto"
#: --solver values of forward runs besides scipy's: auto, the compiled integrator (numba)
FORWARD_SOLVERS = (AUTO_SOLVER,) + SCIPY_METHODS + ("compiled", "compiled:auto", "compiled:dopri5",
                                                    "compiled:rodas4")
#: --solver values of inverse runs: BDF2 (the default; "auto" and "lsoda" mean it too), the Picard
#: iteration, the numba flavour, the NumPy passes only, or a scipy method
INVERSE_SOLVERS = (AUTO_SOLVER, "bdf2", "lsoda", "picard", "compiled", "numpy") + SCIPY_METHODS[1:]
#: inverse --solver values that mean the default (no ``method``)
_INVERSE_DEFAULT_SOLVERS = (AUTO_SOLVER, "lsoda", "bdf2")

#: the environment variables every command reads (``mdlc --help`` and the README list them)
ENVIRONMENT = """\
environment variables:
  MDLPATH          folders searched for classes, separated by ':' (after the model file's own
                   folder, before --path)
  MDLSIM_CACHE     folder of the cache of generated modules (default: $XDG_CACHE_HOME/mdlsim,
                   else ~/.cache/mdlsim)
  XDG_CACHE_HOME   the user's cache folder, where MDLSIM_CACHE is not set
  NUMBA_CACHE_DIR  where numba keeps the compiled integrator and model functions (default: the
                   __pycache__ folders next to them)
  MDLSIM_SOLVER    the default --solver, and of simulate() in Python (default: auto, the
                   compiled integrator wherever it applies; e.g. LSODA to keep to scipy's)
"""


class UsageError(Exception):
    """A wrong command line (bad option value, missing file): exit status 2."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """argparse's help, the description and the examples as written, each option's default
    appended where it has one and its help does not say it, repeatable options marked."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if isinstance(action, argparse._AppendAction) and "repeatable" not in text:
            text += "; repeatable"
        default = action.default
        if (action.option_strings and "default" not in text and default not in (None, False, [], argparse.SUPPRESS)
                and not isinstance(action, (argparse._StoreTrueAction, argparse._AppendAction))):
            text += " (default: %(default)s)"
        return text


def describe(p: argparse.ArgumentParser, description: str, examples: str) -> None:
    """A command's description and examples (``mdlc COMMAND --help``), in the house formatter."""
    p.description = description
    p.epilog = "examples:\n" + examples.rstrip() + "\n\n" + ENVIRONMENT
    p.formatter_class = HelpFormatter


# ============================================================================ values

def _number(text: str, ok, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not ok(value):
        raise argparse.ArgumentTypeError(f"{text} is not {what}")
    return value


def positive(text: str) -> float:
    """An option value > 0 (a step, a tolerance, a density)."""
    return _number(text, lambda v: v > 0 and v < float("inf"), "a positive number")


def nonnegative(text: str) -> float:
    """An option value >= 0 (a flow)."""
    return _number(text, lambda v: 0 <= v < float("inf"), "a number >= 0")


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
    p.add_argument("--rtol", type=positive, default=None, help="relative tolerance of forward runs (default 1e-6)")
    p.add_argument("--dt", type=float, default=0.1, help="output grid step in s (default 0.1)")
    p.add_argument("--t-end", type=float, help="stop at this time (s)")
    p.add_argument("--gear", choices=("auto", "shift"), default="auto",
                   help="gear signal: the cycle's schedule (auto) or the shift strategy")


def add_fuel(p: argparse.ArgumentParser) -> None:
    p.add_argument("--idle-flow", type=nonnegative, default=None,
                   help="idle fuel flow in g/s (default 0.15; a hybrid's: 0, its engine stops)")
    p.add_argument("--fuel-density", type=positive, default=0.745, help="fuel density in kg/l (default 0.745)")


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


def default_solver() -> str:
    """The default ``--solver``: ``$MDLSIM_SOLVER``, else ``auto``."""
    return os.environ.get(SOLVER_VARIABLE, "").strip() or AUTO_SOLVER


def add_solver(p: argparse.ArgumentParser, text: str) -> None:
    """``--solver``, its default ``default_solver()`` (``auto`` unless ``$MDLSIM_SOLVER`` says)."""
    p.add_argument("--solver", default=default_solver(), metavar="METHOD", help=text)


def solver_of(text: str, mode: str) -> str:
    """The ``--solver`` value as the runs take it (scipy's names in their case), or a usage error
    naming the values that ``mode``'s runs take."""
    known = FORWARD_SOLVERS if mode == "forward" else INVERSE_SOLVERS
    by_lower = {k.lower(): k for k in known}
    if text.lower() not in by_lower:
        raise UsageError(f"--solver {text}: not a solver of {mode} runs (they take: {', '.join(known)})")
    return by_lower[text.lower()]


def solver_options(args: argparse.Namespace, mode: str) -> dict:
    """``method`` (and ``rtol``) for a run's ``simulate``, from ``--solver`` and ``--rtol``."""
    extra = {}
    solver = solver_of(args.solver, mode)
    if mode == "forward":
        extra["method"] = solver
        if args.rtol is not None:
            extra["rtol"] = args.rtol
    elif solver.lower() not in _INVERSE_DEFAULT_SOLVERS:
        extra["method"] = solver
    return extra


def cycle_of(args: argparse.Namespace) -> Cycle:
    """The drive cycle ``--cycle`` names (a bad name or file is a usage error)."""
    try:
        return load_cycle(args.cycle, speed_unit=args.speed_unit)
    except CycleError as err:
        raise UsageError(str(err)) from None
    except FileNotFoundError:
        raise UsageError(f"no such cycle or file: {args.cycle}") from None
