"""``mdlc compile``: write the forward or inverse simulation module of a model."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..cache import write_atomic
from ..pipeline import generate
from .common import EXIT_OK, add_interface, compile_options



def register(p: argparse.ArgumentParser) -> None:
    p.add_argument("file", metavar="FILE")
    p.add_argument("--mode", choices=("forward", "inverse"), default="forward")
    p.add_argument("-o", "--output", metavar="OUT.py", help="write the module here (default: stdout)")
    add_interface(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    text, compiled = generate(args.file, args.mode, compile_options(args))
    if args.output:
        out = Path(args.output)
        write_atomic(out, text)
        print(f"wrote {out} ({args.mode} module of {compiled.statespace.name})", file=sys.stderr)
    else:
        sys.stdout.write(text)
    return EXIT_OK
