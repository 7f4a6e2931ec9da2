"""The ``mdlc`` command line (README, "A short tour"; docs/architecture.md): one module per
command (``check``, ``compile``, ``info``, ``simulate``, ``sweep``), each with ``register(parser)``
for its options and ``run(args)`` returning the exit status; the options several commands take
are in ``common``.

Errors in a model are printed as diagnostics (``file:line:col: error: ...``) and the command
exits with status 1; no Python traceback reaches the user unless ``--debug`` is given.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import sys
import warnings
from importlib import metadata
from pathlib import Path

from mdlsim.dsl.diagnostics import MdlError

from .common import (ENVIRONMENT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_MODEL_ERROR, EXIT_SIGPIPE, EXIT_USAGE,
                     HelpFormatter, UsageError)
from .terminal import printable_output

#: each command's module (``mdlsim.compiler.cli.<name>``) and its line in ``mdlc --help``
COMMANDS = {
    "check": "parse, load and resolve names; report every error",
    "compile": "generate the forward or inverse simulation module",
    "info": "states, equations, blocks, index reduction; relative degree, eta, zero dynamics",
    "simulate": "simulate a model over a drive cycle (or given inputs/outputs)",
    "sweep": "run a model over the product of parameter values (design-space exploration)",
}
EXAMPLES = """\
examples:
  mdlc check models/*.mdl
  mdlc info models/FlexPowertrain.mdl
  mdlc simulate models/BasicPowertrainBraked.mdl --cycle NEDC --mode both --plot out/braked_nedc.png
  mdlc sweep models/BasicPowertrain.mdl --cycle NEDC --param 'i[2]=6.0:7.5:5' --top 5
  mdlc COMMAND --help                             # a command's options, defaults and examples

exit status: 0 done, 1 an error in the model or the run, 2 a wrong command line, 3 an internal error.
"""
#: run-time errors of the runtime (SimulationError, ZeroDynamicsError): the model's or the inputs' fault
_RUN_ERRORS = ("SimulationError", "ZeroDynamicsError")
#: where mdlsim's own warnings come from (the package's folder)
_PACKAGE_ROOT = str(Path(__file__).resolve().parents[2])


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
        prog="mdlc", description="Compile and simulate .mdl powertrain models, forward or inverse.",
        epilog=EXAMPLES + "\n" + ENVIRONMENT, formatter_class=HelpFormatter)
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
    with printable_output(), _run_warnings(args.debug):
        return _run(args)


@contextlib.contextmanager
def _run_warnings(debug: bool):
    """A run's warnings (a Newton solve's fallback, a Zeno accumulation the run goes on through,
    an assert of level warning) as ``mdlc: warning: ...`` lines on stderr, not Python's
    ``file:line: RuntimeWarning`` form (kept with --debug)."""
    if debug:
        yield
        return
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, RuntimeWarning) and filename.startswith(_PACKAGE_ROOT):
            print(f"mdlc: warning: {message}", file=sys.stderr)
        else:
            shown(message, category, filename, lineno, file, line)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = shown


def _run(args: argparse.Namespace) -> int:
    """The command's exit status; what goes wrong is printed as a message with its status."""
    try:
        status = args.func(args)
        sys.stdout.flush()               # a full disk or a closed pipe is reported here, not at exit
        return status
    except BrokenPipeError:
        return _closed_pipe()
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
    except OSError as err:
        # a file that cannot be read or written (a folder given as the output, a read-only place,
        # a full disk): the user's environment, not a bug
        if args.debug:
            raise
        print(f"mdlc: error: {_os_error(err)}", file=sys.stderr)
        return EXIT_USAGE
    except Exception as err:  # an internal error: never a traceback without --debug
        if args.debug:
            raise
        return _internal_error(err)


def _os_error(err: OSError) -> str:
    what = err.strerror or type(err).__name__
    if err.errno in (errno.ENOSPC, errno.EIO, errno.EDQUOT) and err.filename is None:
        _drop_stdout()
        return f"cannot write the output: {what}"
    return f"{err.filename}: {what}" if err.filename else f"{what}"


def _closed_pipe() -> int:
    """The reader of the standard output went away (``mdlc ... | head -1``): end quietly, as Unix
    tools do, with the status of a process ended by SIGPIPE."""
    _drop_stdout()
    return EXIT_SIGPIPE


def _drop_stdout() -> None:
    """Send what is left in the standard output's buffer nowhere: the interpreter's last flush at
    exit must not fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


def _internal_error(err: Exception) -> int:
    if type(err).__name__ in _RUN_ERRORS and type(err).__module__.startswith("mdlsim.stdlib."):
        # a run that cannot go on (a Newton solve, the zero dynamics): the model's or the inputs' fault
        print(f"mdlc: error: {err}", file=sys.stderr)
        return EXIT_MODEL_ERROR
    print(f"mdlc: internal error: {type(err).__name__}: {err}\n"
          "  (this is a bug in mdlc; run again with --debug for the traceback and report it)",
          file=sys.stderr)
    return EXIT_INTERNAL
