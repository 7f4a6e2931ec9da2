"""``mdlc check``: parse, load and resolve every name of the files; report every error at once."""
from __future__ import annotations

import argparse
import sys

from mdlsim.dsl.diagnostics import render_all

from .. import checking
from .common import EXIT_MODEL_ERROR, EXIT_OK, add_path, describe

DESCRIPTION = """\
Parse each .mdl file, load the classes it uses (from its own folder, MDLPATH, --path and the
library) and resolve every name; report every error at once as file:line:col: error: ...
(exit status 1), or print one line per model checked."""
EXAMPLES = """\
  mdlc check models/*.mdl
  mdlc check MyCar.mdl --path ~/mdl/lib          # classes from another folder too"""


def register(p: argparse.ArgumentParser) -> None:
    describe(p, DESCRIPTION, EXAMPLES)
    p.add_argument("files", nargs="+", metavar="FILE")
    add_path(p)
    p.set_defaults(func=run)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'s' if n != 1 else ''}"


def run(args: argparse.Namespace) -> int:
    diagnostics, summary = checking.check_files(args.files, args.path)
    if diagnostics:                                     # errors, and warnings (as a compile's)
        print(render_all(diagnostics), file=sys.stderr)
    n = sum(1 for d in diagnostics if d.severity == "error")
    if n:
        print(f"{_plural(n, 'error')} in {_plural(len(args.files), 'file')}", file=sys.stderr)
        return EXIT_MODEL_ERROR
    if diagnostics:
        print(f"{_plural(len(diagnostics), 'warning')} in {_plural(len(args.files), 'file')}", file=sys.stderr)
    for line in summary:
        print(line)
    return EXIT_OK
