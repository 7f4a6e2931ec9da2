"""Runs of array elements in a BLT-sorted block sequence, to be computed as one array operation.

Arrays are scalarised in ``flatten``: a for-equation over a heat rod's cells becomes one
assignment per cell. Where assignments to elements of one array have the same expression tree
and their operands' indices move by constant steps (``der(T[i]) = k*(T[i-1] - 2*T[i] + T[i+1])``
for i in 2..n-1), they form a ``Run``: the code generator computes it as one slice operation
(``k*(x[0:n-2] - 2*x[1:n-1] + x[2:n])``) or one loop, not one statement per element.

The pass takes the blocks a function needs and returns a ``Plan`` (blocks and runs in an order
that respects every dependency, the blocks' own order wherever nothing is vectorised). An
operand's elements must be rows of an array the generated function has: the states ``x``, the
inputs ``u``, or an earlier run's result; an element that is anything else (a parameter, a
variable computed on its own, a recurrence on the run itself) stays a scalar assignment.
"""
from __future__ import annotations

import heapq
import re
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import sympy as sp

from .ir import Assignment, Block, Plan, Run, Slice

#: the fewest elements worth a run (shorter stretches stay scalar assignments)
MIN_RUN = 3
#: the nodes an expression of a run may hold (element-wise in NumPy and in scalar code alike)
_FUNCTIONS = (sp.sin, sp.cos, sp.tan, sp.exp, sp.log, sp.sinh, sp.cosh, sp.tanh, sp.asin, sp.acos, sp.atan,
              sp.Abs)
_SUBSCRIPT = re.compile(r"\[([0-9]+(?:\s*,\s*[0-9]+)*)\]")


def element(name: str) -> tuple[str, tuple[int, ...]] | None:
    """An array element's family (its name with every subscript a ``#``) and its subscripts:
    ``cell[3].T[2]`` -> (``cell[#].T[#]``, (3, 2)); None for a name without subscripts."""
    found: list[int] = []

    def hole(m: re.Match) -> str:
        numbers = [int(s) for s in m.group(1).split(",")]
        found.extend(numbers)
        return "[" + ",".join("#" * len(numbers)) + "]"

    family = _SUBSCRIPT.sub(hole, name)
    return (family, tuple(found)) if found else None


# ============================================================================ shapes of expressions

def _shape(expr: sp.Basic, leaves: list) -> tuple | None:
    """A key equal for two expressions that differ only in the subscripts of their array
    elements (commutative arguments in a canonical order), the elements appended to ``leaves``
    in that order; None where the expression holds what a run does not compute."""
    if isinstance(expr, sp.Symbol):
        el = element(expr.name)
        if el is None:
            return ("s", expr.name)
        leaves.append(expr)
        return ("e", el[0])
    if expr.is_Number or isinstance(expr, sp.NumberSymbol):
        return ("n", type(expr).__name__, str(expr))
    if isinstance(expr, (sp.Add, sp.Mul)):
        parts = []
        for a in expr.args:
            sub: list = []
            key = _shape(a, sub)
            if key is None:
                return None
            parts.append((key, tuple(element(s.name)[1] for s in sub), sub))
        parts.sort(key=lambda p: (repr(p[0]), p[1]))
        for p in parts:
            leaves.extend(p[2])
        return (type(expr).__name__,) + tuple(p[0] for p in parts)
    if isinstance(expr, sp.Pow) or isinstance(expr, _FUNCTIONS):
        keys = tuple(_shape(a, leaves) for a in expr.args)
        return None if None in keys else (type(expr).__name__,) + keys
    return None


@dataclass(frozen=True)
class _Element:
    """One assignment to an array element, as a run sees it."""

    block: int
    target: sp.Symbol
    index: tuple[int, ...]          # the target's subscripts, then every leaf's, in order
    leaves: tuple[sp.Symbol, ...]


def _keyed(blocks: Sequence[Block], indices: Iterable[int], conditions: Mapping) -> dict[tuple, list[_Element]]:
    """The assignments to array elements grouped by the shape of their expressions (and by the
    pattern of which leaves are the same symbol)."""
    groups: dict[tuple, list[_Element]] = {}
    for k in indices:
        b = blocks[k]
        if not isinstance(b, Assignment):
            continue
        target = element(b.var.name)
        if target is None or b.expr.free_symbols & set(conditions):
            continue
        leaves: list = []
        shape = _shape(b.expr, leaves)
        if shape is None:
            continue
        first = {s: leaves.index(s) for s in reversed(leaves)}
        pattern = tuple(first[s] for s in leaves)
        index = target[1] + tuple(i for s in leaves for i in element(s.name)[1])
        groups.setdefault((target[0], len(target[1]), shape, pattern), []).append(
            _Element(k, b.var, index, tuple(leaves)))
    return groups


def _steps(a: tuple[int, ...], b: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(y - x for x, y in zip(a, b))


def _affine(elements: list, index) -> list[list]:
    """``elements`` cut into maximal stretches along which ``index(e)`` moves by a constant step
    (None: an element that belongs to no stretch)."""
    out: list[list] = []
    cur: list = []
    step = None
    for e in elements:
        i = index(e)
        if i is None:
            out.append(cur)
            cur, step = [], None
            continue
        if cur and step is None and any(_steps(index(cur[-1]), i)):
            step = _steps(index(cur[-1]), i)
            cur.append(e)
        elif cur and step is not None and _steps(index(cur[-1]), i) == step:
            cur.append(e)
        else:
            out.append(cur)
            cur, step = [e], None
    out.append(cur)
    return [r for r in out if len(r) >= MIN_RUN]


def _candidates(blocks: Sequence[Block], indices: Sequence[int], conditions: Mapping) -> list[list[_Element]]:
    """Stretches of same-shaped assignments whose subscripts all move by constant steps."""
    out = []
    for group in _keyed(blocks, indices, conditions).values():
        if len(group) >= MIN_RUN:
            group.sort(key=lambda e: e.index[:len(element(e.target.name)[1])])
            out += _affine(group, lambda e: e.index)
    return out


# ============================================================================ operands' rows

def _key(run: list[_Element]) -> str:
    return f"{run[0].target.name}..{run[-1].target.name}"


def _varying(run: list[_Element]) -> list[int]:
    """The leaf positions that are a different element in each element of the run (first of
    each symbol only): the operands."""
    seen, out = set(), []
    for p, s in enumerate(run[0].leaves):
        if s not in seen and run[1].leaves[p] != s:
            out.append(p)
        seen.add(s)
    return out


def _located(runs: list[list[_Element]], rows: Mapping[str, Sequence[str]]) -> dict[str, tuple[str, int]]:
    where = {name: (src, k) for src, names in rows.items() for k, name in enumerate(names)}
    for run in runs:
        key = _key(run)
        where.update({e.target.name: (key, j) for j, e in enumerate(run)})
    return where


def _sourced(run: list[_Element], where: Mapping[str, tuple[str, int]]) -> list[list[_Element]]:
    """``run`` cut where an operand's elements stop being rows of one array at a constant
    step (or are the run's own results: a recurrence)."""
    positions = _varying(run)
    own = _key(run)

    def rows(e: _Element):
        locs = [where.get(e.leaves[p].name) for p in positions]
        if any(loc is None or loc[0] == own for loc in locs):
            return None
        return tuple(loc[1] for loc in locs), tuple(loc[0] for loc in locs)

    def index(e: _Element):
        r = rows(e)
        return None if r is None else r[0]

    pieces = []
    for piece in _affine(run, index):
        sources = [rows(e)[1] for e in piece]
        pieces += [p for p in _same_sources(piece, sources) if len(p) >= MIN_RUN]
    return pieces


def _same_sources(piece: list, sources: list) -> list[list]:
    out, cur = [], [piece[0]]
    for e, prev, now in zip(piece[1:], sources, sources[1:]):
        if now == prev:
            cur.append(e)
        else:
            out.append(cur)
            cur = [e]
    return out + [cur]


# ============================================================================ order

def _needs(b: Block, conditions: Mapping) -> set:
    exprs = [b.expr] if isinstance(b, Assignment) else list(b.residuals) + [a.expr for a in b.inner]
    need: set = set()
    for e in exprs:
        need |= e.free_symbols
    for s in list(need):
        if s in conditions:
            need |= conditions[s].free_symbols
    return need


def _schedule(blocks: Sequence[Block], indices: Sequence[int], runs: list[list[_Element]],
              conditions: Mapping) -> tuple[list, list]:
    """The blocks and runs in dependency order, each node as early as its first block allows
    (Kahn's algorithm, the smallest block first: the blocks' own order where nothing is a run);
    and the runs that a cycle through other runs keeps from any order."""
    node_of = {k: k for k in indices}
    for r, run in enumerate(runs):
        node_of.update({e.block: ("run", r) for e in run})
    members: dict = {}
    for k in indices:
        members.setdefault(node_of[k], []).append(k)
    provider = {}
    for k in indices:
        b = blocks[k]
        for s in ([b.var] if isinstance(b, Assignment) else b.unknowns):
            provider[s] = node_of[k]
    deps = {n: {provider[s] for k in ks for s in _needs(blocks[k], conditions) if s in provider}
            for n, ks in members.items()}
    recurrent = [n[1] for n, ds in deps.items() if isinstance(n, tuple) and n in ds]   # needs its own results
    order, stuck = _kahn(members, {n: ds - {n} for n, ds in deps.items()})
    return order, stuck + recurrent


def _kahn(members: dict, deps: dict) -> tuple[list, list]:
    users: dict = {n: [] for n in members}
    for n, ds in deps.items():
        for d in ds:
            users[d].append(n)
    waiting = {n: len(ds) for n, ds in deps.items()}
    first = {n: min(ks) for n, ks in members.items()}
    ready = [(first[n], n) for n, w in waiting.items() if w == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        _, n = heapq.heappop(ready)
        order.append(n)
        for m in users[n]:
            waiting[m] -= 1
            if waiting[m] == 0:
                heapq.heappush(ready, (first[m], m))
    stuck = [n[1] for n, w in waiting.items() if w > 0 and isinstance(n, tuple)]
    return order, stuck


# ============================================================================ the pass

def _run(run: list[_Element], where: Mapping[str, tuple[str, int]], blocks: Sequence[Block]) -> Run:
    """The ``Run`` of a stretch: element 0's expression with a placeholder for each operand."""
    placeholders, operands = {}, []
    for p in _varying(run):
        s = run[0].leaves[p]
        ph = sp.Symbol(f"_v{len(operands)}", **s.assumptions0)
        src, start = where[s.name]
        placeholders[s] = ph
        operands.append((ph, Slice(source=src, start=start, step=where[run[1].leaves[p].name][1] - start)))
    return Run(key=_key(run), blocks=tuple(e.block for e in run), targets=tuple(e.target for e in run),
               template=blocks[run[0].block].expr.xreplace(placeholders), operands=tuple(operands),
               sources=tuple(dict.fromkeys(blocks[e.block].source for e in run)))


def vectorise(blocks: Sequence[Block], indices: Iterable[int], rows: Mapping[str, Sequence[str]],
              conditions: Mapping = {}) -> Plan:
    """The ``Plan`` computing the blocks at ``indices``: runs where assignments to array elements
    form a regular pattern, ``rows`` naming the arrays an operand may be a slice of (``"x"``:
    the state names in order, ``"u"``: the inputs'), ``conditions`` the event conditions'
    relations (an assignment that uses one stays scalar)."""
    indices = list(indices)
    runs = _candidates(blocks, indices, conditions)
    while True:
        where = _located(runs, rows)
        cut = [p for run in runs for p in _sourced(run, where)]
        if cut != runs:
            runs = cut
            continue
        order, stuck = _schedule(blocks, indices, runs, conditions)
        if not stuck:
            break
        runs = [r for k, r in enumerate(runs) if k not in set(stuck)]
    where = _located(runs, rows)
    return Plan(items=tuple(_run(runs[n[1]], where, blocks) if isinstance(n, tuple) else n for n in order))
