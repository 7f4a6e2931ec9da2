"""The ``mdlc`` command line (README, "A short tour"; docs/architecture.md): one module per
command (``check``, ``compile``, ``info``, ``simulate``, ``sweep``), each with ``register(parser)``
for its options and ``run(args)`` returning the exit status; the options several commands take
are in ``common``.

Errors in a model are printed as diagnostics (``file:line:col: error: ...``) and the command
exits with status 1; no Python traceback reaches the user unless ``--debug`` is given.
"""
from __future__ import annotations

import argparse
import importlib
import sys
from importlib import metadata

from mdlsim.dsl.diagnostics import MdlError

from .common import EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_MODEL_ERROR, EXIT_USAGE, UsageError

#: each command's module (``mdlsim.compiler.cli.<name>``) and its line in ``mdlc --help``
COMMANDS = {
    "check": "parse, load and resolve names; report every error",
    "compile": "generate the forward or inverse simulation module",
    "info": "states, equations, blocks, index reduction; relative degree, eta, zero dynamics",
    "simulate": "simulate a model over a drive cycle (or given inputs/outputs)",
    "sweep": "run a model over the product of parameter values (design-space exploration)",
}
#: run-time errors of the runtime (SimulationError, ZeroDynamicsError): the model's or the inputs' fault
_RUN_ERRORS = ("SimulationError", "ZeroDynamicsError")


def _version() -> str:
    try:
        return metadata.version("mdlsim")
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


def _command_in(argv: list[str]) -> str | None:
    """The command an argument list names (the top level's options take no values)."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The parser of ``mdlc``, with the options of ``command`` (default: of every command).

    Only the command that runs is imported: ``mdlc check`` does not load sympy, scipy or the
    simulation tools."""
    parser = argparse.ArgumentParser(
        prog="mdlc", description="Compile and simulate .mdl powertrain models, forward or inverse.")
    parser.add_argument("--version", action="version", version=f"mdlc (mdlsim) {_version()}")
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, summary in COMMANDS.items():
        p = sub.add_parser(name, help=summary)
        if command is None or name == command:
            importlib.import_module(f"{__name__}.{name}").register(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command_in(argv)
    parser = build_parser(command if command in COMMANDS else "")
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        return args.func(args)
    except MdlError as err:
        print(err.render(), file=sys.stderr)
        return EXIT_MODEL_ERROR
    except UsageError as err:
        print(f"mdlc: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except (ValueError, KeyError) as err:
        # bad values reaching the run time (a parameter array of the wrong size, a bad driver spec)
        if args.debug:
            raise
        msg = err.args[0] if err.args else str(err)
        print(f"mdlc: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("mdlc: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as err:  # an internal error: never a traceback without --debug
        if args.debug:
            raise
        return _internal_error(err)


def _internal_error(err: Exception) -> int:
    if type(err).__name__ in _RUN_ERRORS and type(err).__module__.startswith("mdlsim.stdlib."):
        # a run that cannot go on (a Newton solve, the zero dynamics): the model's or the inputs' fault
        print(f"mdlc: error: {err}", file=sys.stderr)
        return EXIT_MODEL_ERROR
    print(f"mdlc: internal error: {type(err).__name__}: {err}\n"
          "  (this is a bug in mdlc; run again with --debug for the traceback and report it)",
          file=sys.stderr)
    return EXIT_INTERNAL
