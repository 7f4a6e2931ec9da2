"""Lengths and parameter counts of the project's functions, from the sources.

Run as a script to print the histogram and the functions over the limits.
"""
from __future__ import annotations

import ast
import sys
from collections import Counter
from dataclasses import dataclass

from tests.layout.imports import ROOT, sources

MAX_LINES = 100          # no function longer
LONG_LINES = 60          # only a handful longer
MAX_LONG = 5
MAX_PARAMETERS = 7       # more: group them in a named type
BINS = ((20, "1-20"), (40, "21-40"), (60, "41-60"), (100, "61-100"), (10**9, ">100"))


@dataclass(frozen=True)
class Function:
    where: str
    lines: int
    parameters: int


def functions() -> list[Function]:
    out = []
    for path in sources().values():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                params = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs if p.arg not in ("self", "cls")]
                out.append(Function(f"{path.relative_to(ROOT)}:{node.lineno}:{node.name}",
                                    node.end_lineno - node.lineno + 1, len(params)))
    return sorted(out, key=lambda f: -f.lines)


def histogram(found: list[Function]) -> dict[str, int]:
    counts = Counter(next(label for top, label in BINS if f.lines <= top) for f in found)
    return {label: counts.get(label, 0) for _, label in BINS}


def main() -> int:
    found = functions()
    print(len(found), "functions:", histogram(found))
    long = [f for f in found if f.lines > LONG_LINES]
    many = [f for f in found if f.parameters > MAX_PARAMETERS]
    for f in long:
        print(f"{f.lines:4d} lines  {f.where}")
    for f in many:
        print(f"{f.parameters:4d} params {f.where}")
    over = [f for f in found if f.lines > MAX_LINES]
    return 1 if over or len(long) > MAX_LONG or many else 0


if __name__ == "__main__":
    sys.exit(main())
