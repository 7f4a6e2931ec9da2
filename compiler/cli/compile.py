"""``mdlc compile``: write the forward or inverse simulation module of a model."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mdlsim.dsl.diagnostics import render_all

from ..cache import write_atomic
from ..pipeline import generate
from .common import EXIT_OK, add_interface, compile_options, describe

DESCRIPTION = """\
Compile a model into a readable Python/NumPy module: forward (inputs -> states -> outputs) or
inverse (prescribed outputs -> inputs and states, by stable inversion). The module follows the
generated-code contract (STATES, INPUTS, OUTPUTS, PARAMETERS, UNITS, simulate(...))."""
EXAMPLES = """\
  mdlc compile models/BasicPowertrain.mdl --mode inverse -o build/basic_inv.py
  mdlc compile models/DieselEGRVGT.mdl -o build/diesel_fwd.py
  mdlc compile MyCar.mdl --mode inverse --inputs F --outputs v    # without an inverse annotation"""


def register(p: argparse.ArgumentParser) -> None:
    describe(p, DESCRIPTION, EXAMPLES)
    p.add_argument("file", metavar="FILE")
    p.add_argument("--mode", choices=("forward", "inverse"), default="forward", help="which module")
    p.add_argument("-o", "--output", metavar="OUT.py", help="write the module here (default: stdout)")
    add_interface(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    text, compiled = generate(args.file, args.mode, compile_options(args))
    if compiled.warnings:
        print(render_all(compiled.warnings), file=sys.stderr)
    if args.output:
        out = Path(args.output)
        write_atomic(out, text)
        print(f"wrote {out} ({args.mode} module of {compiled.statespace.name})", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK
