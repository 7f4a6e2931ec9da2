"""Emission of block sequences (the BLT-sorted assignments and torn blocks of a model) as the
statements of a generated function."""
from __future__ import annotations

from typing import Callable, Iterable, Mapping, Sequence

import sympy as sp

from ..algebra import Assignment, Block, NewtonBlock
from ..ir import Plan, Run
from .names import comment_text, py_literal
from .printing import Printer


def needed_blocks(blocks: Sequence[Block], targets: Iterable[sp.Symbol], conditions: Mapping) -> list[int]:
    """Indices of the blocks that ``targets`` depend on (transitively)."""
    need = set(targets)
    keep: list[int] = []
    for k in range(len(blocks) - 1, -1, -1):
        b = blocks[k]
        provides = {b.var} if isinstance(b, Assignment) else set(b.unknowns)
        if provides & need:
            keep.append(k)
            exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
            for e in exprs:
                syms = set(e.free_symbols)
                for s in list(syms):
                    if s in conditions:
                        syms |= conditions[s].free_symbols
                need |= syms
    return sorted(keep)


class BlockEmitter:
    """Emits the assignments of a block sequence, defining event conditions just before first use;
    ``where(source)`` names the ``File.mdl:LINE`` of an equation, for the comment on its code."""

    def __init__(self, printer: Printer, conditions: Mapping[sp.Symbol, sp.Basic], frozen: bool,
                 where: Callable[[int], str] | None = None):
        self.p = printer
        self.conditions = conditions
        self.frozen = frozen
        self.where = where
        self.defined: set[sp.Symbol] = set()

    def _define_conditions(self, expr, indent: str, lines: list[str]) -> None:
        for s in sorted(expr.free_symbols, key=lambda s: s.name):
            if s in self.conditions and s not in self.defined:
                k = int(s.name[2:])
                rel = self.p.doprint(self.conditions[s])
                if self.frozen:
                    lines.append(f"{indent}{s.name} = {rel} if mode is None else mode[{k}]")
                else:
                    lines.append(f"{indent}{s.name} = {rel}")
                self.defined.add(s)

    def _comment(self, sources: Iterable[int]) -> str:
        places = [self.where(k) for k in sources] if self.where else []
        places = list(dict.fromkeys(p for p in places if p))
        return f"  # {comment_text(', '.join(places))}" if places else ""

    def assignment(self, a: Assignment, indent: str) -> str:
        """``var = expr`` with the place of its equation."""
        return f"{indent}{self.p.doprint(a.var)} = {self.p.doprint(a.expr)}{self._comment([a.source])}"

    def emit(self, blocks: Sequence[Block], indices: Iterable[int], indent: str,
             block_names: Mapping[int, str]) -> list[str]:
        lines: list[str] = []
        for k in indices:
            b = blocks[k]
            if isinstance(b, Assignment):
                self._define_conditions(b.expr, indent, lines)
                lines.append(self.assignment(b, indent))
            else:
                lines.extend(self._newton(b, indent, block_names[k]))
        return lines

    def emit_plan(self, blocks: Sequence[Block], plan: Plan, indent: str, block_names: Mapping[int, str],
                  runs) -> list[str]:
        """The statements of ``plan``: its blocks as :meth:`emit` writes them, its runs as
        ``runs`` (a ``codegen.runs.Runs``) does, each with the place of its equations."""
        lines: list[str] = []
        for item in plan.items:
            if isinstance(item, Run):
                lines += runs.lines(item, self.p, indent, self._comment(item.sources))
            else:
                lines += self.emit(blocks, [item], indent, block_names)
        return lines

    def _newton(self, b: NewtonBlock, indent: str, label: str) -> list[str]:
        """A vectorised Newton solve of one torn block (the runtime does the iteration)."""
        lines: list[str] = []
        for e in list(b.residuals) + [a.expr for a in b.inner]:
            self._define_conditions(e, indent, lines)
        tears = [self.p.doprint(s) for s in b.tears]
        fn = f"_{label}"
        comment = self._comment(b.sources)
        if comment:
            lines.append(f"{indent}# the torn block of the equations at {comment[4:]}")
        lines.append(f"{indent}def {fn}({', '.join(tears)}):")
        inner = indent + "    "
        lines += [self.assignment(a, inner) for a in b.inner]
        res = ", ".join(self.p.doprint(r) for r in b.residuals)
        jac = ", ".join("(" + ", ".join(self.p.doprint(e) for e in row) + ",)" for row in b.jacobian)
        lines.append(f"{inner}return ({res},), ({jac},)")
        guess = ", ".join(tears)
        # the run-time error names the block by its unknowns (model names: as a literal)
        what = py_literal(f"{label} (unknowns {', '.join(s.name for s in b.unknowns)})")
        lines.append(f"{indent}{guess}, = _rt.newton({fn}, NEWTON_START[{label!r}], guess, t, {what})")
        if b.inner:
            lines.append(f"{indent}# the torn-out unknowns at the solution")
            lines += [self.assignment(a, indent) for a in b.inner]
        return lines
