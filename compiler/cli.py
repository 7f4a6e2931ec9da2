"""The ``mdlc`` command line (README, "A short tour"; docs/architecture.md).

Errors in a model are printed as diagnostics (``file:line:col: error: ...``) and the command
exits with status 1; no Python traceback reaches the user unless ``--debug`` is given.
"""
from __future__ import annotations

import argparse
import sys
from importlib import metadata

from mdlsim.dsl.diagnostics import MdlError, render_all

from .commands import UsageError

EXIT_OK, EXIT_MODEL_ERROR, EXIT_USAGE, EXIT_INTERNAL = 0, 1, 2, 3
#: run-time errors of stdlib (runtime.SimulationError, zerodynamics.ZeroDynamicsError): not bugs
_RUN_ERRORS = ("SimulationError", "ZeroDynamicsError")


def _version() -> str:
    try:
        return metadata.version("mdlsim")
    except metadata.PackageNotFoundError:  # running from a source tree that is not installed
        return "0+unknown"


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra folder to search for classes (after the file's own folder and MDLPATH)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mdlc", description="Compile and simulate .mdl powertrain models, forward or inverse.")
    parser.add_argument("--version", action="version", version=f"mdlc (mdlsim) {_version()}")
    parser.add_argument("--debug", action="store_true", help="show Python tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("check", help="parse, load and resolve names; report every error")
    p.add_argument("files", nargs="+", metavar="FILE")
    _add_common(p)
    p.set_defaults(func=cmd_check)

    from . import commands
    commands.register(sub, _add_common)
    return parser


def cmd_check(args) -> int:
    from .checking import check_files
    diagnostics, summary = check_files(args.files, args.path)
    if diagnostics:
        print(render_all(diagnostics), file=sys.stderr)
        n = sum(1 for d in diagnostics if d.severity == "error")
        print(f"{n} error{'s' if n != 1 else ''} in {len(args.files)} file{'s' if len(args.files) != 1 else ''}",
              file=sys.stderr)
        return EXIT_MODEL_ERROR if n else EXIT_OK
    for line in summary:
        print(line)
    return EXIT_OK


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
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
        return 130
    except Exception as err:  # an internal error: never a traceback without --debug
        if args.debug:
            raise
        if type(err).__name__ in _RUN_ERRORS and type(err).__module__.startswith("mdlsim.stdlib."):
            # a run that cannot go on (a Newton solve, the zero dynamics): the model's or the inputs' fault
            print(f"mdlc: error: {err}", file=sys.stderr)
            return EXIT_MODEL_ERROR
        print(f"mdlc: internal error: {type(err).__name__}: {err}\n"
              "  (this is a bug in mdlc; run again with --debug for the traceback and report it)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
